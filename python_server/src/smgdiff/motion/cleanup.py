"""Motion cleanup: the stage a game puts between a motion model and the screen.

A generation of 45 frames comes out of the denoiser in the world frame; before it is shown (and
before its frames become the past of the next generation) six stages, each switchable, mend
what an undertrained diffusion model gets wrong and a player sees at once. Motion that needs no
mending (the dataset's own) comes through unchanged but for the pose smoothing, which moves a
test trick's joints by 1.4 cm on average and rounds a fast foot off by up to 12 cm
(tests/test_sample_bench.py).

1. **Follow the trajectory.** The root's ground position is set to the trajectory the motion was
   generated for (the TGM's, smoothed and blended by HFTE). The denoiser was asked to follow it;
   where it wanders a few centimetres about it, the wander is noise, and it shakes the whole body.
2. **Seam inertialization.** A new generation's first frame rarely continues the last frame shown.
   Its difference from the frame the previous generation would have shown next, in root position
   and joint rotations and in their velocities, is carried as an offset that decays with a
   critically damped spring (half-life `seam_halflife` frames), so the motion keeps its momentum
   across the seam instead of jumping, and a generation that continues the last one exactly is
   left as it is.
3. **Pose smoothing.** The denoiser's joints shake from frame to frame (joint acceleration about
   four times the data's). Root position and joint rotations are smoothed over time with a
   Gaussian of `pose_sigma` frames (1 frame: it takes the shake out and leaves a kick's swing),
   the shown frames before the generation included, and the 6D rotations are made orthonormal
   again. A skill can have its own sigma (`skill_pose_sigma`): tricks, moves and celebrations get
   0.75 frames, at which their joint acceleration matches the data's; a full frame rounded a
   trick's quick touches off and made all three smoother than the data.
4. **Ball smoothing.** The model places the ball as (ball - root) * w_b, so where w_b is small
   its ball is that row divided by a small number, and it jumps about (ball acceleration of
   hundreds of m/s^2 where the data has a few). The ball rows (relative ball, velocity, w_b) are
   smoothed over time (`ball_sigma` frames), the shown frames before the generation included,
   and frames whose w_b is under `ball_min_weight` (the ball about 1.8 m from the pelvis) give
   the ball up to physics, where the division would blow the remaining noise up. The smoothing
   keeps edges: frames whose ball velocities differ by much more than `ball_edge_speed` barely
   average together, so a shot stays a one-frame jump in ball speed instead of a ramp over
   five frames. The rows are smoothed as features, not as a decoded position: the model's w_b
   and relative ball do not agree, and recomputing one from the other compounds the error
   (python_server/docs/cleanup.md, "Measurements behind the defaults").
5. **Grounding the stance.** The denoiser does not know the body it is posed on: a standing
   player's pelvis drifts towards the training players' usual height, so on a shorter player's
   skeleton both feet float, the toes too high to lock. On frames where the model's labels
   say both toes are planted, the root is lowered by the height of the lower toe above the
   planted height (never raised), that correction smoothed over time (`ground_sigma` frames)
   across the frames without such a label. Only the skills in `ground_skills` get it (see there).
6. **Foot lock.** While the model's own foot-ground label says a toe (the `l_foot`/`r_foot`
   joint) is planted, or the toe is on the ground, the toe is pinned where it touched down, at
   the planted height, by analytic two-bone IK on hip and knee (the ankle keeps its world
   orientation, so the foot does not tilt). It lets go when the label drops, the model lifts the
   foot, or the body has moved too far for the leg to reach; the pin's offset then fades out
   over a few frames, through the air in a low arc, so catching up with the model's foot is a
   step and not a slide. Toes are kept out of the pitch on every frame.

The state that crosses generations (which toe is locked, where, how strongly) is a
`FootLockState`; every call returns the state after each frame, so a caller that plays only the
first k frames of a generation continues from the state after frame k.
"""
import math
from dataclasses import dataclass

import numpy as np
import torch

