"""`smgdiff replay` of the shipped recordings against a real server on the shipped model, the
report's figures on constructed frames, and `smgdiff bench server`."""
import json
from pathlib import Path

import numpy as np
import pytest

from smgdiff.cli import main
from smgdiff.server.recording import Assertions, read_recording
from smgdiff.server.replay import Played, check_assertions, measure

ROOT = Path(__file__).resolve().parents[1]
RECORDINGS = sorted((ROOT / "tests" / "recordings").glob("*.jsonl"))


def test_the_shipped_recordings_cover_every_skill_and_switch_skills():
    skills, switches = set(), 0
    for path in RECORDINGS:
        played = [event.message.skill for event in read_recording(path).events if event.message.TYPE == "control"]
        skills |= set(played)
        switches += sum(a != b for a, b in zip(played, played[1:]))
    assert skills == {"dribble", "trick", "shoot", "stand", "celebrate", "move"}
    assert switches >= 5


@pytest.mark.parametrize("transport", ["zmq", "tcp", "ws"])
def test_every_shipped_recording_replays_and_its_assertions_hold(demo_server, transport, tmp_path):
    report_path = tmp_path / "report.json"
    code = main(["replay", *map(str, RECORDINGS), "--server", f"{transport}://127.0.0.1:{demo_server.ports[transport]}",
                 "--report", str(report_path)])
    reports = json.loads(report_path.read_text())
    assert code == 0, [check for report in reports for check in report["assertions"] if not check["passed"]]
    assert [report["file"] for report in reports] == [str(path) for path in RECORDINGS]
    for report, path in zip(reports, RECORDINGS):
        controls = [e for e in read_recording(path).events if e.message.TYPE == "control"]
        assert report["frames"] == sum(e.message.frames for e in controls) and report["controls"] == len(controls)
        assert report["passed"] and report["finite"] and report["round_trip_ms"]["p99"] > 0


def test_the_same_recording_and_seed_give_the_same_frames(demo_server, tmp_path):
    address = f"zmq://127.0.0.1:{demo_server.ports['zmq']}"
    reports = []
    for run in range(2):
        out = tmp_path / f"run{run}.json"
        assert main(["replay", str(RECORDINGS[0]), "--server", address, "--report", str(out)]) == 0
        reports.append(json.loads(out.read_text()))
    for key in ("foot_slide", "contact_distance_m", "lowest_joint_m", "travel_m", "generations"):
        assert reports[0][key] == reports[1][key]


def test_replay_draws_a_gif(demo_server, tmp_path):
    out = tmp_path / "replay.gif"
    assert main(["replay", str(RECORDINGS[0]), "--server", f"tcp://127.0.0.1:{demo_server.ports['tcp']}",
                 "--gif", str(out)]) == 0
    assert out.read_bytes()[:6] == b"GIF89a"


def test_a_failed_assertion_fails_the_replay(demo_server, tmp_path):
    strict = tmp_path / "strict.jsonl"
    lines = RECORDINGS[0].read_text().splitlines()
    header = json.loads(lines[0])
    header["assertions"]["min_travel_m"] = 1000.0
    strict.write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    assert main(["replay", str(strict), "--server", f"zmq://127.0.0.1:{demo_server.ports['zmq']}"]) == 1


def test_no_server_is_an_error_that_says_what_to_do(tmp_path, capsys):
    assert main(["replay", str(RECORDINGS[0]), "--server", "tcp://127.0.0.1:9", "--timeout", "0.5"]) == 2
    assert "start one with `make serve`" in capsys.readouterr().err


def frames_of(joints, ball, skills):
    played = Played()
    played.joints, played.ball = [joints], [ball]
    played.ball_control, played.contacts = [np.ones(len(joints))], [np.zeros((len(joints), 6))]
    played.skills = skills
    return played


