"""One player driven by input: the server's per-session state and the batched model calls.

A `Controller` holds one player's state in the world frame: the last ten frames played (the
model's past), the 45 frames of the newest generation and how many of them have been played,
the ball and its own random generator. The `Engine` owns the models and steps any number of
controllers at once, putting every generation that falls due in the same call through the
model as one batch.

Per generation (all in the canonical frame of the last frame played):
  input -> wished path -> waypoints -> TGM trajectory -> HFTE blend with what the body is doing
  -> motion denoiser (+ contact guidance) -> 45 frames, back in the world -> motion cleanup
  (smgdiff.motion.cleanup: seam inertialization, pose and ball smoothing, foot lock), whose state
  (which toe is pinned where) carries on from the last frame played.
A generation falls due after `feel.apply_frames` frames (the first after a start or reset
`phase` frames later: the server spreads sessions that start together over its ticks), when the
45 frames run out, or at once
on a sharp input change (a new skill, a large turn, a jump in intensity). A shot's wished run
brakes into the strike over `feel.shot_brake` seconds, from the frame the shot began or, when
the ball was out of reach then, from the first generation that has it in reach: the model
strikes where the path it is given slows, as the data's shots do, and never on a steady run.

The ball (smgdiff.motion.played_ball, the engine's `ball_rule`): by default free-ball physics
always moves it, and a generation that started with the ball within reach (w_b > 0 at its anchor
frame) touches it where a foot of the frames played is at it, sending it where the model puts it;
a shot flies on from its strike and a loose ball rolls to rest where the player can reach it
again. The frames kept as the model's past always carry the ball where it really is.

A new ball (`Controller.new_ball`: the protocol's `control.new_ball`, or the feel's automatic
`ball_return` once the ball has been out of play for `ball_return_delay`) replaces the
ball: it lies still at the feet of the last frame played (played_ball.ball_at_feet), the past the
model sees shows it lying there (played_ball.with_still_ball), and a new generation starts at
once, so the model plays with it from the next frame.
"""
import hashlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..motion.window import ANCHOR_FRAME, FUTURE
from ..models.guidance import GuidanceConfig
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE, Pipeline
from ..motion.canonical import Anchor, to_canonical, to_world
from ..motion.cleanup import CleanupConfig, CleanupResult, FootLockState, MotionCleanup
from ..motion.clip import FPS
from ..motion.features import ball_in_reach, decode_features
from ..motion.layout import Slices
from ..motion.played_ball import (DEFAULT_BALL_RULE, PlayedBalls, ball_at_feet, off_ball, out_of_play, touch_plan,
                                  with_ball, with_still_ball, without_ball)
from ..motion.trajectory import to_canonical_trajectory, to_world_trajectory, trajectory_from_features
from ..rotations import matrix_to_quaternion, yaw_matrix
from ..skeleton import NUM_JOINTS, Skeleton
from ..skills import SKILLS
from ..stages import stage
from .feel import ControlFeel
from .hfte import hfte_blend
from .start import standing_start
from .wish import waypoints, wished_trajectory

_VELOCITY_FRAMES = 3     # the current velocity is the root's mean velocity over the last 3 frames


_NO_DIRECTION = 1e-6     # a direction shorter than this is no direction


@dataclass
class Control:
    """One control message's input. `direction` may have any finite length (a client's stick,
    or 1e308): it is kept as a unit vector or (0, 0), so no length reaches the model in float32,
    where a huge one would overflow to infinity and the generation to NaN."""

    direction: tuple[float, float]   # (x, z) in the world frame; any length, zero = no direction
    intensity: float                 # 0..1
    skill: str

    def __post_init__(self):
        self.direction = unit_direction(*self.direction)

    def heading(self) -> float | None:
        """The direction's heading (atan2(x, z)), None for a zero direction."""
        x, z = self.direction
        return math.atan2(x, z) if (x, z) != (0.0, 0.0) else None


