"""Replay a recorded input stream against a server and check what comes back.

The report: control round trips (p50, p99, max) and the server's own tick and model times,
budget misses, non-finite values, the lowest joint and ball, foot slide and foot-ball distance
at contact events (the evaluation's own metrics), the skills played, how far the player went,
the fastest the ball flew while a shot was played or within a second after (a shot that never
strikes leaves it at dribbling pace), the evaluation's ball physics checks on the served ball
(smgdiff.motion.ball_checks: ghost touches, free-flight deviation, ball on a foot, the strongest
strike's speed and flight bend, the dribble's lead ahead of the pelvis), and each of the recording's assertions with what was measured.
`passed` is false when an assertion fails. The ball's figures are read between resets and new
balls (`control.new_ball`, the feel's ball_return): a new ball is a new ball, not a touch.
"""
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from .. import __version__
from ..timing import summarise
from ..errors import UserError
from ..motion import ball_checks
from ..motion.contact import contact_error, foot_slide
from ..motion.clip import BALL_RADIUS, FPS
from .protocol import Config, Control, Frames, Ping, Reset
from .recording import Recording, unmet_expectations


@dataclass
class Played:
    """Everything the replay received, frame by frame."""

    joints: list = field(default_factory=list)        # [n, 24, 3] per reply
    ball: list = field(default_factory=list)
    ball_control: list = field(default_factory=list)
    contacts: list = field(default_factory=list)
    skills: list = field(default_factory=list)        # one per frame
    round_trip_ms: list = field(default_factory=list)  # one per control
    server_tick_ms: list = field(default_factory=list)
    model_ms: list = field(default_factory=list)      # controls whose tick ran a generation
    seams: int = 0
    resets: list = field(default_factory=list)        # frame counts at which the player was reset
    new_balls: list = field(default_factory=list)     # frames that show a new ball

    def add(self, frames: Frames, round_trip_ms: float) -> None:
        self.joints.append(frames.joints)
        self.ball.append(frames.ball)
        self.ball_control.append(frames.ball_control)
        self.contacts.append(frames.contacts)
        self.skills += [frames.skill] * frames.count
        self.round_trip_ms.append(round_trip_ms)
        self.server_tick_ms.append(frames.timings.tick_ms)
        if frames.timings.model_ms > 0:
            self.model_ms.append(frames.timings.model_ms)
        self.seams += len(frames.seams)
        self.new_balls += [self.frames - frames.count + index for index in frames.new_balls or ()]

    def array(self, name: str) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts) if parts else np.zeros((0,))

    @property
    def frames(self) -> int:
        return len(self.skills)

    def segments(self, breaks: tuple = ()) -> list[slice]:
        """Frame ranges between resets (a reset teleports the player home: no slide across it)
        and the frames `breaks`."""
        bounds = sorted({0, *self.resets, *breaks, self.frames})
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b - a > 1]

    def ball_segments(self) -> list[slice]:
        """Frame ranges of one ball: between resets and new balls."""
        return self.segments(tuple(self.new_balls))


def play(recording: Recording, client, realtime: bool = False, progress=None) -> Played:
    """Send every event of `recording` over `client` (an open session) and gather the replies."""
    played = Played()
    began = time.perf_counter()
    for seq, event in enumerate(recording.events):
        if realtime:
            time.sleep(max(0.0, began + event.t - time.perf_counter()))
        message = event.message
        if isinstance(message, Control):
            sent = time.perf_counter()
            frames = client.control(message.direction, message.intensity, message.skill, frames=message.frames,
                                    time=event.t, seq=seq, new_ball=bool(message.new_ball))
            played.add(frames, (time.perf_counter() - sent) * 1000.0)
        elif isinstance(message, Config):
            client.config(message.feel, seq=seq)
        elif isinstance(message, Reset):
            client.reset(message.seed, seq=seq)
            played.resets.append(played.frames)
        elif isinstance(message, Ping):
            client.ping(seq=seq)
        if progress:
            progress.update(note=f"{played.frames} frames")
    return played


