"""Both stages together: waypoints -> trajectory (TGM) -> motion (denoiser + sampler).

Everything here is batched and in the canonical frame of each item (the last past frame's root
on the ground, facing +Z), in real units; normalisation happens inside.
"""
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from ..motion.features import decode_ball
from ..motion.layout import Slices
from ..motion.trajectory import TrajectorySlices, gaussian_smooth
from ..motion.physics import on_the_ground, rolled_path
from ..skills import SKILL_INDEX, SKILLS
from .checkpoint import load_checkpoint, model_from_checkpoint, stats_of
from .batching import BATCH_SIZES, FixedShapes, check_sizes
from .diffusion import GuidanceBatch, Generators, RescaledSteps, Sampler, Schedule
from .fastpath import EXECUTION_PATHS, PADDED_PATHS, compiled_function
from .graphs import CudaGraphs
from .guidance import ContactGuidance, GuidanceConfig
from .motion import MotionCondition
from .trajectory import TrajectoryCondition

TRAJECTORY_FILE = "trajectory.pt"
MOTION_FILE = "motion.pt"
# Frames (Gaussian sigma) the TGM's trajectory is smoothed over, its past included; see
# Pipeline.future_trajectory.
TRAJECTORY_SMOOTHING = 3.0


def check_skill_guidance(weight: float | None = None, skills=None, share: float | None = None) -> None:
    """ValueError, saying what is wrong, for a bad skill guidance setting (None: not given)."""
    if weight is not None and not weight >= 0:
        raise ValueError(f"skill guidance weight must be >= 0 (1: none), got {weight}")
    unknown = [name for name in skills or () if name not in SKILL_INDEX]
    if unknown:
        raise ValueError(f"unknown skill(s) {', '.join(map(str, unknown))} for skill guidance; skills are {', '.join(SKILLS)}")
    if share is not None and not 0 < share <= 1:
        raise ValueError(f"skill guidance share must be in (0, 1] of the steps, got {share}")


@dataclass(frozen=True)
class SkillGuidance:
    """Classifier-free guidance on the skill, as a sampling setting: its `weight` (1: off; any
    other value costs one more denoiser pass per guided step), the `skills` it applies to (empty:
    every skill) and the `share` of the denoising steps, the noisiest first, it runs on. A field
    left None takes the motion model's own (its config holds the shipped default)."""

    weight: float | None = None
    skills: tuple | None = None
    share: float | None = None

    def __post_init__(self):
        if self.skills is not None:
            object.__setattr__(self, "skills", tuple(self.skills))
        check_skill_guidance(self.weight, self.skills, self.share)

    def config_keys(self) -> dict:
        """The motion config's keys for the fields that are set (what `models ship` stores)."""
        keys = {"skill_guidance": self.weight, "skill_guidance_skills": self.skills,
                "skill_guidance_share": self.share}
        return {key: value for key, value in keys.items() if value is not None}


class FixedShapeDenoiser:
    """A motion denoiser whose condition encoding and steps run on fixed batch sizes
    (smgdiff.models.batching); the encoded condition keeps its padding rows, which the steps use
    as theirs."""

    def __init__(self, denoiser, sizes, runner):
        self.denoiser = denoiser
        self.encode = FixedShapes(denoiser.encode, sizes, trim=False, runner=runner(denoiser.encode, "encode"))
        self.step = FixedShapes(denoiser, sizes, runner=runner(denoiser.forward, "denoiser"))

    @property
    def config(self):
        return self.denoiser.config

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, condition) -> torch.Tensor:
        return self.step(x_t, t, condition)