from ..rotations import matrix_to_6d, rotation_6d_to_matrix, rotation_about
from ..skeleton import JOINT_INDEX, LEG_CHAIN, NUM_JOINTS, PARENTS, Skeleton
from ..skills import SKILL_INDEX, SKILL_TABLE, SKILLS, skills_among
from .layout import Slices
from .trajectory import gaussian_kernel

# The skill table's own pose sigmas and grounded skills: CleanupConfig's defaults.
SKILL_POSE_SIGMA = tuple((skill.name, skill.pose_sigma) for skill in SKILL_TABLE if skill.pose_sigma is not None)
GROUND_SKILLS = tuple(skill.name for skill in SKILL_TABLE if skill.grounded)
# The planted height of the foot joint (ball of the foot) in the built-in data.
PLANTED_TOE_HEIGHT = 0.025
# (hip, knee, ankle, toe) of the left and the right leg.
LEGS = tuple(tuple(JOINT_INDEX[f"{side}_{name}"] for name in ("hip", "knee", "ankle", "foot")) for side in "lr")
_IN_CHAIN = {joint: i for i, joint in enumerate(LEG_CHAIN)}
# The foot-ground label of each toe, inside Slices.FOOT_GROUND (l_ankle, r_ankle, l_foot, r_foot).
_TOE_LABELS = (2, 3)


@dataclass(frozen=True)
class CleanupConfig:
    """What the cleanup does; every stage can be turned off on its own."""

    follow_trajectory: bool = False  # root ground position := the trajectory generated for (see below)
    seam_halflife: float = 3.0       # frames; 0 turns seam inertialization off
    pose_sigma: float = 1.0          # frames; Gaussian smoothing of root and joint rotations (0: off)
    # (skill, sigma) pairs: these skills' generations are smoothed with their own pose sigma
    # (the skill a generation was asked for; without skills every item gets pose_sigma). The
    # defaults are the skill table's pose_sigma (smgdiff/skills.py): each is the sigma at which the
    # skill's joint acceleration matches the data's, so no skill is shakier than the data.
    skill_pose_sigma: tuple = SKILL_POSE_SIGMA
    ball_sigma: float = 2.0          # frames; 0 turns ball smoothing off
    ball_min_weight: float = 0.1     # w_b under this: the model's ball is not trusted (physics moves it)
    # m/s: frames whose ball velocities differ by a few times this hardly average into each other,
    # so a kick stays a jump instead of a ramp (0: plain Gaussian smoothing; python_server/docs/cleanup.md, "Measurements behind the defaults").
    ball_edge_speed: float = 3.0
    # follow_trajectory is off by default: the TGM's trajectories for keyboard-like input zigzag,
    # and a root pinned to them drifts from the wished path (python_server/docs/cleanup.md, "Measurements behind the defaults").
    # Skills whose generations are grounded (stage 5; () turns it off; by default the skill
    # table's grounded skills: stands only, since grounding the others cost tricks and moves,
    # python_server/docs/cleanup.md) and the smoothing of the correction.
    ground_skills: tuple = GROUND_SKILLS
    ground_sigma: float = 3.0        # frames
    foot_lock: bool = True
    contact_on: float = 0.55         # a toe locks when its label rises above this ...
    contact_off: float = 0.35        # ... and unlocks when it falls below this (hysteresis)
    lock_height: float = 0.07        # metres: a toe higher than this does not lock; rising past it releases
    ground_height: float = 0.05      # metres: a toe this low is planted, whatever its label
    release_distance: float = 0.3    # metres: a lock lets go when the free toe is this far away
    lock_in_frames: int = 1          # frames for a lock to reach full strength
    release_frames: int = 4          # frames for a released toe to return to the model's motion
    step_height: float = 0.06        # metres: the arc a released toe is carried in, above the planted height
    toe_height: float = PLANTED_TOE_HEIGHT  # metres: planted toes sit here, no toe goes lower

    def __post_init__(self):
        if self.seam_halflife < 0:
            raise ValueError(f"seam_halflife must be >= 0 frames, got {self.seam_halflife}")
        if self.pose_sigma < 0:
            raise ValueError(f"pose_sigma must be >= 0 frames, got {self.pose_sigma}")
        for pair in self.skill_pose_sigma:
            if len(pair) != 2 or pair[0] not in SKILL_INDEX or not isinstance(pair[1], (int, float)) or pair[1] < 0:
                raise ValueError(f"skill_pose_sigma takes (skill, sigma >= 0 frames) pairs with a skill of "
                                 f"{', '.join(SKILLS)}; got {pair!r}")
        if not 0.0 <= self.contact_off <= self.contact_on <= 1.0:
            raise ValueError(f"need 0 <= contact_off <= contact_on <= 1, got {self.contact_off}, {self.contact_on}")
        if self.ball_edge_speed < 0:
            raise ValueError(f"ball_edge_speed must be >= 0 m/s, got {self.ball_edge_speed}")
        if self.ball_sigma < 0 or not 0 < self.ball_min_weight < 1:
            raise ValueError(f"need ball_sigma >= 0 and 0 < ball_min_weight < 1, got {self.ball_sigma}, "
                             f"{self.ball_min_weight}")
        unknown = [skill for skill in self.ground_skills if skill not in SKILL_INDEX]
        if unknown or self.ground_sigma <= 0:
            raise ValueError(f"ground_skills takes skills of {', '.join(SKILLS)} and ground_sigma must be > 0 frames; "
                             f"got {tuple(self.ground_skills)!r}, {self.ground_sigma}")
        if self.lock_in_frames < 1 or self.release_frames < 1:
            raise ValueError("lock_in_frames and release_frames must be at least 1")
        if self.release_distance <= 0 or not 0 < self.ground_height <= self.lock_height:
            raise ValueError("need release_distance > 0 and 0 < ground_height <= lock_height")