def test_the_report_measures_travel_height_and_slide_of_constructed_frames():
    frames = 31
    joints = np.zeros((frames, 24, 3))
    joints[:, :, 1] = 0.5
    joints[:, [10, 11], 1] = 0.01                     # toes on the ground...
    joints[:, :, 2] = np.arange(frames)[:, None] * 0.1  # ...dragged along with the root at 3 m/s
    ball = np.zeros((frames, 3))
    ball[:, 1] = 0.11 - 0.02                          # 2 cm into the ground
    figures = measure(frames_of(joints, ball, ["dribble"] * frames), budget_ms=33.3)
    assert figures["travel_m"] == pytest.approx(3.0)
    assert figures["foot_slide"] == pytest.approx(1.0)
    assert figures["lowest_ball_bottom_m"] == pytest.approx(-0.02)
    assert figures["lowest_joint_m"] == pytest.approx(0.01)
    checks = {c["assertion"]: c["passed"] for c in check_assertions(
        Assertions(min_height_m=-0.01, min_travel_m=2.0, max_foot_slide=0.5, skills_played=("dribble",)), figures)}
    assert checks == {"min_height_m": False, "min_travel_m": True, "max_foot_slide": False, "skills_played": True}


def test_the_report_measures_how_fast_the_ball_flies_near_a_shot():
    frames = 60
    joints = np.zeros((frames, 24, 3))
    ball = np.zeros((frames, 3))
    ball[:, 2] = np.arange(frames) * 0.1                  # dribbled along at 3 m/s ...
    ball[40:, 2] = ball[40, 2] + np.arange(20) * 0.6      # ... then struck: 18 m/s from frame 40
    shot_late = ["dribble"] * 20 + ["shoot"] * 5 + ["dribble"] * 35      # struck 15 frames after the shot
    figures = measure(frames_of(joints, ball, shot_late), budget_ms=33.3)
    assert figures["shot_ball_speed_m_s"] == pytest.approx(18.0)
    never = measure(frames_of(joints[:30], ball[:30], ["dribble"] * 10 + ["shoot"] * 20), budget_ms=33.3)
    assert never["shot_ball_speed_m_s"] == pytest.approx(3.0)           # a shot that never struck
    assert measure(frames_of(joints, ball, ["dribble"] * frames), budget_ms=33.3)["shot_ball_speed_m_s"] is None
    check = lambda figures: check_assertions(Assertions(min_shot_ball_speed_m_s=8.0), figures)[0]["passed"]  # noqa: E731
    assert check(figures) and not check(never)


def test_the_report_reads_the_ball_physics_of_the_served_frames():
    """A foot strikes a lying ball at frame 20 and it flies by free-ball physics: no ghost touch,
    a straight flight, the strike's speed. The same ball turned sideways by 90 degrees in the air
    with no foot near (as the model's own ball did): ghost touches, a bent flight, and the
    assertions say so."""
    from smgdiff.motion.physics import free_flight
    from smgdiff.skeleton import JOINT_INDEX
    frames = 60
    joints = np.full((frames, 24, 3), 30.0)
    ball = np.zeros((frames, 3))
    ball[:, 1] = 0.11
    ball[:21, 2] = 1.0
    ball[21:] = free_flight(ball[20], np.array([0.0, 4.0, 20.0]), frames - 21)
    joints[:21, JOINT_INDEX["r_foot"]] = ball[:21] - [0.0, 0.0, 0.13]      # the foot at the ball to the strike
    joints[:, JOINT_INDEX["l_foot"]] = [0.2, 0.02, 0.9]                      # the support foot planted
    straight = measure(frames_of(joints, ball, ["shoot"] * frames), budget_ms=33.3)
    bent_ball = ball.copy()
    bent_ball[31:] = free_flight(ball[30], np.array([15.0, 2.0, 0.0]), frames - 31)
    bent = measure(frames_of(joints, bent_ball, ["shoot"] * frames), budget_ms=33.3)
    assert straight["ghost_touches"] == 0 and straight["ghost_checked_frames"] > 30
    assert straight["flight_deviation_m"] < 1e-4 and straight["flight_stretches"] == 1
    assert straight["strike"]["release_speed_m_s"] == pytest.approx(20.4, abs=0.3)
    assert straight["strike"]["flight_bend_deg"] < 0.01 and straight["strike"]["support_foot_m_s"] == 0.0
    assert straight["ball_on_foot"] == pytest.approx(21 / 60, abs=0.02)
    assert bent["ghost_touches"] >= 1 and bent["flight_deviation_m"] > 1.0 and bent["strike"]["flight_bend_deg"] > 45
    wanted = Assertions(max_ghost_touches=0, max_flight_deviation_m=0.01, min_strike_speed_m_s=12.0,
                        max_strike_bend_deg=1.0)
    assert all(check["passed"] for check in check_assertions(wanted, straight))
    failed = {check["assertion"] for check in check_assertions(wanted, bent) if not check["passed"]}
    assert failed == {"max_ghost_touches", "max_flight_deviation_m", "max_strike_bend_deg"}