def measure(played: Played, budget_ms: float) -> dict:
    """The report's figures from what was played."""
    joints, ball, ball_control, contacts = (played.array(name) for name in ("joints", "ball", "ball_control", "contacts"))
    finite = all(bool(np.isfinite(a).all()) for a in (joints, ball, ball_control, contacts))
    slides, contact_sum, contact_events, travel, physics = [], 0.0, 0, 0.0, []
    shot = _near_a_shot(played.skills)
    shot_speed = None
    for segment in played.segments():
        segment_joints = torch.from_numpy(joints[segment]).double()
        slide = foot_slide(segment_joints)
        if np.isfinite(slide):
            slides.append((slide, segment.stop - segment.start))
        root = joints[segment, 0, :]
        travel = max(travel, float(np.linalg.norm((root - root[0])[:, [0, 2]], axis=-1).max()))
    for segment in played.ball_segments():
        segment_joints = torch.from_numpy(joints[segment]).double()
        known = torch.from_numpy(ball_control[segment] > 0)
        distance, events = contact_error(segment_joints, torch.from_numpy(ball[segment]).double(), known)
        if events:
            contact_sum, contact_events = contact_sum + distance * events, contact_events + events
        speeds = np.linalg.norm(np.diff(ball[segment], axis=0), axis=-1) * FPS   # frame i -> i + 1
        near = shot[segment][1:]
        if near.any():
            shot_speed = max(shot_speed or 0.0, float(speeds[near].max()))
        physics.append(_ball_physics(segment_joints, torch.from_numpy(ball[segment]).double()))
    return {
        "frames": played.frames, "controls": len(played.round_trip_ms), "generations": played.seams,
        "round_trip_ms": summarise(played.round_trip_ms),
        "server_tick_ms": summarise(played.server_tick_ms),
        "model_ms": summarise(played.model_ms),
        "budget_ms": budget_ms,
        "budget_misses": int(sum(ms > budget_ms for ms in played.round_trip_ms)),
        "finite": finite,
        "lowest_joint_m": round(float(joints[..., 1].min()), 4) if len(joints) else None,
        "lowest_ball_bottom_m": round(float(ball[:, 1].min() - BALL_RADIUS), 4) if len(ball) else None,
        "foot_slide": round(sum(s * n for s, n in slides) / sum(n for _, n in slides), 4) if slides else None,
        "contact_distance_m": round(contact_sum / contact_events, 4) if contact_events else None,
        "contact_events": contact_events,
        "skills_played": sorted(set(played.skills)),
        "travel_m": round(travel, 3),
        "shot_ball_speed_m_s": None if shot_speed is None else round(shot_speed, 2),
        "new_balls": list(played.new_balls),
        **_pooled_physics(physics),
        **_dribble_lead(joints, ball, played.skills),
    }


def _dribble_lead(joints: np.ndarray, ball: np.ndarray, skills: list[str]) -> dict:
    """The evaluation's dribble lead (ball_checks.dribble_lead) over the frames played as a dribble:
    how far ahead of the pelvis the ball runs, on every such frame with the ball within the control
    radius and at a foot's touch; None without one."""
    dribbling = torch.tensor([skill == "dribble" for skill in skills], dtype=torch.bool)
    if not len(ball) or not bool(dribbling.any()):
        return {"dribble_lead_m": None, "dribble_lead_at_touch_m": None}
    lead = ball_checks.dribble_lead(torch.from_numpy(joints).double()[None], torch.from_numpy(ball).double()[None],
                                    dribbling[None])
    return {"dribble_lead_m": _rounded(float(lead["lead"][0]), 3),
            "dribble_lead_at_touch_m": _rounded(float(lead["at_touch"][0]), 3)}