def unit_direction(x: float, z: float) -> tuple[float, float]:
    """(x, z) scaled to length 1, or (0, 0) when shorter than _NO_DIRECTION; dividing by the larger
    component first keeps the length itself from overflowing (hypot(1e308, 1e308) is inf)."""
    x, z = float(x), float(z)
    if not (math.isfinite(x) and math.isfinite(z)):
        raise ValueError(f"a direction must be finite, got ({x}, {z})")
    scale = max(abs(x), abs(z))
    if scale == 0.0:
        return 0.0, 0.0
    x, z = x / scale, z / scale
    length = math.hypot(x, z)
    if scale * length <= _NO_DIRECTION:
        return 0.0, 0.0
    return x / length, z / length


@dataclass
class FrameChunk:
    """Frames a step played, as the `frames` message carries them (numpy float32)."""

    start_frame: int
    skill: str
    root: np.ndarray            # [n, 3]
    rotations: np.ndarray       # [n, 24, 4] quaternions (w, x, y, z); joint 0 world, others local
    joints: np.ndarray          # [n, 24, 3] world positions on the default skeleton
    ball: np.ndarray            # [n, 3]
    ball_control: np.ndarray    # [n] w_b where the model moves the ball, 0 where physics does
    contacts: np.ndarray        # [n, 6] foot-ground (4) then foot-ball (2), 0..1
    seams: list[int]            # indices of frames that begin a new generation
    new_balls: list[int]        # indices of frames that show a new ball
    trajectory: dict | None     # {"frame", "wished", "predicted", "blended" ([45, 4] world)}
    model_ms: float = 0.0       # time of the generations this step needed (their whole batch)
    batch: int = 0              # sessions that shared the largest of those batches

    @property
    def count(self) -> int:
        return len(self.root)

    @staticmethod
    def joined(chunks: list["FrameChunk"]) -> "FrameChunk":
        """Consecutive chunks of one controller as one (the newest skill and trajectory)."""
        if len(chunks) == 1:
            return chunks[0]
        offsets = np.cumsum([0] + [chunk.count for chunk in chunks[:-1]])
        arrays = {name: np.concatenate([getattr(chunk, name) for chunk in chunks])
                  for name in ("root", "rotations", "joints", "ball", "ball_control", "contacts")}
        return FrameChunk(start_frame=chunks[0].start_frame, skill=chunks[-1].skill, **arrays,
                          seams=[int(offset) + seam for chunk, offset in zip(chunks, offsets) for seam in chunk.seams],
                          new_balls=[int(offset) + frame for chunk, offset in zip(chunks, offsets)
                                     for frame in chunk.new_balls],
                          trajectory=chunks[-1].trajectory, model_ms=sum(chunk.model_ms for chunk in chunks),
                          batch=max(chunk.batch for chunk in chunks))


@dataclass
class _Generation:
    """The newest 45 frames and what the client draws of them."""

    features: torch.Tensor          # [45, 160] world, as the model made them
    root: np.ndarray
    rotations: np.ndarray
    joints: np.ndarray
    ball: np.ndarray                # [45, 3], NaN where the model gives no ball
    ball_velocity: np.ndarray       # [45, 3]
    ball_weight: np.ndarray         # [45]
    contacts: np.ndarray
    trajectory: dict
    cleanup: CleanupResult | None   # its cleanup (the foot lock before and after each frame)
    played: int = 0
    later: int = 0                  # frames it plays beyond feel.apply_frames (the controller's phase)


@dataclass
class _Output:
    frames: list = field(default_factory=list)   # (generation, index, ball, ball_control)
    seams: list = field(default_factory=list)
    new_balls: list = field(default_factory=list)
    model_ms: float = 0.0
    batch: int = 0


