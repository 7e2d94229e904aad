"""Issue 23, real time: the stage timing of a served generation, `smgdiff bench model`'s served
rows, and that each faster path computes what the plain one did (the plain one kept here as the
reference), so speed never changes what is played without a test saying so."""
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from smgdiff import stages
from smgdiff.cli import main
from smgdiff.control.controller import Control, Engine
from smgdiff.control.feel import ControlFeel
from smgdiff.control.wish import wished_trajectory
from smgdiff.data.windows import WindowDataset, compute_stats
from smgdiff.motion.window import PAST
from smgdiff.models.diffusion import GuidanceContext
from smgdiff.models.guidance import ContactGuidance
from smgdiff.motion import cleanup as cleanup_module
from smgdiff.motion.contact import contact_distance, contact_events
from smgdiff.motion.cleanup import CleanupConfig, FootLockState, MotionCleanup, _unchanging
from smgdiff.motion.features import decode_features
from smgdiff.motion.layout import Slices
from smgdiff.rotations import axis_angle_to_matrix, rotation_about
from smgdiff.skeleton import LEG_CHAIN, NUM_JOINTS, Skeleton
from smgdiff.skills import SKILLS


@pytest.fixture(scope="module")
def engine(tiny_model_dir):
    torch.set_num_threads(1)
    return Engine.load(tiny_model_dir)


class FakeClock:
    """Stands in for the time module in smgdiff.stages: wall and CPU time move only when told."""

    def __init__(self):
        self.wall = self.cpu = 0.0

    def perf_counter(self):
        return self.wall

    def process_time(self):
        return self.cpu

    def spend(self, wall, cpu):
        self.wall, self.cpu = self.wall + wall, self.cpu + cpu


def test_stages_are_recorded_only_while_recording_and_nested_time_is_taken_out(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(stages, "time", clock)
    with stages.stage("nothing"):       # outside a recording: no effect, no error
        clock.spend(1.0, 1.0)
    with stages.recording() as times:
        with stages.stage("outer"):
            clock.spend(0.020, 0.010)
            with stages.stage("inner"):
                clock.spend(0.030, 0.025)
            clock.spend(0.005, 0.005)
        with stages.stage("inner"):
            clock.spend(0.010, 0.004)
    assert times.milliseconds() == pytest.approx({"outer": 25.0, "inner": 40.0})
    assert times.milliseconds(cpu=True) == pytest.approx({"outer": 15.0, "inner": 29.0})
    assert times.milliseconds(2)["inner"] == pytest.approx(20.0)
    with stages.recording():
        with pytest.raises(RuntimeError, match="already being recorded"):
            with stages.recording():
                pass
    with stages.stage("after"):
        pass


def test_a_served_generation_records_every_stage_and_they_add_up(engine):
    player = engine.new_controller(seed=3)
    control = Control((0.0, 1.0), 0.8, "dribble")
    player.step(control, 15)
    with stages.recording() as times:
        began = time.perf_counter()
        player.step(control, 15)
        total = 1000 * (time.perf_counter() - began)
    ms = times.milliseconds()
    assert {"prepare", "wished", "tgm", "blend", "denoiser", "cleanup", "decode", "ball"} <= set(ms)
    assert all(value > 0 for value in ms.values())
    assert sum(ms.values()) <= total


def test_bench_model_served_rows(tiny_model_dir, capsys):
    threads = torch.get_num_threads()
    try:
        assert main(["bench", "model", "--model", str(tiny_model_dir), "--repeats", "2", "--warmup", "0",
                     "--threads", "1", "--path", "eager", "--served-only"]) == 0
    finally:
        torch.set_num_threads(threads)
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.split() and line.split()[0] in (*SKILLS, "mixed")]
    assert [(fields[0], int(fields[1]), fields[2]) for fields in rows] == \
        [(skill, 1, "eager") for skill in SKILLS] + [("mixed", 32, "eager")]
    for fields in rows:
        p50, p99, cpu, floor = float(fields[3]), float(fields[4]), float(fields[5]), fields[6]
        outside, per_player = float(fields[7]), float(fields[8])
        assert 0 < p50 <= p99 and 0 < cpu and floor.endswith("%") and 0 < outside < p99
        assert per_player == pytest.approx(outside / int(fields[1]), abs=0.011)
        stage_names = fields[9::2]
        assert {"tgm", "denoiser", "cleanup", "decode", "ball"} <= set(stage_names)
    floor = next(line for line in lines if line.startswith("floor "))
    assert "MFLOP" in floor and "GFLOP/s" in floor