@dataclass
class FootLockState:
    """Per batch item and toe (left, right): locked or not, the anchor, the lock's strength and
    the pin's offset from the model's toe (frozen at release, then faded out by the weight)."""

    locked: np.ndarray   # [B, 2] bool
    anchor: np.ndarray   # [B, 2, 3] world position the toe is pinned to
    weight: np.ndarray   # [B, 2] 0 (the model's toe) .. 1 (pinned)
    offset: np.ndarray   # [B, 2, 3] anchor - the model's toe, on the last locked frame

    FIELDS = ("locked", "anchor", "weight", "offset")

    @staticmethod
    def free(batch: int) -> "FootLockState":
        return FootLockState(np.zeros((batch, 2), bool), np.zeros((batch, 2, 3)), np.zeros((batch, 2)),
                             np.zeros((batch, 2, 3)))

    @staticmethod
    def stack(states: list["FootLockState"]) -> "FootLockState":
        return FootLockState(*(np.concatenate([getattr(s, name) for s in states]) for name in FootLockState.FIELDS))

    def item(self, index: int) -> "FootLockState":
        return FootLockState(*(getattr(self, name)[index:index + 1].copy() for name in FootLockState.FIELDS))

    def copy(self) -> "FootLockState":
        return FootLockState(*(getattr(self, name).copy() for name in FootLockState.FIELDS))


@dataclass
class CleanupResult:
    features: torch.Tensor   # [B, F, 160] cleaned world features
    history: FootLockState   # its arrays with a time dim after the batch: F + 1 states, before
                             # frame 0 and after each frame

    def state_after(self, frames: int) -> FootLockState:
        """The lock state once the first `frames` frames have been played (0: the incoming one)."""
        return FootLockState(*(getattr(self.history, name)[:, frames].copy() for name in FootLockState.FIELDS))

    @property
    def states(self) -> list[FootLockState]:
        return [self.state_after(frame) for frame in range(self.features.shape[1] + 1)]

    def item(self, index: int) -> "CleanupResult":
        """Batch item `index` alone."""
        return CleanupResult(self.features[index:index + 1], self.history.item(index))