def _ball_physics(joints: torch.Tensor, ball: torch.Tensor) -> dict:
    """The evaluation's ball checks on one stretch of served frames (joints [T, 24, 3], ball
    [T, 3]: the served ball is known on every frame)."""
    joints, ball = joints[None], ball[None]
    known = torch.ones(ball.shape[:2], dtype=torch.bool)
    ghosts, checked = ball_checks.ghost_touches(joints, ball, known)
    flight = ball_checks.free_flight_deviation(joints, ball, known)
    strike = {name: float(value[0]) for name, value in ball_checks.strike_figures(joints, ball, known).items()}
    return {"ghosts": float(ghosts[0].nan_to_num()), "checked": float(checked[0]),
            "deviation": float(flight["max_deviation"][0]), "stretches": float(flight["stretches"][0]),
            "on_foot": float(ball_checks.near_foot(joints, ball)[0].sum()), "frames": ball.shape[1], "strike": strike}


def _rounded(value: float, digits: int):
    return None if not np.isfinite(value) else round(float(value), digits)


def _pooled_physics(stretches: list[dict]) -> dict:
    """The report's ball physics figures over the stretches between resets: ghost touches and the
    frames where one could be seen, the largest free-flight deviation, the share of frames with a
    foot at the ball, and the strike with the fastest release (None without one)."""
    frames = sum(s["frames"] for s in stretches)
    deviations = [s["deviation"] for s in stretches if np.isfinite(s["deviation"])]
    strikes = [s["strike"] for s in stretches if np.isfinite(s["strike"]["release_speed"])]
    strike = max(strikes, key=lambda figures: figures["release_speed"]) if strikes else None
    return {
        "ghost_touches": int(sum(s["ghosts"] for s in stretches)),
        "ghost_checked_frames": int(sum(s["checked"] for s in stretches)),
        "flight_deviation_m": round(max(deviations), 4) if deviations else None,
        "flight_stretches": int(sum(s["stretches"] for s in stretches)),
        "ball_on_foot": round(sum(s["on_foot"] for s in stretches) / frames, 4) if frames else None,
        # each ball's strongest strike (between resets and new balls), in the order played
        "strikes_m_s": [_rounded(s["release_speed"], 2) for s in strikes],
        "strike": None if strike is None else {
            "release_speed_m_s": _rounded(strike["release_speed"], 2), "flight_bend_deg": _rounded(strike["flight_bend"], 3),
            "contact_frames": _rounded(strike["contact_frames"], 0),
            "support_foot_m_s": _rounded(strike["support_foot_speed"], 2)},
    }


def _near_a_shot(skills: list[str], after: int = FPS) -> np.ndarray:
    """[frames] bool: frames played as a shot, or within `after` frames of one."""
    shooting = np.array([skill == "shoot" for skill in skills], bool)
    near = shooting.copy()
    for lag in range(1, after + 1):
        near[lag:] |= shooting[:-lag]
    return near


def check_assertions(assertions, figures: dict) -> list[dict]:
    """Each given assertion with its measured value and whether it holds."""
    if assertions is None:
        return []
    lowest = min(v for v in (figures["lowest_joint_m"], figures["lowest_ball_bottom_m"]) if v is not None)
    strike = figures["strike"] or {}
    struck = sum(speed >= (assertions.min_strike_speed_m_s or 0.0) for speed in figures["strikes_m_s"])
    checks = {
        "finite": (figures["finite"], lambda want, got: got or not want),
        "min_height_m": (lowest, lambda want, got: got >= want),
        "max_tick_p99_ms": (figures["round_trip_ms"]["p99"], lambda want, got: got is not None and got <= want),
        "max_foot_slide": (figures["foot_slide"], lambda want, got: got is None or got <= want),
        "max_contact_distance_m": (figures["contact_distance_m"], lambda want, got: got is None or got <= want),
        "skills_played": (figures["skills_played"], lambda want, got: set(want) <= set(got)),
        "min_travel_m": (figures["travel_m"], lambda want, got: got >= want),
        "min_shot_ball_speed_m_s": (figures["shot_ball_speed_m_s"], lambda want, got: got is not None and got >= want),
        "max_ghost_touches": (figures["ghost_touches"], lambda want, got: got <= want),
        "max_flight_deviation_m": (figures["flight_deviation_m"], lambda want, got: got is None or got <= want),
        "min_strike_speed_m_s": (strike.get("release_speed_m_s"), lambda want, got: got is not None and got >= want),
        "max_strike_bend_deg": (strike.get("flight_bend_deg"), lambda want, got: got is not None and got <= want),
        "min_strikes": (struck, lambda want, got: got >= want),
    }
    results = []
    for name, (measured, holds) in checks.items():
        wanted = getattr(assertions, name)
        if wanted is not None:
            wanted = list(wanted) if isinstance(wanted, tuple) else wanted
            results.append({"assertion": name, "expected": wanted, "measured": measured,
                            "passed": bool(holds(wanted, measured))})
    return results