class Controller:
    """One player. Create it with `Engine.new_controller`."""

    def __init__(self, engine: "Engine", seed: int = 0, feel: ControlFeel | None = None, phase: int = 0):
        """`phase`: the first generation after a start or reset plays this many frames more before
        the next falls due (0: none), so that players started together regenerate in different ticks."""
        self.engine = engine
        self.feel = feel or ControlFeel()
        self.phase = phase
        self.unplayable_generations = 0    # generations refused as not finite (Engine.generate), ever
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Back to standing at the origin with the ball, frame 0; `seed` replaces the session's."""
        if seed is not None:
            self.seed = int(seed)
        self.generator = torch.Generator().manual_seed(self.seed)
        self.history = self.engine.start.clone()           # [10, 160] world, the model's past
        self.balls = PlayedBalls(self.history[-1:], torch.from_numpy(self.engine.start_ball)[None],
                                 self.engine.skeleton, self.engine.ball_rule)
        self.frame = 0
        self.generation: _Generation | None = None
        self._phase_left = self.phase      # for the first generation from here
        self.control = Control((0.0, 0.0), 0.0, "stand")
        self.playing_skill = "stand"       # the skill of the newest generation
        self.shot_brake_from: int | None = None   # the frame the shot being played began to brake
        self._generated_for: Control | None = None   # the input the newest generation answers
        self._ball_changed = False     # a new ball since the newest generation: generate again
        self._shows_new_ball = False   # the next frame played is the first with a new ball
        self.gone_frames = 0           # frames the ball has been out of play (ball_return)

    def configure(self, changes: dict) -> ControlFeel:
        """Apply a live `config` change (raises UserError, leaving the feel as it was)."""
        self.feel = self.feel.updated(changes)
        return self.feel

    def step(self, control: Control, frames: int = 1) -> FrameChunk:
        """Take the input and play `frames` frames (this player alone in its batch)."""
        return self.engine.step_many([(self, control, frames)])[0]

    # -- what the engine asks ------------------------------------------------------------------

    def new_ball(self) -> None:
        """A new ball lying still at the feet of the last frame played, in place of the ball; the
        model's past shows it lying there through all its frames, and the next frame played
        begins a new generation that has it. A shot being played brakes anew for it."""
        position = ball_at_feet(self.history[-1:])
        self.history = with_still_ball(self.history, position[0], self.engine.skeleton)
        self.balls.put(position)
        self.shot_brake_from = None
        self._ball_changed = self._shows_new_ball = True
        self.gone_frames = 0

    def _return_the_ball(self) -> None:
        """After a frame played, with the feel's ball_return "auto": a ball that has been out of
        play (played_ball.out_of_play: at rest out of reach, or on the pitch coming to rest far
        away, as a shot's ball does once it lands, or a pitch's length off) for ball_return_delay
        seconds of frames played is replaced by a new one at the feet."""
        if self.feel.ball_return != "auto":
            self.gone_frames = 0
            return
        gone = bool(out_of_play(self.ball_position, self.ball_velocity, self.history[-1, Slices.ROOT_POS].numpy()))
        self.gone_frames = self.gone_frames + 1 if gone else 0
        if gone and self.gone_frames >= round(self.feel.ball_return_delay * FPS):
            self.new_ball()

    def needs_generation(self) -> bool:
        generation = self.generation
        if self._ball_changed:
            return True
        if generation is None or generation.played >= min(self.feel.apply_frames + generation.later % self.feel.apply_frames, FUTURE):
            return True
        return generation.played > 0 and self._sharp_change()

    def _sharp_change(self) -> bool:
        before, now = self._generated_for, self.control
        if now.skill != before.skill and self.feel.skill_switch == "immediate":
            return True
        if abs(now.intensity - before.intensity) > self.feel.regenerate_intensity:
            return True
        old, new = before.heading(), now.heading()
        if (old is None) != (new is None):
            return max(now.intensity, before.intensity) >= self.feel.intensity_deadzone
        if old is None:
            return False
        turn = abs((new - old + math.pi) % (2 * math.pi) - math.pi)
        return turn > self.feel.regenerate_angle

    def lock_state(self) -> FootLockState:
        """The foot lock after the last frame played."""
        generation = self.generation
        if generation is None or generation.cleanup is None:
            return FootLockState.free(1)
        return generation.cleanup.state_after(generation.played)

    def continuation(self) -> torch.Tensor | None:
        """[2, 160] the frames the newest generation would show next (those a new generation
        replaces); None when there is none to continue."""
        generation = self.generation
        if generation is None or generation.played + 2 > len(generation.features):
            return None
        return generation.features[generation.played:generation.played + 2]

    @property
    def ball_position(self) -> np.ndarray:
        """[3] the played ball's world centre after the last frame played."""
        return self.balls.position[0]

    @ball_position.setter
    def ball_position(self, position) -> None:
        self.balls.position = np.array(position, np.float64).reshape(1, 3)

    @property
    def ball_velocity(self) -> np.ndarray:
        return self.balls.velocity[0]

    @ball_velocity.setter
    def ball_velocity(self, velocity) -> None:
        self.balls.velocity = np.array(velocity, np.float64).reshape(1, 3)

    def ball_in_reach(self) -> bool:
        """The ball, where it is now, is within reach of the last frame played."""
        ball = torch.from_numpy(self.ball_position)[None].to(self.history.dtype)
        return bool(ball_in_reach(ball, self.history[-1:, Slices.ROOT_POS])[0])

    def _time_the_shot(self, skill: str) -> None:
        """Before a generation of `skill`: a shot's run begins to brake at its first generation
        with the ball in reach (a run-up to a ball lying ahead holds its speed until then, as the
        data's run-up shots do); any other skill ends the shot."""
        if skill != "shoot" or self.playing_skill != "shoot":
            self.shot_brake_from = None
        if skill == "shoot" and self.shot_brake_from is None and self.ball_in_reach():
            self.shot_brake_from = self.frame

    def _skill_for_generation(self) -> str:
        generation = self.generation
        if generation is not None and self.feel.skill_switch == "next" and generation.played < self.feel.apply_frames:
            return self.playing_skill
        return self.control.skill

    def _play_frame(self, output: _Output) -> None:
        with stage("ball"):
            self._play_next(output)

    def _play_next(self, output: _Output) -> None:
        generation = self.generation
        index = generation.played
        # The ball as played (smgdiff.motion.played_ball), the same step the offline rollouts
        # take; the past the model sees next carries the ball where it is.
        ball_control = float(self.balls.step(generation.joints[index][None], generation.ball[index][None],
                                             generation.ball_weight[index][None],
                                             generation.ball_velocity[index][None])[0])
        features = with_ball(generation.features[index], self.ball_position, self.ball_velocity)   # a copy
        self.history = torch.cat([self.history[1:], features[None]])
        if self._shows_new_ball:
            output.new_balls.append(len(output.frames))
            self._shows_new_ball = False
        output.frames.append((generation, index, self.ball_position.astype(np.float32), ball_control))
        generation.played += 1
        self.frame += 1
        self._return_the_ball()

    def _chunk(self, start_frame: int, output: _Output) -> FrameChunk:
        def stack(name, shape):
            if not output.frames:
                return np.zeros((0,) + shape, np.float32)
            return np.stack([getattr(g, name)[i] for g, i, _, _ in output.frames]).astype(np.float32)
        frames = output.frames
        return FrameChunk(
            start_frame=start_frame, skill=self.playing_skill,
            root=stack("root", (3,)), rotations=stack("rotations", (NUM_JOINTS, 4)),
            joints=stack("joints", (NUM_JOINTS, 3)),
            ball=np.array([b for _, _, b, _ in frames], np.float32).reshape(-1, 3),
            ball_control=np.array([c for _, _, _, c in frames], np.float32),
            contacts=stack("contacts", (6,)), seams=output.seams, new_balls=output.new_balls,
            trajectory=self.generation.trajectory if self.generation else None,
            model_ms=output.model_ms, batch=output.batch)