def _unchanging(state: FootLockState, frames: int) -> FootLockState:
    """A history in which `state` holds for all `frames` + 1 points."""
    return FootLockState(*(np.repeat(getattr(state, name)[:, None], frames + 1, axis=1)
                           for name in FootLockState.FIELDS))


def follow_trajectory(features: torch.Tensor, trajectory: torch.Tensor) -> torch.Tensor:
    """Root x, z of [B, F, 160] world features set to those of the [B, F, 4] world trajectory."""
    out = features.clone()
    out[..., Slices.ROOT_POS.start] = trajectory[..., 0]
    out[..., Slices.ROOT_POS.start + 2] = trajectory[..., 1]
    return out


def _orthonormal_6d(rotations_6d: torch.Tensor) -> torch.Tensor:
    shape = rotations_6d.shape
    matrices = rotation_6d_to_matrix(rotations_6d.reshape(shape[:-1] + (NUM_JOINTS, 6)))
    return matrix_to_6d(matrices).reshape(shape)


def seam_offsets(continuation: torch.Tensor, future: torch.Tensor, halflife: float) -> torch.Tensor:
    """Critically damped offsets [B, F, D] that carry `future` [B, F, D] on from the motion it
    replaces: `continuation` [B, 2, D] are the two frames the previous generation would have shown
    next. At frame 0 the offset gives the previous generation's position and velocity; it decays
    to 0 with the given half-life (frames). A future that continues the previous generation
    exactly gets no offset."""
    offset = continuation[:, 0] - future[:, 0]
    velocity = (continuation[:, 1] - continuation[:, 0]) - (future[:, 1] - future[:, 0])
    damping = 2.0 * np.log(2.0) / halflife
    t = torch.arange(future.shape[1], dtype=future.dtype, device=future.device)[None, :, None]
    return (offset[:, None] + (velocity[:, None] + offset[:, None] * damping) * t) * torch.exp(-damping * t)


def inertialize_seam(continuation: torch.Tensor, future: torch.Tensor, halflife: float) -> torch.Tensor:
    """`future` [B, F, 160] with its root position and rotations eased out of the motion it replaces
    (see `seam_offsets`; continuation [B, 2, 160]); ball and contact rows are left as the model
    made them."""
    if halflife <= 0:
        return future
    out = future.clone()
    for rows in (Slices.ROOT_POS, Slices.ROTATIONS):
        out[..., rows] = future[..., rows] + seam_offsets(continuation[..., rows], future[..., rows], halflife)
    out[..., Slices.ROTATIONS] = _orthonormal_6d(out[..., Slices.ROTATIONS])
    return out


