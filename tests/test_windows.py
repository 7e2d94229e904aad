import math
from collections import Counter

import pytest
import torch

from smgdiff.data.windows import SMOOTHING_PROBABILITIES, SMOOTHING_SIGMAS, WindowDataset, compute_stats
from smgdiff.motion.stats import FeatureStats
from smgdiff.motion.window import ANCHOR_FRAME, FUTURE, PAST, window_count
from smgdiff.data.splits import split_clips
from smgdiff.errors import UserError
from smgdiff.motion.canonical import to_canonical
from smgdiff.motion.clip import Clip
from smgdiff.motion.features import encode_clip
from smgdiff.motion.layout import FEATURE_DIM, Slices
from smgdiff.motion.trajectory import (TrajectorySlices, WAYPOINT_FRAMES, gaussian_smooth, to_canonical_trajectory,
                                       to_world_trajectory, trajectory_from_features, waypoints_from_trajectory)
from smgdiff.skeleton import NUM_JOINTS
from smgdiff.skills import SKILL_INDEX


def walking_clip(name: str = "walk", frames: int = 100, heading: float = 0.3, speed: float = 0.04,
                 player: str | None = None, skill: str = "dribble", seed: int = 0) -> Clip:
    """A straight walk at constant speed and heading, with jittering limbs and a ball nearby."""
    generator = torch.Generator().manual_seed(seed)
    direction = torch.tensor([math.sin(heading), 0.0, math.cos(heading)])
    root = torch.tensor([1.0, 0.95, -2.0]) + speed * torch.arange(frames)[:, None] * direction
    poses = torch.randn(frames, NUM_JOINTS, 3, generator=generator) * 0.1
    poses[:, 0] = torch.tensor([0.0, heading, 0.0])
    ball = root + direction * 0.5 + torch.randn(frames, 3, generator=generator) * 0.2
    return Clip(name, skill, root, poses, ball, torch.zeros(frames, 3), player=player)


def straight_trajectory(frames: int = 80, heading: float = 0.7, speed: float = 0.05) -> torch.Tensor:
    t = torch.arange(frames, dtype=torch.float32)[:, None]
    sin_cos = torch.tensor([math.sin(heading), math.cos(heading)])
    return torch.cat([speed * t * sin_cos, sin_cos.expand(frames, 2)], dim=-1)


@pytest.mark.parametrize("frames, stride, count", [(54, 1, 0), (55, 1, 1), (100, 1, 46), (100, 4, 12), (100, 45, 2)])
def test_window_count(frames, stride, count):
    assert window_count(frames, stride) == count
    dataset = WindowDataset([walking_clip(frames=frames), walking_clip(frames=frames)], stride=stride)
    assert len(dataset) == 2 * count
    assert all(start + PAST + FUTURE <= frames for _, start in dataset.windows)


def test_item_shapes_and_labels():
    clips = [walking_clip(player="a", skill="shoot"), walking_clip(player="b", skill="move")]
    dataset = WindowDataset(clips)
    item = dataset[len(dataset) - 1]
    assert item["features"].shape == (PAST + FUTURE, FEATURE_DIM)
    assert item["past_trajectory"].shape == (PAST, 4)
    assert item["future_trajectory"].shape == (FUTURE, 4)
    assert item["waypoints"].shape == (len(WAYPOINT_FRAMES), 4)
    assert item["skill"] == SKILL_INDEX["move"] and item["clip_index"] == 1 and item["player_index"] == 1
    torch.testing.assert_close(item["waypoints"], item["future_trajectory"][[14, 29, 44]])


def test_a_batch_of_items_is_the_items_one_by_one():
    """The DataLoader's batched cut (__getitems__) gives each item as its own cut does: windows of
    clips of other lengths, headings, players and smoothing choices in one batch."""
    clips = [walking_clip("a", frames=70, heading=2.5, player="a", skill="shoot", seed=1),
             walking_clip("b", frames=120, heading=-1.0, player="b", seed=2),
             walking_clip("c", frames=90, heading=0.3, skill="trick", seed=3)]
    dataset = WindowDataset(clips, stride=3, seed=5)
    indices = [len(dataset) - 1, 0, 17, 3, 9, 17]
    assert len({dataset.smoothing_choice(index) for index in indices}) > 1
    for batched, index in zip(dataset.__getitems__(indices), indices):
        single = dataset[index]
        assert batched.keys() == single.keys()
        for name in single:
            # float32 rounding may differ between a batched and a single cut (torch 2.16 does)
            torch.testing.assert_close(batched[name], single[name], rtol=1e-6, atol=1e-6, msg=name)