def test_the_report_reads_the_dribbles_lead_ahead_of_the_pelvis():
    """A body running along +x (its hips across z) with the ball 0.7 m ahead on its dribble frames
    and a foot at the ball on every fourth of them (0.5 m ahead there), then standing with the ball
    behind: the lead reads the dribble frames only; without a dribble there is none."""
    from smgdiff.skeleton import JOINT_INDEX
    frames = 40
    joints = np.full((frames, 24, 3), 0.0)
    joints[:, :, 0] = np.arange(frames)[:, None] * 0.1
    joints[:, JOINT_INDEX["pelvis"], 1] = 0.9
    joints[:, JOINT_INDEX["l_hip"]] = joints[:, 0] + [0.0, 0.0, -0.1]     # facing +x: the left hip at -z
    joints[:, JOINT_INDEX["r_hip"]] = joints[:, 0] + [0.0, 0.0, 0.1]
    for foot in ("l_ankle", "r_ankle", "l_foot", "r_foot"):
        joints[:, JOINT_INDEX[foot]] = joints[:, 0] + [0.0, -0.88, 0.5]   # feet off the ball but for touches
    ball = joints[:, 0] + [0.7, -0.79, 0.0]
    touches = np.arange(0, 30, 4)
    ball[touches] = joints[touches, 0] + [0.5, -0.79, 0.0]
    joints[touches, JOINT_INDEX["r_foot"]] = ball[touches] - [0.13, 0.0, 0.0]
    ball[30:] = joints[30:, 0] + [-1.0, -0.79, 0.0]                        # behind, standing
    skills = ["dribble"] * 30 + ["stand"] * 10
    figures = measure(frames_of(joints, ball, skills), budget_ms=33.3)
    assert figures["dribble_lead_m"] == pytest.approx((0.7 * (30 - len(touches)) + 0.5 * len(touches)) / 30, abs=1e-3)
    assert figures["dribble_lead_at_touch_m"] == pytest.approx(0.5, abs=1e-3)
    standing = measure(frames_of(joints, ball, ["stand"] * frames), budget_ms=33.3)
    assert standing["dribble_lead_m"] is None and standing["dribble_lead_at_touch_m"] is None


def test_bench_server_prints_a_row_per_client_count(tiny_model_dir, capsys):
    assert main(["bench", "server", "--model", str(tiny_model_dir), "--clients", "1", "3", "--seconds", "1"]) == 0
    printed = capsys.readouterr().out
    assert "eager execution" in printed                  # the server's path, passed on as --execution
    rows = [line.split() for line in printed.splitlines() if line.strip()[:1].isdigit()]
    assert [row[0] for row in rows] == ["1", "3"]
    assert all(row[1] == "eager" and int(row[2]) > 0 for row in rows)   # the path; controls answered
    assert float(rows[1][-3]) > 1.0                      # three clients share generation batches


def test_bench_transports_prints_a_row_per_transport(tiny_model_dir, capsys):
    assert main(["bench", "transports", "--model", str(tiny_model_dir), "--pings", "20"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.split()[:1] in (["zmq"], ["tcp"], ["ws"])]
    assert [row[0] for row in rows] == ["zmq", "tcp", "ws"]
    assert all(int(row[1]) == 20 and 0 < float(row[2]) <= float(row[3]) <= float(row[4]) for row in rows)