def smooth_weighted(values: torch.Tensor, weights: torch.Tensor, sigma: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Gaussian smoothing of [B, T, C] values along time where each frame counts by its weight
    [B, T]; returns the smoothed values and the smoothed weight (0 where no frame near counts).
    Past each end the values are mirrored through the end frame (odd reflection), so motion at
    constant velocity comes through unbent up to the ends (an end frame of weight 0 has nothing to
    mirror through, and there the average is one-sided)."""
    kernel = gaussian_kernel(sigma, values)
    batch, frames, channels = values.shape
    radius = min((kernel.shape[0] - 1) // 2, frames - 1)
    if radius < (kernel.shape[0] - 1) // 2:
        kernel = gaussian_kernel(max(radius, 1) / 3.0, values) if radius > 0 else kernel[:1] / kernel[:1]
    if radius > 0:
        head, tail = values[:, :1], values[:, -1:]
        mirrored = [2 * head - values[:, 1:radius + 1].flip(1), values, 2 * tail - values[:, -radius - 1:-1].flip(1)]
        head_ok, tail_ok = (weights[:, :1] > 0).to(weights), (weights[:, -1:] > 0).to(weights)
        mirrored_weights = [weights[:, 1:radius + 1].flip(1) * head_ok, weights,
                            weights[:, -radius - 1:-1].flip(1) * tail_ok]
        values, weights = torch.cat(mirrored, dim=1), torch.cat(mirrored_weights, dim=1)
    stacked = torch.cat([values * weights[..., None], weights[..., None]], dim=-1).transpose(1, 2)
    smoothed = torch.nn.functional.conv1d(stacked.reshape(-1, 1, frames + 2 * radius), kernel.view(1, 1, -1))
    smoothed = smoothed.reshape(batch, channels + 1, frames)
    total = smoothed[:, -1]
    mean = smoothed[:, :-1].transpose(1, 2) / total.clamp_min(1e-9)[..., None]
    return mean, total


def _smoothed_rows(previous: torch.Tensor, future: torch.Tensor, rows: slice, sigma: float) -> torch.Tensor:
    """The feature `rows` of `future` [B, F, 160] smoothed over time with the frames `previous`
    [B, P, 160] shown before it: [B, F, rows]."""
    frames = torch.cat([previous, future], dim=1)
    smoothed, _ = smooth_weighted(frames[..., rows], torch.ones(frames.shape[:2], dtype=frames.dtype), sigma)
    return smoothed[:, previous.shape[1]:]


def smooth_pose(previous: torch.Tensor, future: torch.Tensor, sigma: float) -> torch.Tensor:
    """`future` [B, F, 160] with its root position and joint rotations smoothed over time, the
    frames `previous` [B, P, 160] shown before it included."""
    if sigma <= 0:
        return future
    rows = slice(Slices.ROOT_POS.start, Slices.ROTATIONS.stop)
    out = future.clone()
    out[..., rows] = _smoothed_rows(previous, future, rows, sigma)
    out[..., Slices.ROTATIONS] = _orthonormal_6d(out[..., Slices.ROTATIONS])
    return out


def edge_preserving_smooth(values: torch.Tensor, signal: torch.Tensor, sigma: float, edge: float) -> torch.Tensor:
    """Bilateral smoothing of [B, T, C] values along time: frame j counts towards frame i by a
    Gaussian of their distance in time (`sigma` frames, radius 3 sigma) times a Gaussian of the
    distance between their `signal` [B, T, S] vectors (scale `edge`), so values either side of a
    jump in the signal are not averaged into each other. Near the ends the average is one-sided."""
    kernel = gaussian_kernel(sigma, values)
    radius = (kernel.shape[0] - 1) // 2
    t = torch.arange(values.shape[1], device=values.device)
    gap = t[:, None] - t[None, :]
    in_time = torch.where(gap.abs() <= radius, kernel[(gap + radius).clamp(0, 2 * radius)], kernel.new_zeros(()))
    apart = (signal[:, :, None] - signal[:, None, :]).square().sum(-1) / edge**2
    weights = in_time * torch.exp(-0.5 * apart)                       # [B, T, T]; the diagonal is 1
    return weights @ values / weights.sum(-1, keepdim=True)


def smooth_ball(previous: torch.Tensor, future: torch.Tensor, sigma: float, min_weight: float,
                edge_speed: float = 0.0) -> torch.Tensor:
    """`future` [B, F, 160] with its ball rows smoothed over time (see the module docstring), the
    frames `previous` [B, P, 160] shown before it included; with `edge_speed` > 0, only frames
    whose ball velocities are close average together (`edge_preserving_smooth`)."""
    if sigma <= 0:
        return future
    rows = slice(Slices.BALL_REL.start, Slices.BALL_WEIGHT.stop)      # relative ball, velocity, w_b
    if edge_speed > 0:
        frames = torch.cat([previous, future], dim=1)
        tail = edge_preserving_smooth(frames[..., rows], frames[..., Slices.BALL_VEL], sigma,
                                      edge_speed)[:, previous.shape[1]:]
    else:
        tail = _smoothed_rows(previous, future, rows, sigma)
    out = future.clone()
    weight = tail[..., -1:].clamp(0.0, 1.0)
    trusted = weight > min_weight
    out[..., Slices.BALL_REL] = torch.where(trusted, tail[..., :3], torch.zeros_like(tail[..., :3]))
    out[..., Slices.BALL_VEL] = tail[..., 3:6]
    out[..., Slices.BALL_WEIGHT] = torch.where(trusted, weight, torch.zeros_like(weight))
    return out


def ground_stance(features: torch.Tensor, skeleton: Skeleton, sigma: float, contact_on: float,
                  toe_height: float = PLANTED_TOE_HEIGHT) -> torch.Tensor:
    """Features [B, F, 160] with the root lowered where both toes are labelled planted (label
    above `contact_on`) and float: by the lower toe's height above `toe_height`, smoothed over
    time with a Gaussian of `sigma` frames over the frames that have such a label (the others
    get their neighbours' correction, or none far from any). Never raises a root."""
    rotations = rotation_6d_to_matrix(features[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6))[..., LEG_CHAIN, :])
    joints, _ = skeleton.forward_kinematics(rotations, features[..., Slices.ROOT_POS], LEG_CHAIN)
    toes = joints[..., [_IN_CHAIN[leg[3]] for leg in LEGS], 1]                            # [B, F, 2]
    planted = (features[..., Slices.FOOT_GROUND][..., list(_TOE_LABELS)] > contact_on).all(dim=-1)
    lift = (toes.amin(dim=-1) - toe_height).clamp_min(0.0) * planted
    correction, weight = smooth_weighted(lift[..., None], planted.to(lift), sigma)
    correction = torch.where(weight > 1e-3, correction[..., 0], torch.zeros_like(lift)).clamp_min(0.0)
    out = features.clone()
    out[..., 1] = out[..., 1] - correction
    return out


def _normalize(v: torch.Tensor, fallback: torch.Tensor) -> torch.Tensor:
    norm = v.norm(dim=-1, keepdim=True)
    return torch.where(norm > 1e-6, v / norm.clamp_min(1e-12), fallback)


def _angle_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.cross(a, b, dim=-1).norm(dim=-1), (a * b).sum(-1))