def test_window_is_in_the_last_past_frame_canonical_frame():
    dataset = WindowDataset([walking_clip(heading=2.5)], seed=3)
    for index in (0, 7, len(dataset) - 1):
        item = dataset[index]
        anchor = torch.tensor([0.0, 0.0, 0.0, 1.0])
        torch.testing.assert_close(item["past_trajectory"][-1], anchor, atol=1e-5, rtol=0)
        torch.testing.assert_close(trajectory_from_features(item["features"][ANCHOR_FRAME]), anchor, atol=1e-5, rtol=0)
        # Walking straight on: after canonicalising, every frame faces +Z and moves along +Z.
        trajectory = trajectory_from_features(item["features"])
        torch.testing.assert_close(trajectory[:, [0, 2]], torch.zeros(PAST + FUTURE, 2), atol=1e-4, rtol=0)
        torch.testing.assert_close(trajectory[:, 1], 0.04 * (torch.arange(PAST + FUTURE) - ANCHOR_FRAME).float(),
                                   atol=1e-4, rtol=0)
        torch.testing.assert_close(item["past_trajectory"], trajectory[:PAST])


def test_trajectory_canonicalisation_matches_the_features():
    features = torch.stack([encode_clip(walking_clip(heading=h, seed=i)) for i, h in enumerate((-3.0, 0.4))])
    features[..., Slices.ROTATIONS.start:Slices.ROTATIONS.start + 6] += 0.2 * torch.randn(2, 100, 6)  # turning
    canonical, anchor = to_canonical(features, 30)
    world = trajectory_from_features(features)
    torch.testing.assert_close(to_canonical_trajectory(world, anchor), trajectory_from_features(canonical),
                               atol=1e-5, rtol=0)
    torch.testing.assert_close(to_world_trajectory(to_canonical_trajectory(world, anchor), anchor), world,
                               atol=1e-5, rtol=0)


def test_future_trajectory_is_the_chosen_smoothing():
    dataset = WindowDataset([walking_clip()], seed=1)
    for index in range(10):
        item, choice = dataset[index], dataset.smoothing_choice(index)
        _, anchor = to_canonical(dataset.features[0][index:index + PAST + FUTURE], ANCHOR_FRAME)
        smoothed = gaussian_smooth(trajectory_from_features(dataset.features[0]), SMOOTHING_SIGMAS[choice])
        expected = to_canonical_trajectory(smoothed[index:index + PAST + FUTURE], anchor)[PAST:]
        torch.testing.assert_close(item["future_trajectory"], expected, atol=1e-5, rtol=0)


def test_smoothing_keeps_a_straight_line_in_the_middle():
    line = straight_trajectory()
    for sigma in (5.0, 10.0):
        radius = math.ceil(3 * sigma)
        smoothed = gaussian_smooth(line, sigma)
        torch.testing.assert_close(smoothed[radius:-radius], line[radius:-radius], atol=1e-5, rtol=0)


def test_smoothing_reduces_noise_and_keeps_headings_unit_length():
    line = straight_trajectory(frames=200)
    noise = torch.randn(3, 200, 4, generator=torch.Generator().manual_seed(0)) * 0.05
    noisy = line + noise
    noisy[..., TrajectorySlices.HEADING] /= noisy[..., TrajectorySlices.HEADING].norm(dim=-1, keepdim=True)
    middle = slice(40, 160)
    smoothed = gaussian_smooth(noisy, 5.0)
    assert (smoothed - line)[:, middle].abs().mean() < 0.3 * (noisy - line)[:, middle].abs().mean()
    torch.testing.assert_close(smoothed[..., TrajectorySlices.HEADING].norm(dim=-1), torch.ones(3, 200))


def test_smoothing_a_heading_across_pi_does_not_average_to_zero():
    line = straight_trajectory(frames=60, heading=math.pi)
    line[::2, TrajectorySlices.HEADING] = torch.tensor([math.sin(-3.1), math.cos(-3.1)])
    line[1::2, TrajectorySlices.HEADING] = torch.tensor([math.sin(3.1), math.cos(3.1)])
    cos_heading = gaussian_smooth(line, 5.0)[:, TrajectorySlices.HEADING][:, 1]
    assert (cos_heading < -0.999).all()  # still facing -Z


