import json

import numpy as np
import pytest

from smgdiff.data.soccerx import MANIFEST
from smgdiff.data.splits import GROUPS, draw_groups, load_split, manifest_groups, split_clips
from smgdiff.data.synth.players import sample_players, split_of
from smgdiff.errors import UserError
from test_windows import players_clips, walking_clip


def players_of(split, group):
    return {clip.player for clip in split.group(group)} - {None}


def assert_disjoint_and_whole(split, clips):
    names = [clip.name for group in GROUPS for clip in split.group(group)]
    assert sorted(names) == sorted(clip.name for clip in clips)
    for first, second in (("train", "validation"), ("train", "test"), ("validation", "test")):
        assert not players_of(split, first) & players_of(split, second), f"a player in {first} and {second}"


def test_performers_are_drawn_whole_into_three_groups_the_same_each_time():
    clips = players_clips(players=12)
    split = split_clips(clips, seed=0)
    assert split.rule == "performer"
    assert_disjoint_and_whole(split, clips)
    assert [len(split.players(group)) for group in GROUPS] == [8, 2, 2]
    again = split_clips(list(reversed(clips)), seed=0)
    assert all(again.players(group) == split.players(group) for group in GROUPS)
    assert any(split_clips(clips, seed=seed).players("test") != split.players("test") for seed in (1, 2, 3))


def test_three_performers_give_one_to_each_group_and_two_are_split_by_clip():
    assert [len(draw_groups(["a", "b", "c"])[group]) for group in GROUPS] == [1, 1, 1]
    split = split_clips(players_clips(players=2, per_player=40))
    assert split.rule == "clip name" and split.validation and split.test


def test_the_manifest_names_the_groups_and_may_not_repeat_a_player():
    clips = players_clips(players=6)
    groups = {"train": ["p0", "p1", "p2", "p3"], "validation": ["p4"], "test": ["p5"]}
    split = split_clips(clips, groups=groups)
    assert split.rule == "manifest" and [split.players(g) for g in GROUPS] == [groups[g] for g in GROUPS]
    with pytest.raises(UserError, match="p4 in both validation and test"):
        split_clips(clips, groups={**groups, "test": ["p4", "p5"]})


def test_clips_without_performers_go_by_name_and_never_move():
    clips = [walking_clip(f"clip{i}", frames=56) for i in range(300)]
    split = split_clips(clips, seed=0)
    assert split.rule == "clip name"
    assert_disjoint_and_whole(split, clips)
    assert 25 < len(split.validation) < 80 and 25 < len(split.test) < 80
    fewer = split_clips(clips[:150], seed=0)
    for group in GROUPS:
        assert {c.name for c in fewer.group(group)} == {c.name for c in split.group(group) if c in clips[:150]}


def test_built_in_players_fall_in_40_10_10_by_position_without_changing_their_draws():
    groups = [split_of(index, 60, 1 / 6) for index in range(60)]
    assert [groups.count(group) for group in GROUPS] == [40, 10, 10]
    assert groups[:40] == ["train"] * 40 and groups[-10:] == ["test"] * 10
    # The split does not consume random draws: a player's body is the same whatever the count.
    body = [{**p.to_json(), "split": None} for p in sample_players(36, np.random.default_rng(1))[:5]]
    assert body == [{**p.to_json(), "split": None} for p in sample_players(5, np.random.default_rng(1))]
    few = [split_of(index, 2, 1 / 6) for index in range(2)]
    assert few == ["train", "test"]


def test_a_version_2_manifest_without_validation_players_falls_back_to_a_draw(tmp_path, capsys):
    clips = players_clips(players=12)
    (tmp_path / MANIFEST).write_text(json.dumps({"split": {"train": [f"p{i}" for i in range(9)],
                                                           "test": ["p9", "p10", "p11"]}}))
    assert manifest_groups(tmp_path) is None
    assert "names no validation players" in capsys.readouterr().err
    assert load_split(tmp_path, clips).rule == "performer"