def two_bone_ik(hip, knee, ankle, target, hip_rotation, knee_rotation, bend_fallback):
    """Rotations that put the ankle on `target` by bending the knee in the leg's plane and then
    swinging the leg about the hip; every argument batched over [N].

    hip, knee, ankle, target: [N, 3] world positions; hip_rotation, knee_rotation: [N, 3, 3] world
    rotations of hip and knee; bend_fallback: [N, 3] the knee axis to use when the leg is straight.
    Returns the new world rotations of hip and knee. A target out of reach is approached along the
    line from the hip with the leg straight."""
    thigh, shin = (knee - hip).norm(dim=-1), (ankle - knee).norm(dim=-1)
    reach = (target - hip).norm(dim=-1).clamp(1e-3 + (thigh - shin).abs(), 0.9999 * (thigh + shin))
    axis = _normalize(torch.cross(hip - knee, ankle - knee, dim=-1), bend_fallback)
    now = _angle_between(hip - knee, ankle - knee)
    wanted = torch.acos(((thigh**2 + shin**2 - reach**2) / (2 * thigh * shin)).clamp(-1.0, 1.0))
    bend = rotation_about(axis, wanted - now)
    bent_ankle = knee + (bend @ (ankle - knee)[..., None])[..., 0]
    start, goal = bent_ankle - hip, target - hip
    swing_axis = _normalize(torch.cross(start, goal, dim=-1), axis)
    swing = rotation_about(swing_axis, _angle_between(start, goal))
    return swing @ hip_rotation, swing @ bend @ knee_rotation