# -- contact guidance: the closed-form gradient against autograd through the whole body ---------

def reference_loss_and_descent(guidance, x0_normalised):
    """The guidance loss and descent as they were computed before the closed form: decode the
    whole body, pose all 24 joints, and let autograd take the gradient."""
    config = guidance.config
    x = x0_normalised.detach().requires_grad_(True)
    with torch.enable_grad():
        motion = decode_features(guidance.stats.denormalise(x), guidance.skeleton)
        ball = torch.where(motion.ball_known[..., None], motion.ball, motion.root)
        events = contact_events(ball, motion.ball_known, config.acceleration_threshold).to(x.dtype)
        distance = contact_distance(motion.joints, ball, motion.foot_ground, config.planted_weight)
        far = (distance > config.distance_threshold).to(distance.dtype)
        loss = (distance * far * events / (far + config.delta)).sum(-1)
        (gradient,) = torch.autograd.grad(loss.sum(), x)
    descent = torch.zeros_like(gradient)
    descent[..., Slices.ROTATIONS] = -gradient[..., Slices.ROTATIONS]
    return loss.detach(), descent


@pytest.fixture(scope="module")
def predictions(tiny_clips):
    """Normalised futures [8, 45, 160] of the tiny data with the ball moved off the foot and the
    joints shaken, as a denoiser's prediction is: contact events where no foot is at the ball."""
    windows = WindowDataset(list(tiny_clips.values()), stride=7)
    stats, _ = compute_stats(windows)
    generator = torch.Generator().manual_seed(4)
    futures = torch.stack([windows[i]["features"][PAST:] for i in range(0, len(windows), max(1, len(windows) // 8))][:8])
    futures[..., Slices.BALL_REL] += torch.tensor([0.25, 0.05, -0.1]) * futures[..., Slices.BALL_WEIGHT]
    futures[..., Slices.BALL_REL] += 0.05 * torch.randn(futures[..., Slices.BALL_REL].shape, generator=generator)
    futures[..., Slices.ROTATIONS] += 0.05 * torch.randn(futures[..., Slices.ROTATIONS].shape, generator=generator)
    return stats, stats.normalise(futures)


def test_the_closed_form_guidance_gradient_is_autograds(predictions):
    stats, x0 = predictions
    guidance = ContactGuidance(stats)
    context = GuidanceContext(0, x0, x0, x0, torch.zeros(len(x0), 1, 1), torch.zeros_like(x0), None, None)
    loss, descent = guidance.loss_and_descent(context)
    reference_loss, reference_descent = reference_loss_and_descent(guidance, x0)
    assert (reference_loss > 0).sum() >= 4                      # most items have a contact to fix
    assert torch.equal(loss, reference_loss)                    # the same arithmetic: bit-identical
    # The gradient's arithmetic order differs from autograd's: float32 rounding.
    torch.testing.assert_close(descent, reference_descent, rtol=1e-4, atol=1e-5 * float(reference_descent.abs().max()))
    assert torch.equal(descent == 0, reference_descent == 0)    # the same rows and frames move
    events, distance = guidance.events_and_distance(x0)
    motion = decode_features(stats.denormalise(x0), guidance.skeleton)
    ball = torch.where(motion.ball_known[..., None], motion.ball, motion.root)
    assert torch.equal(distance, contact_distance(motion.joints, ball, motion.foot_ground, 2.0))
    assert torch.equal(events, contact_events(ball, motion.ball_known).to(events.dtype))


def test_the_chain_of_the_legs_is_posed_as_the_whole_body_poses_it():
    rotations = axis_angle_to_matrix(torch.randn(2, 45, NUM_JOINTS, 3, generator=torch.Generator().manual_seed(1)))
    root = torch.randn(2, 45, 3)
    for skeleton in (Skeleton.default(), Skeleton.default().scaled(torch.tensor([0.9, 1.1]))):
        joints, world = skeleton.forward_kinematics(rotations, root)
        chain_joints, chain_world = skeleton.forward_kinematics(rotations[..., LEG_CHAIN, :, :], root, LEG_CHAIN)
        assert torch.equal(chain_joints, joints[..., LEG_CHAIN, :])
        assert torch.equal(chain_world, world[..., LEG_CHAIN, :, :])
    with pytest.raises(ValueError, match="not a chain from the pelvis"):
        Skeleton.default().forward_kinematics(rotations[..., :2, :, :], root, (0, 4))


# -- motion cleanup: the foot lock's state machine ---------------------------------------------

def reference_targets(config, toes, labels, state):
    """The foot lock's targets and state history as they were computed before: numpy over the
    whole batch, frame by frame."""
    state = state.copy()
    history = _unchanging(state, toes.shape[1])
    targets = toes.copy()
    for frame in range(toes.shape[1]):
        free, label = toes[:, frame], labels[:, frame]
        locked, anchor = state.locked, state.anchor
        away = np.linalg.norm((free - anchor)[..., [0, 2]], axis=-1) > config.release_distance
        height = free[..., 1]
        grounded = height < config.ground_height
        release = locked & (((label < config.contact_off) & ~grounded) | (height > config.lock_height) | away)
        touch = ~locked & ((label > config.contact_on) | grounded) & (height < config.lock_height)
        locked = (locked & ~release) | touch
        planted = np.stack([free[..., 0], np.full_like(free[..., 0], config.toe_height), free[..., 2]], axis=-1)
        state.anchor = np.where(touch[..., None], planted, anchor)
        state.weight = np.where(locked, np.minimum(state.weight + 1.0 / config.lock_in_frames, 1.0),
                                np.maximum(state.weight - 1.0 / config.release_frames, 0.0))
        state.offset = np.where(locked[..., None], state.anchor - free, state.offset)
        state.locked = locked
        target = free + state.weight[..., None] * state.offset
        arc = config.toe_height + config.step_height * np.sin(np.pi * state.weight)
        target[..., 1] = np.where(locked, target[..., 1], np.maximum(target[..., 1], arc))
        target[..., 1] = np.maximum(target[..., 1], config.toe_height)
        targets[:, frame] = target
        for name in FootLockState.FIELDS:
            getattr(history, name)[:, frame + 1] = getattr(state, name)
    return targets, history


def wandering_toes(batch=6, frames=45, seed=0):
    """Toes [B, F, 2, 3] that step, slide, lift and wander off, and labels [B, F, 2] that flicker
    around the thresholds: every branch of the lock runs."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 30.0
    toes = np.zeros((batch, frames, 2, 3))
    toes[..., 0] = rng.normal(0, 0.3, (batch, 1, 2)) + np.cumsum(rng.normal(0, 0.04, (batch, frames, 2)), axis=1)
    toes[..., 2] = 2.0 * t[None, :, None] + np.cumsum(rng.normal(0, 0.05, (batch, frames, 2)), axis=1)
    toes[..., 1] = 0.025 + np.clip(0.12 * np.sin(2 * np.pi * (1.5 * t[None, :, None] + rng.random((batch, 1, 2)))), -0.02, None)
    labels = np.clip(0.5 + 0.5 * np.sin(2 * np.pi * (1.5 * t[None, :, None] + rng.random((batch, 1, 2))))
                     + rng.normal(0, 0.15, (batch, frames, 2)), 0, 1)
    return toes, labels


def test_the_foot_lock_runs_as_it_did():
    toes, labels = wandering_toes()
    cleanup = MotionCleanup()
    start = FootLockState.free(6)
    start.locked[:3, 0] = True
    start.anchor[:3, 0] = toes[:3, 0, 0] + [0.1, 0.0, -0.05]
    start.weight[:3, 0], start.weight[3, 1] = 1.0, 0.5
    start.offset[3, 1] = [0.05, 0.0, 0.02]
    for config in (CleanupConfig(), CleanupConfig(lock_in_frames=3, release_frames=2, release_distance=0.15)):
        cleanup.config = config
        targets, history = cleanup._targets(toes, labels, start)
        reference, reference_history = reference_targets(config, toes, labels, start)
        np.testing.assert_allclose(targets, reference, rtol=0, atol=1e-12)   # libm's sin against numpy's
        assert not np.array_equal(targets, toes)
        for name in FootLockState.FIELDS:
            assert np.array_equal(getattr(history, name), getattr(reference_history, name)), name
        locked = history.locked[:, 1:]
        assert locked.any() and (~locked).any() and (np.diff(locked.astype(int), axis=1) != 0).any()


def test_bench_compare_times_both_trees_in_turn(tiny_model_dir, tmp_path, capsys):
    source = Path(__file__).resolve().parents[1] / "python_server" / "src"
    assert main(["bench", "compare", "--baseline", str(source), "--model", str(tiny_model_dir),
                 "--rounds", "2", "--calls", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.split() and line.split()[0] in (*SKILLS, "mixed")]
    assert [(fields[0], int(fields[1])) for fields in rows] == [(skill, 1) for skill in SKILLS] + [("mixed", 32)]
    for fields in rows:
        this_p50, this_p99, this_cpu, base_p50, base_p99, base_cpu = map(float, fields[2:8])
        assert 0 < this_p50 <= this_p99 and 0 < base_p50 <= base_p99 and this_cpu > 0 and base_cpu > 0
        # the ratio of the unrounded p50s, against that of the printed ones
        assert float(fields[8].rstrip("x")) == pytest.approx(base_p50 / this_p50, abs=0.02)
    assert main(["bench", "compare", "--baseline", str(tmp_path), "--model", str(tiny_model_dir)]) == 2
    assert "is not a python_server/src folder of smgdiff" in capsys.readouterr().err


# -- the whole served path: the frames played are the ones the plain implementations play ------

def play_frames(engine, skill, generations=4, seed=5):
    player = engine.new_controller(seed=seed)
    chunks = [player.step(Control((0.4, 1.0), 0.9, skill), 15) for _ in range(generations)]
    return {name: np.concatenate([getattr(chunk, name) for chunk in chunks])
            for name in ("root", "rotations", "joints", "ball", "ball_control", "contacts")}


def test_the_shipped_model_plays_the_frames_the_plain_implementations_play(monkeypatch):
    """The shipped model, whose contact guidance fires on dribbles and shots: the frames with
    the closed-form guidance, the Python-float foot lock and Rodrigues' rotations in its IK
    against those with the reference implementations above (and axis_angle_to_matrix) put in
    their place."""
    torch.set_num_threads(1)
    engine = Engine.load(Path(__file__).resolve().parents[1] / "models" / "demo")
    fired = []
    original = ContactGuidance.loss_and_descent

    def counted(self, context):
        loss, descent = original(self, context)
        fired.append(bool((loss > 0).any()))
        return loss, descent
    monkeypatch.setattr(ContactGuidance, "loss_and_descent", counted)
    fast = {skill: play_frames(engine, skill) for skill in ("dribble", "shoot")}
    assert any(fired)
    monkeypatch.setattr(ContactGuidance, "loss_and_descent",
                        lambda self, context: reference_loss_and_descent(self, context.x0))
    monkeypatch.setattr(MotionCleanup, "_targets",
                        lambda self, toes, labels, state: reference_targets(self.config, toes, labels, state))
    monkeypatch.setattr(cleanup_module, "rotation_about", lambda axis, angle: axis_angle_to_matrix(axis * angle[..., None]))
    for skill, frames in fast.items():
        plain = play_frames(engine, skill)
        for name, values in frames.items():
            # float32 rounding of the gradient's other arithmetic order, through the steps after it
            np.testing.assert_allclose(values, plain[name], rtol=0, atol=2e-4, err_msg=f"{skill} {name}")


# -- the wished path and HFTE, batched -----------------------------------------------------------

def reference_wished_trajectory(direction, speed, velocity, feel, frames=45):
    """The wished path as it was computed before: numpy over the batch, frame by frame."""
    dt = 1.0 / 30
    d = direction.double().numpy()
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-6)
    speeds = speed.double().numpy()
    speeds = np.repeat(speeds[:, None], frames, axis=1) if speeds.ndim == 1 else speeds
    v = velocity.double().numpy().copy()
    position, heading = np.zeros_like(v), np.zeros(len(v))
    wanted_heading = np.arctan2(d[:, 0], d[:, 1])
    horizon = int(round(feel.waypoint_horizon * 30))
    turn_step = feel.turn_rate * dt
    out = np.empty((len(v), frames, 4))
    for frame in range(frames):
        if frame >= horizon:
            v = np.zeros_like(v)
        else:
            target = d * speeds[:, frame, None]
            speeding_up = np.linalg.norm(target, axis=-1) >= np.linalg.norm(v, axis=-1)
            limit = np.where(speeding_up, feel.acceleration, feel.deceleration) * dt
            change = target - v
            v = v + change * np.minimum(limit / np.maximum(np.linalg.norm(change, axis=-1), 1e-9), 1.0)[:, None]
        position = position + v * dt
        moving = np.linalg.norm(v, axis=-1) > 0.3
        goal = np.where(moving, np.arctan2(v[:, 0], v[:, 1]), np.where(speeds[:, 0] > 0, heading, wanted_heading))
        turn = np.remainder(goal - heading + np.pi, 2 * np.pi) - np.pi
        heading = heading + np.clip(turn, -turn_step, turn_step)
        out[:, frame] = np.stack([position[:, 0], position[:, 1], np.sin(heading), np.cos(heading)], -1)
    return torch.from_numpy(out).to(direction.dtype)


def test_the_wished_path_is_the_one_numpy_computed():
    generator = torch.Generator().manual_seed(0)
    direction = torch.randn(9, 2, generator=generator)
    direction[0] = 0.0                                     # no direction: keeps its heading
    velocity = 3 * torch.randn(9, 2, generator=generator)
    feels = [ControlFeel(), ControlFeel(acceleration=12.0, deceleration=2.0, turn_rate=1.0, waypoint_horizon=0.8)]
    for speed in (6 * torch.rand(9, generator=generator), 5 * torch.rand(9, 45, generator=generator)):
        for feel in feels:
            wished = wished_trajectory(direction, speed, velocity, feel)
            assert torch.equal(wished, reference_wished_trajectory(direction, speed, velocity, feel))
            # in float64 libm's sin and atan2 against numpy's: the last bits
            torch.testing.assert_close(wished_trajectory(direction.double(), speed, velocity, feel),
                                       reference_wished_trajectory(direction.double(), speed, velocity, feel),
                                       rtol=0, atol=1e-12)
        # one feel per item, as a batch of players with their own feel gets them
        mixed = wished_trajectory(direction, speed, velocity, [feels[i % 2] for i in range(9)])
        for i in range(9):
            assert torch.equal(mixed[i], wished_trajectory(direction[i:i + 1], speed[i:i + 1], velocity[i:i + 1],
                                                           feels[i % 2])[0])
    with pytest.raises(ValueError, match="2 feels for 9 items"):
        wished_trajectory(direction, speed, velocity, feels)


def test_players_with_their_own_feel_get_in_a_batch_the_frames_they_get_alone(engine):
    """The batched wished path and HFTE (one blend per HFTE setting) give each player what it
    gets alone, whatever feel the others have."""
    feels = [ControlFeel(), ControlFeel(hfte_bias=1.2, acceleration=9.0), ControlFeel(),
             ControlFeel(hfte_bias=1.2, acceleration=9.0, hfte_heading_exponent=0.8)]
    controls = [Control((0.3, 1.0), 0.8, "dribble"), Control((1.0, 0.2), 0.5, "move"),
                Control((-1.0, 0.4), 0.9, "trick"), Control((0.0, 1.0), 0.6, "dribble")]

    def play(together):
        players = [engine.new_controller(seed=i, feel=feel) for i, feel in enumerate(feels)]
        chunks = []
        for turn in range(3):
            requests = [(player, control, 15) for player, control in zip(players, controls)]
            chunks.append(engine.step_many(requests) if together else [engine.step_many([r])[0] for r in requests])
        return chunks
    for alone, together in zip(play(False), play(True)):
        for single, batched in zip(alone, together):
            # As in test_controller: batching changes the last float32 bits, which the steps after
            # carry on (metres: a tenth of a millimetre on the paths, the foot lock's IK can grow
            # it to a millimetre on the joints); another player's feel or HFTE setting moves them far more.
            for name in ("wished", "predicted", "blended"):
                np.testing.assert_allclose(batched.trajectory[name], single.trajectory[name], atol=1e-4)
            np.testing.assert_allclose(batched.joints, single.joints, atol=1e-3)


def test_rodrigues_rotation_is_the_axis_angle_rotation():
    generator = torch.Generator().manual_seed(3)
    axis = torch.nn.functional.normalize(torch.randn(500, 3, generator=generator), dim=-1)
    angle = torch.cat([4 * torch.randn(496, generator=generator), torch.tensor([0.0, 1e-7, -1e-5, 3.14159265])])
    torch.testing.assert_close(rotation_about(axis, angle), axis_angle_to_matrix(axis * angle[:, None]),
                               rtol=0, atol=2e-6)


def test_the_same_frames_tool_finds_a_replayed_script_equal_and_a_changed_frame_different(tiny_model_dir, tmp_path):
    """python_server/tools/same_frames.py, which the played ball's speed-ups were checked with."""
    import subprocess
    import sys
    tool = Path(__file__).resolve().parents[1] / "python_server" / "tools" / "same_frames.py"
    first, second, changed = tmp_path / "first.npz", tmp_path / "second", tmp_path / "changed.npz"
    for out in (first, second):
        done = subprocess.run([sys.executable, str(tool), "record", str(out), "--model", str(tiny_model_dir),
                               "--seeds", "1"], capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
    arrays = dict(np.load(first))
    assert {"seed0/3/ball", "batch3/14/root"} <= set(arrays)
    arrays["seed0/3/ball"][5, 1] += 0.25
    np.savez(changed, **arrays)

    def compare(a, b):
        return subprocess.run([sys.executable, str(tool), "compare", str(a), str(b)], capture_output=True, text=True)
    same = compare(first, second)
    assert same.returncode == 0 and "bit for bit" in same.stdout
    different = compare(first, changed)
    assert different.returncode == 1 and "seed0/3/ball: differs by up to 0.25" in different.stdout
    missing = compare(first, tmp_path / "nothing.npz")
    assert missing.returncode == 2 and "same_frames.py record" in missing.stderr
