"""Control feel, wished paths and HFTE blending."""
import dataclasses
import math

import pytest
import torch

from smgdiff.control.feel import ControlFeel, feel_schema
from smgdiff.control.hfte import blend_weights, hfte_blend
from smgdiff.control.wish import waypoints, wished_trajectory
from smgdiff.errors import UserError


def path(direction, speed, velocity=(0.0, 0.0), feel=None):
    return wished_trajectory(torch.tensor([direction]), torch.tensor([speed]), torch.tensor([velocity]),
                             feel or ControlFeel())[0]


def test_speed_follows_intensity_per_skill():
    feel = ControlFeel()
    assert feel.speed("move", 0.0) == 0.0
    assert feel.speed("move", 0.02) == 0.0  # inside the deadzone
    assert feel.speed("move", 1.0) == pytest.approx(7.0)
    assert feel.speed("dribble", 1.0) == pytest.approx(5.5)
    assert feel.speed("stand", 1.0) == 0.0
    assert feel.speed("move", 0.3) < feel.speed("move", 0.6) < feel.speed("move", 0.9)


def test_live_changes_are_validated_and_leave_the_original_alone():
    feel = ControlFeel()
    faster = feel.updated({"speeds": {"move": (2.0, 8.0)}, "apply_frames": 10})
    assert faster.speed("move", 1.0) == pytest.approx(8.0) and faster.apply_frames == 10
    assert faster.speeds["dribble"] == feel.speeds["dribble"]
    assert feel.apply_frames == 15
    with pytest.raises(UserError, match="unknown ControlFeel fields"):
        feel.updated({"jump_height": 2})
    with pytest.raises(UserError, match="apply_frames"):
        feel.updated({"apply_frames": 100})
    with pytest.raises(UserError, match="speeds"):
        feel.updated({"speeds": {"move": (5.0, 1.0)}})



def test_the_schema_is_the_range_the_feel_accepts():
    """Every field's schema range is exactly what validation lets through: both ends pass, a
    step beyond either end is refused, and the defaults are ControlFeel's own."""
    schema = feel_schema()
    assert [entry["name"] for entry in schema] == [spec.name for spec in dataclasses.fields(ControlFeel)]
    defaults = ControlFeel().to_dict()
    for entry in schema:
        name, kind = entry["name"], entry["type"]
        assert entry["help"] and set(entry) <= {"name", "type", "unit", "min", "max", "options", "default", "help"}
        if kind == "speeds":
            assert entry["default"] == {skill: list(pair) for skill, pair in defaults[name].items()}
            ControlFeel().updated({name: {"move": (entry["min"], entry["max"])}})
            for pair in ((entry["min"] - 0.01, 1.0), (1.0, entry["max"] + 0.01)):
                with pytest.raises(UserError, match="speeds"):
                    ControlFeel().updated({name: {"move": pair}})
        elif kind == "str":
            assert entry["default"] == defaults[name]
            for option in entry["options"]:
                assert getattr(ControlFeel().updated({name: option}), name) == option
            with pytest.raises(UserError, match=name):
                ControlFeel().updated({name: "sometimes"})
        else:
            assert entry["default"] == defaults[name] and type(entry["default"]) is {"int": int, "float": float}[kind]
            step = 1 if kind == "int" else 1e-6
            cast = int if kind == "int" else float
            for edge in (entry["min"], entry["max"]):
                assert getattr(ControlFeel().updated({name: cast(edge)}), name) == edge
            for outside in (entry["min"] - step, entry["max"] + step):
                with pytest.raises(UserError, match=f"{name} must be"):
                    ControlFeel().updated({name: cast(outside)})

def test_a_held_direction_accelerates_at_the_feel_rate_to_the_target_speed():
    feel = ControlFeel(acceleration=4.0)
    wished = path((0.0, 1.0), 6.0, feel=feel)
    step = (wished[1:, :2] - wished[:-1, :2]).norm(dim=-1) * 30
    assert step[0] == pytest.approx(4.0 / 30 * 2, rel=0.1)  # speed after two frames of 4 m/s^2
    assert step[-1] == pytest.approx(6.0, rel=1e-3)         # reached within 1.5 s
    assert torch.all(step[1:] >= step[:-1] - 1e-5)
    assert torch.allclose(wished[:, 0], torch.zeros(45), atol=1e-5)  # straight ahead: x stays 0