class MotionCleanup:
    """The cleanup of one stream of generations per batch item (see the module docstring)."""

    def __init__(self, config: CleanupConfig = CleanupConfig(), skeleton: Skeleton | None = None):
        self.config = config
        self.skeleton = skeleton or Skeleton.default()

    def pose_sigmas(self, skill: torch.Tensor | None, batch: int) -> list[float]:
        """The pose smoothing sigma of each of `batch` items of skill indices `skill` [B] (None:
        pose_sigma for all)."""
        if skill is None:
            return [self.config.pose_sigma] * batch
        own = {SKILL_INDEX[name]: float(sigma) for name, sigma in self.config.skill_pose_sigma}
        return [own.get(int(index), self.config.pose_sigma) for index in skill.reshape(-1).tolist()]

    def _smooth_pose(self, previous: torch.Tensor, future: torch.Tensor, skill: torch.Tensor | None) -> torch.Tensor:
        sigmas = self.pose_sigmas(skill, future.shape[0])
        if len(set(sigmas)) == 1:
            return smooth_pose(previous, future, sigmas[0])
        out = future.clone()
        for sigma in set(sigmas):
            items = torch.tensor([i for i, s in enumerate(sigmas) if s == sigma], device=future.device)
            out[items] = smooth_pose(previous[items], future[items], sigma)
        return out

    def __call__(self, future: torch.Tensor, previous: torch.Tensor, trajectory: torch.Tensor | None = None,
                 state: FootLockState | None = None, continuation: torch.Tensor | None = None,
                 skill: torch.Tensor | None = None) -> CleanupResult:
        """future: [B, F, 160] world features of a new generation; previous: [B, >=2, 160] the
        frames shown before it (the ball smoothing uses them all); trajectory: [B, F, 4] the world
        trajectory it was generated for (None: the root is left where the model put it); state: the
        lock state after the last frame shown (None: no toe locked); continuation: [B, 2, 160] the
        two cleaned frames the previous generation would have shown next (None: there is no
        previous generation, and no seam to ease); skill: [B] the skill index each generation was asked
        for, which picks its pose smoothing (None: pose_sigma for every item)."""
        config = self.config
        out = future
        if config.follow_trajectory and trajectory is not None:
            out = follow_trajectory(out, trajectory)
        if continuation is not None:
            out = inertialize_seam(continuation, out, config.seam_halflife)
        out = self._smooth_pose(previous, out, skill)
        out = smooth_ball(previous, out, config.ball_sigma, config.ball_min_weight, config.ball_edge_speed)
        out = self._ground(out, skill)
        state = state or FootLockState.free(future.shape[0])
        if not config.foot_lock:
            return CleanupResult(out, _unchanging(state, future.shape[1]))
        return self._lock_feet(out, state)

    def _ground(self, features: torch.Tensor, skill: torch.Tensor | None) -> torch.Tensor:
        """Stage 5 on the items whose skill is in ground_skills (none without skills)."""
        if skill is None or not self.config.ground_skills:
            return features
        items = skills_among(skill.reshape(-1).cpu(), self.config.ground_skills).nonzero()[:, 0].tolist()
        if not items:
            return features
        skeleton = self.skeleton
        if skeleton.offsets.dim() == 3:      # one body per item
            skeleton = Skeleton(skeleton.offsets[items])
        out = features.clone()
        out[items] = ground_stance(features[items], skeleton, self.config.ground_sigma, self.config.contact_on,
                                   self.config.toe_height)
        return out

    # -- foot lock -------------------------------------------------------------------------------

    def _lock_feet(self, features: torch.Tensor, state: FootLockState) -> CleanupResult:
        rotations = rotation_6d_to_matrix(features[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
        # The legs alone are posed (the lock moves nothing else); `_IN_CHAIN` finds a joint there.
        joints, world_rotations = self.skeleton.forward_kinematics(rotations[..., LEG_CHAIN, :, :],
                                                                   features[..., Slices.ROOT_POS], LEG_CHAIN)
        toes = joints[..., [_IN_CHAIN[leg[3]] for leg in LEGS], :].double().numpy()  # [B, F, 2, 3]
        labels = features[..., Slices.FOOT_GROUND][..., list(_TOE_LABELS)].double().numpy()  # [B, F, 2]
        targets, history = self._targets(toes, labels, state)
        moved = np.abs(targets - toes).max(axis=-1) > 1e-6                          # [B, F, 2]
        if not moved.any():
            return CleanupResult(features, history)
        out = features.clone()
        local = rotations.clone()
        offsets = self.skeleton.offsets.to(features)
        for side, (hip, knee, ankle, toe) in enumerate(LEGS):
            where = torch.from_numpy(moved[..., side])
            if not bool(where.any()):
                continue
            b, f = where.nonzero(as_tuple=True)
            toe_offset = offsets[toe] if offsets.dim() == 2 else offsets[b, toe]
            hip_at, knee_at, ankle_at = _IN_CHAIN[hip], _IN_CHAIN[knee], _IN_CHAIN[ankle]
            ankle_rotation = world_rotations[b, f, ankle_at]
            target = torch.from_numpy(targets[b.numpy(), f.numpy(), side]).to(features)
            ankle_target = target - (ankle_rotation @ toe_offset[..., None])[..., 0]
            hip_rotation, knee_rotation = two_bone_ik(
                joints[b, f, hip_at], joints[b, f, knee_at], joints[b, f, ankle_at], ankle_target,
                world_rotations[b, f, hip_at], world_rotations[b, f, knee_at], world_rotations[b, f, hip_at][..., :, 0])
            parent = world_rotations[b, f, _IN_CHAIN[PARENTS[hip]]]
            local[b, f, hip] = parent.transpose(-1, -2) @ hip_rotation
            local[b, f, knee] = hip_rotation.transpose(-1, -2) @ knee_rotation
            local[b, f, ankle] = knee_rotation.transpose(-1, -2) @ ankle_rotation
        out[..., Slices.ROTATIONS] = matrix_to_6d(local).flatten(-2)
        return CleanupResult(out, history)

    def _targets(self, toes: np.ndarray, labels: np.ndarray, state: FootLockState):
        """Where each toe goes on each frame [B, F, 2, 3], and the lock state around every frame.
        Each toe of each item is a small state machine run frame by frame; on Python floats, as
        a handful of numbers a frame costs a tenth of what numpy's per-call overhead does."""
        history = _unchanging(state, toes.shape[1])
        targets = toes.copy()
        for item in range(toes.shape[0]):
            for side in range(toes.shape[2]):
                target, *after = self._lock_toe(toes[item, :, side].tolist(), labels[item, :, side].tolist(),
                                                bool(state.locked[item, side]), state.anchor[item, side].tolist(),
                                                float(state.weight[item, side]), state.offset[item, side].tolist())
                targets[item, :, side] = target
                for name, values in zip(FootLockState.FIELDS, after):
                    getattr(history, name)[item, 1:, side] = values
        return targets, history

    def _lock_toe(self, toe: list, label: list, locked: bool, anchor: list, weight: float, offset: list):
        """One toe through the frames (toe [F] of [x, y, z], its labels [F]) from its state before
        them: per frame its target, then locked, anchor, weight and offset after it."""
        config = self.config
        lock_in, release_out = 1.0 / config.lock_in_frames, 1.0 / config.release_frames
        out = ([], [], [], [], [])
        for (x, y, z), contact in zip(toe, label):
            away = math.sqrt((x - anchor[0]) * (x - anchor[0]) + (z - anchor[2]) * (z - anchor[2])) > config.release_distance
            grounded = y < config.ground_height
            release = locked and ((contact < config.contact_off and not grounded) or y > config.lock_height or away)
            touch = not locked and (contact > config.contact_on or grounded) and y < config.lock_height
            locked = (locked and not release) or touch
            if touch:
                anchor = [x, config.toe_height, z]
            weight = min(weight + lock_in, 1.0) if locked else max(weight - release_out, 0.0)
            if locked:
                offset = [anchor[0] - x, anchor[1] - y, anchor[2] - z]
            target = [x + weight * offset[0], y + weight * offset[1], z + weight * offset[2]]
            if not locked:
                # A released toe eases back onto the model's path through the air, in an arc at
                # least `step_height` high, so the catch-up is a step rather than a slide.
                target[1] = max(target[1], config.toe_height + config.step_height * math.sin(math.pi * weight))
            target[1] = max(target[1], config.toe_height)
            for values, value in zip(out, (target, locked, anchor, weight, offset)):
                values.append(value)
        return out