class Engine:
    """The models and the batched stepping of any number of controllers."""

    def __init__(self, pipeline: Pipeline, model_ids: dict | None = None,
                 cleanup: CleanupConfig | None = CleanupConfig(), ball_rule: str = DEFAULT_BALL_RULE):
        """`cleanup`: the motion cleanup every generation goes through (None: the model's raw
        frames); `ball_rule`: how the ball is played (smgdiff.motion.played_ball.BALL_RULES)."""
        self.pipeline = pipeline
        self.ball_rule = ball_rule
        self.model_ids = model_ids or {"trajectory": "unnamed", "motion": "unnamed"}
        self.skeleton = Skeleton.default()
        self.cleanup = MotionCleanup(cleanup, self.skeleton) if cleanup is not None else None
        self.start = standing_start()
        self.start_ball = decode_features(self.start[-1:], self.skeleton).ball[0].double().numpy()
        # For tests and benchmarks only (`smgdiff serve --test-generation-delay`): every generation
        # call takes this much longer, as on a slower machine, so late replies can be produced at will.
        self.generation_delay_s = 0.0

    @staticmethod
    def load(model_dir, execution: str = "eager", guidance: GuidanceConfig | None = GuidanceConfig(),
             cleanup: CleanupConfig | None = CleanupConfig(), ball_rule: str = DEFAULT_BALL_RULE,
             **sampling) -> "Engine":
        """The engine of a model directory (trajectory.pt + motion.pt); contact guidance and motion
        cleanup on by default, the ball played by `ball_rule`, skill guidance as the model's config
        says (`sampling`: Pipeline keywords that override it, e.g. skill_guidance=SkillGuidance(2.0))."""
        pipeline = Pipeline.load(model_dir, execution=execution, contact_guidance=guidance,
                                 **sampling)
        model_dir = Path(model_dir)
        ids = {kind: _model_id(model_dir / file, pipeline.meta[kind])
               for kind, file in (("trajectory", TRAJECTORY_FILE), ("motion", MOTION_FILE))}
        return Engine(pipeline, ids, cleanup, ball_rule)

    def new_controller(self, seed: int = 0, feel: ControlFeel | None = None, phase: int = 0) -> Controller:
        return Controller(self, seed, feel, phase)

    def step_many(self, requests: list[tuple[Controller, Control, int]],
                  generations_each: int | None = None) -> list[FrameChunk]:
        """Give each controller its input and play its frames; every generation that falls due at
        the same point goes through the model in one batch. With `generations_each`, a controller
        stops where it would need one more than that (its chunk then holds fewer frames than asked;
        the next call carries on from there), so one request's share of a call is bounded."""
        starts, outputs = [], []
        for controller, control, frames in requests:
            if control.skill not in SKILLS:
                raise ValueError(f"unknown skill {control.skill!r}; skills are {list(SKILLS)}")
            if frames < 0:
                raise ValueError(f"frames must be >= 0, got {frames}")
            controller.control = control
            starts.append(controller.frame)
            outputs.append(_Output())
        remaining = [frames for _, _, frames in requests]
        generations = [0] * len(requests)
        while any(remaining):
            due = [i for i, (controller, _, _) in enumerate(requests)
                   if remaining[i] and controller.needs_generation()]
            if generations_each is not None:
                for i in due:
                    if generations[i] >= generations_each:
                        remaining[i] = 0
                due = [i for i in due if remaining[i]]
            if due:
                began = time.perf_counter()
                self.generate([requests[i][0] for i in due])
                if self.generation_delay_s:
                    time.sleep(self.generation_delay_s)
                milliseconds = (time.perf_counter() - began) * 1000.0
                for i in due:
                    generations[i] += 1
                    outputs[i].seams.append(len(outputs[i].frames))
                    outputs[i].model_ms += milliseconds
                    outputs[i].batch = max(outputs[i].batch, len(due))
            for i, (controller, _, _) in enumerate(requests):
                while remaining[i] and not controller.needs_generation():
                    controller._play_frame(outputs[i])
                    remaining[i] -= 1
        return [controller._chunk(start, output)
                for (controller, _, _), start, output in zip(requests, starts, outputs)]

    @torch.no_grad()
    def generate(self, controllers: list[Controller]) -> None:
        """One batched generation for `controllers`; each gets its new 45 frames. Its stages are
        timed while `smgdiff.stages.recording()` (network passes: "tgm", "denoiser")."""
        with stage("prepare"):
            histories = torch.stack([c.history for c in controllers])
            past, anchor = to_canonical(histories, ANCHOR_FRAME)
            skills = [c._skill_for_generation() for c in controllers]
            for controller, skill_name in zip(controllers, skills):
                controller._time_the_shot(skill_name)
            skill = torch.tensor([SKILLS.index(s) for s in skills])
            # A skill played off the ball (OFF_BALL_SKILLS) is shown its past without the ball, and
            # physics plays the ball through its generation.
            off = off_ball(skill)
            past = without_ball(past, off)
            past_trajectory = trajectory_from_features(past)
            generators = [c.generator for c in controllers]
        with stage("wished"):
            wished = self._wished(controllers, past, anchor, skills)
        # The network passes run on the pipeline's device; everything around them on the CPU.
        with stage("tgm"):
            predicted = self.pipeline.future_trajectory(skill, waypoints(wished), past_trajectory, generators).cpu()
        with stage("blend"):
            blended = self._blend(controllers, predicted, anchor)
        with stage("denoiser"):
            future = to_world(self.pipeline.future_motion(skill, past, blended, generators).cpu(), anchor)
        cleaned = None
        if self.cleanup is not None:
            with stage("cleanup"):
                # A controller with no generation to continue gets its own first frames: no seam offset.
                continuation = torch.stack([_or(c.continuation(), future[i, :2]) for i, c in enumerate(controllers)])
                cleaned = self.cleanup(future, histories,
                                       to_world_trajectory(blended, anchor),
                                       FootLockState.stack([c.lock_state() for c in controllers]), continuation, skill)
                future = cleaned.features
        with stage("decode"):
            self._hand_out(controllers, skills, histories, future, cleaned, off, anchor,
                           {"wished": wished, "predicted": predicted, "blended": blended})

    def _hand_out(self, controllers, skills, histories, future, cleaned, off, anchor, trajectories) -> None:
        """Give each controller its generation: the frames decoded for the client (each array
        made for the whole batch at once, then handed out by item)."""
        decoded = decode_features(future, self.skeleton)
        trajectories = {name: to_world_trajectory(value, anchor) for name, value in trajectories.items()}
        # A generation with a value that is not finite (a NaN from the model, an overflow) is never
        # played: the player holds its last good frame instead, and its next generation tries again.
        unplayable = ~(_finite(future) & _finite(decoded.root) & _finite(decoded.rotations) & _finite(decoded.joints)
                       & _finite(*trajectories.values()))
        if unplayable.any():
            future, decoded, trajectories = self._hold(histories, future, trajectories, unplayable)
        rotations = matrix_to_quaternion(decoded.rotations).numpy()
        world = {name: value.numpy().astype(np.float32) for name, value in trajectories.items()}
        root, joints, ball = decoded.root.numpy(), decoded.joints.numpy(), decoded.ball.numpy()
        ball_weight, ball_velocity = decoded.ball_weight.numpy(), future[..., Slices.BALL_VEL].numpy()
        contacts = future[..., Slices.CONTACTS].clamp(0, 1).numpy()
        for i, controller in enumerate(controllers):
            held = bool(unplayable[i])
            controller.unplayable_generations += held
            controller.generation = _Generation(
                features=future[i], root=root[i], rotations=rotations[i], joints=joints[i], ball=ball[i],
                ball_velocity=ball_velocity[i], ball_weight=ball_weight[i], contacts=contacts[i],
                trajectory={"frame": controller.frame, **{name: value[i] for name, value in world.items()}},
                cleanup=cleaned.item(i) if cleaned is not None and not held else None,
                later=controller._phase_left)
            controller._phase_left = 0
            generation = controller.generation
            # a held generation leaves the ball to physics, as one played off the ball
            controller.balls.start_generation(controller.history[-1:], (off | unplayable)[i:i + 1],
                                              touch_plan(generation.joints[None], generation.ball[None],
                                                         generation.ball_weight[None]))
            controller.playing_skill = skills[i]
            controller._generated_for = controller.control
            controller._ball_changed = False

    def _hold(self, histories: torch.Tensor, future: torch.Tensor, trajectories: dict, unplayable: torch.Tensor):
        """`future` (and its decoding and trajectories) with each unplayable item replaced by its
        last frame played, held still for 45 frames, the ball left to physics."""
        hold = histories[unplayable, -1:].expand(-1, FUTURE, -1).clone()
        hold[..., Slices.BALL_REL] = 0.0
        hold[..., Slices.BALL_VEL] = 0.0
        hold[..., Slices.BALL_WEIGHT] = 0.0
        future = future.clone()
        future[unplayable] = hold
        trajectories = {name: value.clone() for name, value in trajectories.items()}
        for value in trajectories.values():
            value[unplayable] = trajectory_from_features(hold)
        return future, decode_features(future, self.skeleton), trajectories

    def _wished(self, controllers: list[Controller], past: torch.Tensor, anchor: Anchor, skills: list[str]) -> torch.Tensor:
        """[B, 45, 4] wished paths in the canonical frames of `anchor` for generations of
        `skills`, from the past frames [B, 10, 160]. A shot's run brakes into the strike
        (ControlFeel.shot_speed_share, timed from the frame it began to brake: `_time_the_shot`)."""
        speeds = np.stack([self._wished_speeds(c, skill) for c, skill in zip(controllers, skills)])
        world = torch.tensor([[c.control.direction[0], 0.0, c.control.direction[1]] for c in controllers], dtype=past.dtype)
        direction = (yaw_matrix(-anchor.yaw) @ world[..., None])[..., [0, 2], 0]
        root = past[:, :, Slices.ROOT_POS]
        velocity = ((root[:, -1] - root[:, -1 - _VELOCITY_FRAMES]) * FPS / _VELOCITY_FRAMES)[:, [0, 2]]
        return wished_trajectory(direction, torch.from_numpy(speeds).to(past.dtype), velocity,
                                 [c.feel for c in controllers])

    @staticmethod
    def _wished_speeds(controller: Controller, skill: str) -> np.ndarray:
        """[45] m/s the controller's input wishes for at each future frame of a generation of `skill`."""
        control, feel = controller.control, controller.feel
        speed = feel.speed(control.skill, control.intensity) if control.heading() is not None else 0.0
        speeds = np.full(FUTURE, speed)
        if skill == "shoot" and controller.shot_brake_from is not None:
            seconds = (controller.frame - controller.shot_brake_from + np.arange(FUTURE)) / FPS
            speeds = speeds * feel.shot_speed_share(seconds)
        return speeds

    def _blend(self, controllers: list[Controller], predicted: torch.Tensor, anchor: Anchor) -> torch.Tensor:
        """HFTE: near points follow where the body is already going (the rest of the previous
        generation), far points the new trajectory. One batched blend per HFTE setting among the
        controllers that have a generation to continue; the others take the new trajectory."""
        blended = predicted.clone()
        groups = {}
        for i, controller in enumerate(controllers):
            generation = controller.generation
            if generation is not None and generation.played < len(generation.features):
                groups.setdefault((controller.feel.hfte_bias, controller.feel.hfte_heading_exponent), []).append(i)
        for (bias, heading_exponent), items in groups.items():
            # Past the previous generation's end the body is taken to stay where it got to.
            ahead = torch.stack([_padded(controllers[i].generation.features[controllers[i].generation.played:])
                                 for i in items])
            index = torch.tensor(items)
            old = to_canonical_trajectory(trajectory_from_features(ahead), Anchor(anchor.origin[index], anchor.yaw[index]))
            blended[index] = hfte_blend(old, predicted[index], bias, heading_exponent)
        return blended


def _padded(ahead: torch.Tensor) -> torch.Tensor:
    """[n, 160] frames -> [45, 160], the last one repeated."""
    return torch.cat([ahead, ahead[-1:].expand(FUTURE - len(ahead), -1)])


def _finite(*tensors: torch.Tensor) -> torch.Tensor:
    """[B] bool: every value of batch item b is finite in all `tensors` ([B, ...] each)."""
    return torch.stack([torch.isfinite(tensor).flatten(1).all(1) for tensor in tensors]).all(0)


def _or(value, default):
    return default if value is None else value


def _model_id(path: Path, meta: dict) -> str:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    return f"{meta.get('config_name', 'unknown')}-{digest}"