def test_a_new_direction_curves_the_path_and_the_heading_follows():
    wished = path((1.0, 0.0), 5.0, velocity=(0.0, 3.0))
    assert wished[0, 1] > 0.05                 # still carried forward at first
    assert wished[-1, 0] > 2.0                 # ends up going to +x
    heading = torch.atan2(wished[:, 2], wished[:, 3])
    assert heading[-1] == pytest.approx(math.pi / 2, abs=0.05)
    assert torch.all(heading[1:] >= heading[:-1] - 1e-5)  # turns one way, no wobble


def test_letting_go_brakes_to_a_stop_and_keeps_the_heading():
    wished = path((0.0, 0.0), 0.0, velocity=(0.0, 4.0))
    step = (wished[1:, :2] - wished[:-1, :2]).norm(dim=-1) * 30
    assert step[-1] < 1e-4
    assert torch.allclose(wished[:, 2], torch.zeros(45), atol=1e-4)  # heading stays 0 (+Z)


def test_standing_with_a_direction_turns_on_the_spot():
    wished = path((-1.0, 0.0), 0.0)
    assert wished[:, :2].abs().max() < 1e-6
    heading = torch.atan2(wished[-1, 2], wished[-1, 3])
    assert heading == pytest.approx(-math.pi / 2, abs=0.05)


def test_a_shots_run_brakes_into_the_strike_and_settles():
    feel = ControlFeel(shot_brake=1.0, shot_strike_speed=0.4)
    t = torch.linspace(0, 2.5, 76).numpy()
    share = feel.shot_speed_share(t)
    assert share[0] == pytest.approx(1.0)
    assert feel.shot_speed_share(1.0) == pytest.approx(0.4)                 # at the strike
    assert feel.shot_speed_share(0.5) == pytest.approx(0.7)                 # braking evenly
    assert feel.shot_speed_share(1.5) == pytest.approx(0.4 * 2 / 3)         # settled half a second on
    assert feel.shot_speed_share(2.5) == pytest.approx(0.4 * 2 / 3)
    assert (share[1:] <= share[:-1] + 1e-12).all()
    later = ControlFeel(shot_brake=2.0).shot_speed_share(1.0)
    assert later > feel.shot_speed_share(1.0)
    for bad, message in (({"shot_strike_speed": 1.5}, "shot_strike_speed"), ({"shot_brake": 0.0}, "shot_brake")):
        with pytest.raises(UserError, match=message):
            ControlFeel().updated(bad)


def test_a_wished_path_follows_a_speed_per_frame():
    """Speeds [B, frames] are the speed wished at each frame: the path slows with them, at the
    feel's braking rate at most."""
    feel = ControlFeel(deceleration=20.0)
    speeds = torch.linspace(3.0, 1.0, 45)[None]
    wished = wished_trajectory(torch.tensor([[0.0, 1.0]]), speeds, torch.tensor([[0.0, 3.0]]), feel)[0]
    step = (wished[1:, :2] - wished[:-1, :2]).norm(dim=-1) * 30
    assert torch.allclose(step, speeds[0, 1:], atol=0.05)
    with pytest.raises(ValueError, match="speed must be"):
        wished_trajectory(torch.tensor([[0.0, 1.0]]), torch.ones(1, 10), torch.zeros(1, 2), feel)


def test_waypoints_are_read_at_the_model_frames():
    wished = path((0.0, 1.0), 3.0)[None]
    marks = waypoints(wished)
    assert marks.shape == (1, 3, 4)
    assert torch.equal(marks[0, -1], wished[0, 44])


def test_hfte_keeps_the_near_future_and_takes_the_far_future():
    weights = blend_weights(45, 0.4, torch.zeros(1))
    assert weights[0] < 0.05 and weights[-1] == 1.0
    assert torch.all(weights[1:] > weights[:-1])
    old = torch.zeros(1, 45, 4)
    old[..., 3] = 1.0
    new = old.clone()
    new[..., 0] = 1.0                       # the new plan is 1 m to the side
    new[..., 2], new[..., 3] = 1.0, 0.0     # and faces +x
    blended = hfte_blend(old, new, 0.4, 2.2)
    assert blended[0, 0, 0] < 0.05 and blended[0, -1, 0] == pytest.approx(1.0)
    assert torch.allclose(blended[..., 2:].norm(dim=-1), torch.ones(1, 45))
    # Headings hand over sooner than positions (the larger exponent): facing answers first.
    heading = torch.atan2(blended[0, :, 2], blended[0, :, 3])
    assert heading[10] / (math.pi / 2) > 2 * blended[0, 10, 0]