class Pipeline:
    def __init__(self, trajectory_payload: dict, motion_payload: dict, device="cpu", steps: int | None = None,
                 guidance_weight: float = 1.0, execution: str = "eager", contact_guidance: GuidanceConfig | None = None,
                 trajectory_smoothing: float = TRAJECTORY_SMOOTHING, skill_guidance: SkillGuidance = SkillGuidance(),
                 batch_sizes=BATCH_SIZES, cuda_graphs: bool | None = None):
        """`execution`: "eager", "padded" (the network passes on the fixed `batch_sizes`) or
        "compile" (padded and compiled); smgdiff.models.fastpath. `cuda_graphs` (padded paths):
        replay each batch size's CUDA graph (smgdiff.models.graphs); None: on a CUDA device;
        True on a CPU: the graphs' static buffers without a capture (how they are tested).
        `contact_guidance`: CGM settings; None (the default) samples without it.
        `trajectory_smoothing`: Gaussian sigma in frames for the TGM's output (0: none).
        `guidance_weight`: classifier-free guidance weight on the past motion (1: none; any other
        value costs one more denoiser pass per step). `skill_guidance`: guidance on the skill, each
        field not given taken from the motion model's config."""
        if trajectory_smoothing < 0:
            raise ValueError(f"trajectory_smoothing must be >= 0 frames, got {trajectory_smoothing}")
        if execution not in EXECUTION_PATHS:
            raise ValueError(f"execution must be one of {EXECUTION_PATHS}, got {execution!r}")
        self.device = torch.device(device)
        self.trajectory_model = model_from_checkpoint(trajectory_payload).to(self.device)
        self.denoiser = model_from_checkpoint(motion_payload).to(self.device)
        self.execution, self.batch_sizes = execution, check_sizes(batch_sizes)
        on_gpu = self.device.type == "cuda"
        self.cuda_graphs = execution in PADDED_PATHS and (on_gpu if cuda_graphs is None else cuda_graphs)
        # what runs the network passes: the modules themselves, or their fixed-shape wrappers
        self.trajectory_network, self.network_denoiser = self.trajectory_model, self.denoiser
        if execution in PADDED_PATHS:
            self.trajectory_network = FixedShapes(self.trajectory_model, self.batch_sizes,
                                                  runner=self._runner(self.trajectory_model.forward, "tgm"))
            self.network_denoiser = FixedShapeDenoiser(self.denoiser, self.batch_sizes, self._runner)
        self.feature_stats = stats_of(motion_payload, "feature_stats").to(self.device)
        self.trajectory_stats = stats_of(trajectory_payload, "trajectory_stats").to(self.device)
        self.motion_trajectory_stats = stats_of(motion_payload, "trajectory_stats").to(self.device)
        self.contact_guidance = contact_guidance
        self.trajectory_smoothing = trajectory_smoothing
        self.guidance_weight = guidance_weight
        config = self.denoiser.config
        # the settings sampled with, given or the model's own
        self.skill_guidance = config.skill_guidance if skill_guidance.weight is None else skill_guidance.weight
        skills = tuple(config.skill_guidance_skills if skill_guidance.skills is None else skill_guidance.skills)
        self.skill_guidance_skills = skills
        self.skill_guidance_share = config.skill_guidance_share if skill_guidance.share is None else skill_guidance.share
        check_skill_guidance(self.skill_guidance, skills, self.skill_guidance_share)
        # [6] bool: which skill indices get skill guidance
        self.skill_guided = torch.tensor([not skills or name in skills for name in SKILLS], device=self.device)
        self.set_steps(steps or motion_payload["config"]["steps"])
        self.meta = {"trajectory": trajectory_payload.get("meta", {}), "motion": motion_payload.get("meta", {})}

    def set_steps(self, steps: int) -> None:
        """Sample with `steps` denoising steps from now on (the denoiser is told the noise level it
        was trained with at each); contact guidance keeps its last steps."""
        self.sampler = Sampler(Schedule(steps).to(self.device), self.guidance_weight, self.skill_guidance,
                               self.skill_guidance_share)
        trained = self.denoiser.config.steps
        network = self.network_denoiser
        self.step_denoiser = network if steps == trained else RescaledSteps(network, trained, steps)
        if self.contact_guidance is not None:
            ContactGuidance(self.feature_stats, config=self.contact_guidance).attach(self.sampler)

    def _runner(self, function, name: str):
        """What runs `function` (a module's forward or encode) on one fixed batch size: itself,
        compiled, and/or replayed from CUDA graphs."""
        if self.execution == "compile":
            function = compiled_function(function)
        if self.cuda_graphs:
            return CudaGraphs(function, name, capture=self.device.type == "cuda")
        return lambda size, args: function(*args)

    @torch.no_grad()
    def warm_up(self, progress=None) -> None:
        """Run each network function once at every fixed batch size, so that serving finds them
        compiled (and captured): nothing compiles after this. `progress(done, total, size,
        seconds)` is told after each size. A no-op on the eager path."""
        if self.execution not in PADDED_PATHS:
            return
        trajectory, motion = self.trajectory_model.config, self.denoiser.config
        for done, size in enumerate(self.batch_sizes, 1):
            began = time.perf_counter()
            skill = torch.zeros(size, dtype=torch.long, device=self.device)
            zeros = lambda *shape: torch.zeros((size,) + shape, device=self.device)  # noqa: E731
            self.trajectory_network(zeros(trajectory.future_frames, trajectory.trajectory_dim),
                                    TrajectoryCondition.of(skill, zeros(trajectory.waypoints, trajectory.trajectory_dim),
                                                           zeros(trajectory.past_frames, trajectory.trajectory_dim)))
            condition = MotionCondition.of(skill, zeros(motion.past_frames, motion.feature_dim),
                                           zeros(motion.future_frames, motion.trajectory_dim))
            encoded = self.network_denoiser.encode(condition)
            self.step_denoiser(zeros(motion.future_frames, motion.feature_dim), skill, encoded)
            if self.device.type == "cuda":
                torch.cuda.synchronize(self.device)
            if progress is not None:
                progress(done, len(self.batch_sizes), size, time.perf_counter() - began)

    @staticmethod
    def load(model_dir, **options) -> "Pipeline":
        model_dir = Path(model_dir)
        return Pipeline(load_checkpoint(model_dir / TRAJECTORY_FILE, "trajectory"),
                        load_checkpoint(model_dir / MOTION_FILE, "motion"), **options)

    @torch.no_grad()
    def future_trajectory(self, skill: torch.Tensor, waypoints: torch.Tensor, past_trajectory: torch.Tensor,
                          generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, K, 4] waypoints, [B, 10, 4] past -> [B, 45, 4] future trajectory.

        The TGM's samples are smoothed over time (`trajectory_smoothing`) together with the past,
        so they also start where the past ends: the CPU-trained TGM's frame-to-frame noise (its
        root acceleration: python_server/docs/models.md) would otherwise shake the body the motion model
        puts on the trajectory. The motion model was trained on smoothed
        trajectories as well (smgdiff.data.windows)."""
        stats = self.trajectory_stats
        condition = TrajectoryCondition.of(skill.to(self.device), stats.normalise(waypoints.to(self.device)),
                                           stats.normalise(past_trajectory.to(self.device)))
        future = stats.denormalise(self.trajectory_model.sample(condition, generator, self.trajectory_network))
        heading = future[..., TrajectorySlices.HEADING]
        future[..., TrajectorySlices.HEADING] = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        if self.trajectory_smoothing > 0:
            past = past_trajectory.to(future)
            future = gaussian_smooth(torch.cat([past, future], dim=-2), self.trajectory_smoothing)[..., past.shape[-2]:, :]
        return future

    def skill_guidance_settings(self) -> SkillGuidance:
        """The skill guidance this pipeline samples with (given or the model's own), every field
        set: another Pipeline given it samples the same way."""
        return SkillGuidance(self.skill_guidance, self.skill_guidance_skills, self.skill_guidance_share)

    def describe_skill_guidance(self) -> str:
        """E.g. "2 on shoot, the first 2 of 8 steps", or "off"."""
        if self.skill_guidance == 1.0:
            return "off"
        steps, guided = self.sampler.schedule.steps, self.sampler.skill_guided_steps
        return (f"{self.skill_guidance:g} on {', '.join(self.skill_guidance_skills) or 'every skill'}, "
                + ("every step" if guided == steps else f"the first {guided} of {steps} steps"))

    def guided_skill_indices(self) -> list[int]:
        """The indices of the skills that get skill guidance ([] while it is off)."""
        return self.skill_guided.nonzero()[:, 0].tolist() if self.skill_guidance != 1.0 else []

    def guidance_groups(self, condition: MotionCondition) -> list:
        """(term, items, condition without it) for each guidance term this batch needs, the skill's
        last (the sampler leaves it out on unguided steps): items None for the whole batch, else
        the index tensor of the items whose skill is guided; none for a weight of 1 or a batch
        with no guided skill."""
        groups = []
        if self.guidance_weight != 1.0:
            groups.append(("past", None, condition.drop_past()))
        if self.skill_guidance != 1.0:
            guided = self.skill_guided[condition.skill]
            if bool(guided.all()):
                groups.append(("skill", None, condition.drop_skill()))
            elif bool(guided.any()):
                items = guided.nonzero()[:, 0]
                groups.append(("skill", items, condition.take(items).drop_skill()))
        return groups

    def future_motion(self, skill: torch.Tensor, past_features: torch.Tensor, future_trajectory: torch.Tensor,
                      generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, 10, 160] past frames, [B, 45, 4] trajectory -> [B, 45, 160] frames."""
        condition = MotionCondition.of(skill.to(self.device), self.feature_stats.normalise(past_features.to(self.device)),
                                       self.motion_trajectory_stats.normalise(future_trajectory.to(self.device)))
        groups = self.guidance_groups(condition)
        with torch.no_grad():
            if groups:  # one stacked batch: the conditional items and each guided variant
                terms, items, variants = zip(*groups)
                stacked = MotionCondition.cat([condition, *variants])
                encoded = GuidanceBatch(self.network_denoiser.encode(stacked), terms, items)
            else:
                encoded = self.network_denoiser.encode(condition)
        shape = (skill.shape[0], self.denoiser.config.future_frames, self.denoiser.config.feature_dim)
        guided = self.contact_guided(skill, past_features)
        x0 = self.sampler.sample(self.step_denoiser, shape, encoded, generator=generator, device=self.device,
                                 hooked=guided, ball_path=self.played_ball_path(past_features, shape[1], guided))
        return self.feature_stats.denormalise(x0)

    def played_ball_path(self, past_features: torch.Tensor, frames: int,
                         guided: torch.Tensor | None = None) -> torch.Tensor | None:
        """[B, frames, 3] where the ball of the last past frame [B, 10, 160] rolls untouched, by
        free-ball physics, in the past's frame; NaN where the features hold no ball position or
        the ball is in the air (a flight would cost the 10-substep loop, tens of ms a generation;
        guidance takes the model's own ball there). None unless contact guidance pulls the feet
        to the played ball and guides an item (`guided`: [B] bool, None for all)."""
        config = self.contact_guidance
        if config is None or not config.enabled or config.target != "played":
            return None
        if guided is not None and not bool(guided.any()):
            return None
        last = past_features[:, -1].detach().cpu().double()
        ball, known, _ = decode_ball(last)
        position, velocity = torch.nan_to_num(ball).numpy(), last[:, Slices.BALL_VEL].numpy()
        rolling = torch.from_numpy(on_the_ground(position, velocity)) & known
        path = torch.from_numpy(rolled_path(position, velocity, frames)).float()
        return torch.where(rolling[:, None, None], path, torch.full_like(path, float("nan"))).to(self.device)

    def contact_guided(self, skill: torch.Tensor, past_features: torch.Tensor) -> torch.Tensor | None:
        """[B] bool: the items contact guidance may change, those of a guided skill ([B] indices)
        whose last past frame [B, 10, 160] has the ball in reach when it asks for that (None: every
        item, or no contact guidance)."""
        config = self.contact_guidance
        if config is None or (not config.only_with_ball and config.guides_every_skill()):
            return None
        guided = config.guided_skills(skill.to(self.device))
        if config.only_with_ball:
            guided = guided & (past_features[:, -1, Slices.BALL_WEIGHT.start] > 0).to(self.device)
        return guided