def replay_recording(recording: Recording, client, realtime: bool = False, budget_ms: float = 1000.0 / 30,
                     progress=None) -> tuple[dict, Played]:
    """Open a session with the recording's seed and feel, play it, close it: (report, played)."""
    welcome = client.hello(seed=recording.header.seed, feel=recording.header.feel,
                           client=f"smgdiff-replay {__version__}")
    unmet = unmet_expectations(recording.header.expect, welcome)
    if unmet:
        raise UserError("the server does not offer what the recording expects: " + "; ".join(unmet))
    played = play(recording, client, realtime, progress)
    client.bye()
    figures = measure(played, budget_ms)
    assertions = check_assertions(recording.header.assertions, figures)
    report = {"recording": recording.header.name, "seed": recording.header.seed, "server": welcome.server,
              "model": {"trajectory": welcome.model.trajectory, "motion": welcome.model.motion},
              "realtime": realtime, **figures, "assertions": assertions,
              "passed": all(check["passed"] for check in assertions)}
    return report, played


def summary_lines(report: dict) -> list[str]:
    """The report in a few lines for a terminal."""
    trip, model = report["round_trip_ms"], report["model_ms"]
    strike = report["strike"] and ", ".join(f"{name} {value}" for name, value in report["strike"].items())
    lines = [f"{report['recording']}: {report['frames']} frames, {report['generations']} generations, "
             f"server {report['server']}, model {report['model']['motion']}",
             f"  round trip ms p50 {trip['p50']} p99 {trip['p99']} max {trip['max']}; model ms p50 {model['p50']} "
             f"p99 {model['p99']}; {report['budget_misses']} over the {report['budget_ms']:.1f} ms budget",
             f"  finite {report['finite']}, lowest joint {report['lowest_joint_m']} m, lowest ball bottom "
             f"{report['lowest_ball_bottom_m']} m, foot slide {report['foot_slide']}, contact distance "
             f"{report['contact_distance_m']} m over {report['contact_events']} events, travelled {report['travel_m']} m, "
             f"skills {', '.join(report['skills_played'])}, fastest ball near a shot "
             f"{report['shot_ball_speed_m_s']} m/s, new balls at frames {report['new_balls'] or 'none'}",
             f"  ball physics: {report['ghost_touches']} ghost touches in {report['ghost_checked_frames']} frames "
             f"checked, largest free-flight deviation {report['flight_deviation_m']} m over "
             f"{report['flight_stretches']} flights, ball on a foot {report['ball_on_foot']}, strike {strike}, each "
             f"ball's strike {report['strikes_m_s']} m/s, dribble lead {report['dribble_lead_m']} m "
             f"({report['dribble_lead_at_touch_m']} m at a touch)"]
    for check in report["assertions"]:
        verdict = "ok  " if check["passed"] else "FAIL"
        lines.append(f"  {verdict} {check['assertion']}: expected {check['expected']}, measured {check['measured']}")
    lines.append("  passed" if report["passed"] else "  FAILED")
    return lines