def test_waypoints_are_frames_15_30_45():
    future = torch.arange(FUTURE * 4, dtype=torch.float32).reshape(1, FUTURE, 4)
    torch.testing.assert_close(waypoints_from_trajectory(future), future[:, [14, 29, 44]])


def test_smoothing_choice_is_50_25_25_and_reproducible():
    dataset = WindowDataset([walking_clip()], seed=7)
    count = 4000
    choices = [dataset.smoothing_choice(index) for index in range(count)]
    frequencies = Counter(choices)
    for choice, probability in enumerate(SMOOTHING_PROBABILITIES):
        assert abs(frequencies[choice] / count - probability) < 0.03
    same_seed, other_seed = WindowDataset([walking_clip()], seed=7), WindowDataset([walking_clip()], seed=8)
    assert choices == [same_seed.smoothing_choice(index) for index in range(count)]
    assert choices != [other_seed.smoothing_choice(index) for index in range(count)]


def players_clips(players: int = 10, per_player: int = 3, frames: int = 60, speed: float = 0.04) -> list[Clip]:
    return [walking_clip(f"p{p}_c{c}", frames=frames, speed=speed, player=f"p{p}", seed=p * per_player + c)
            for p in range(players) for c in range(per_player)]


def test_stats_come_from_the_training_split_only():
    clips = players_clips(players=5)
    split = split_clips(clips, seed=0)
    train, test = split.train, split.validation + split.test
    features, trajectory = compute_stats(WindowDataset(train))

    test_names = {c.name for c in test}
    changed = [walking_clip(c.name, frames=60, speed=0.2, player=c.player, seed=99) if c.name in test_names else c
               for c in clips]
    changed_split = split_clips(changed, seed=0)
    assert {c.name for c in changed_split.validation + changed_split.test} == test_names
    changed_features, changed_trajectory = compute_stats(WindowDataset(changed_split.train))
    torch.testing.assert_close(changed_features.mean, features.mean)
    torch.testing.assert_close(changed_trajectory.std, trajectory.std)
    everything, _ = compute_stats(WindowDataset(changed))
    assert not torch.allclose(everything.mean, features.mean)


def test_stats_are_the_moments_of_the_items():
    dataset = WindowDataset(players_clips(players=2), stride=2)
    features, trajectory = compute_stats(dataset)
    items = [dataset[i] for i in range(len(dataset))]
    all_features = torch.stack([item["features"] for item in items]).flatten(0, 1)
    continuous = torch.ones(FEATURE_DIM, dtype=torch.bool)
    continuous[Slices.CONTACTS] = False
    torch.testing.assert_close(features.mean[continuous], all_features.mean(0)[continuous], atol=1e-5, rtol=0)
    torch.testing.assert_close(features.std[continuous], all_features.std(0, unbiased=False)[continuous]
                               .clamp_min(1e-2), atol=1e-4, rtol=1e-3)
    assert (features.mean[Slices.CONTACTS] == 0).all() and (features.std[Slices.CONTACTS] == 1).all()
    assert (features.std >= 1e-2).all() and (trajectory.std >= 1e-2).all()
    assert features.mean.shape == (FEATURE_DIM,) and trajectory.mean.shape == (4,)
    normalised = features.normalise(all_features)
    torch.testing.assert_close(features.denormalise(normalised), all_features, atol=1e-5, rtol=1e-5)


def test_stats_save_and_load(tmp_path):
    stats = FeatureStats(torch.randn(FEATURE_DIM), torch.rand(FEATURE_DIM) + 0.1)
    path = tmp_path / "stats" / "features.pt"
    stats.save(path)
    loaded = FeatureStats.load(path)
    torch.testing.assert_close(loaded.mean, stats.mean)
    torch.testing.assert_close(loaded.std, stats.std)
    assert [p.name for p in path.parent.iterdir()] == ["features.pt"]  # no temporary file left


def test_loading_a_bad_stats_file_says_what_to_do(tmp_path):
    path = tmp_path / "broken.pt"
    path.write_bytes(b"not a tensor file")
    with pytest.raises(UserError, match="recompute"):
        FeatureStats.load(path)
