"""What differs between the kinds a run can train: the trajectory model (TGM), the motion
denoiser and the CM baseline (a motion denoiser steered by a target instead of a trajectory).

A task names its configs and learning rate and turns a batch into losses; the loop
(smgdiff.training.loop) owns everything else.
"""
from dataclasses import replace

import torch

from ..data.windows import WindowDataset, compute_stats
from ..errors import UserError
from ..models.checkpoint import stats_of
from ..models.cm import CM_FILE
from ..models.diffusion import Schedule
from ..models.motion import MotionCondition, MotionConfig, build_motion_denoiser
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from ..models.trajectory import TrajectoryCondition, TrajectoryConfig, TrajectoryModel
from ..motion.stats import FeatureStats
from ..motion.trajectory import target_from_trajectory
from ..motion.window import PAST
from .losses import motion_losses, trajectory_losses


class Task:
    """How one kind of model is built and trained; subclasses name their configs."""

    # TrainSettings fields whose `smgdiff train KIND` default differs for this kind (its recipe).
    run_defaults: dict = {}

    def __init__(self, config, feature_stats: FeatureStats, trajectory_stats: FeatureStats):
        self.config, self.feature_stats, self.trajectory_stats = config, feature_stats, trajectory_stats


class MotionTask(Task):
    """x0 of the 45 future frames from a noised copy at a random step, given skill and past
    frames (dropped for `skill_drop` and `past_drop` of the items, for classifier-free guidance)
    and the true future trajectory."""

    kind, title, file, learning_rate = "motion", "the motion denoiser", MOTION_FILE, 5e-4
    default_config = "fast"
    # "realtime" is the size that fits the 12 ms budget compiled on one 2-core CPU thread
    # (python_server/docs/models.md, "Sizes and execution paths").
    configs = {"fast": MotionConfig, "paper": MotionConfig.paper,
               "realtime": lambda: MotionConfig(width=128, layers=3, ff=256),
               "tiny": lambda: MotionConfig(width=32, layers=2, heads=2, ff=64)}
    config_type = MotionConfig

    def __init__(self, config: MotionConfig, feature_stats: FeatureStats, trajectory_stats: FeatureStats):
        super().__init__(config, feature_stats, trajectory_stats)
        self.schedule = Schedule(config.steps)

    def build(self) -> torch.nn.Module:
        return build_motion_denoiser(self.config)

    def losses(self, model, batch: dict, generator: torch.Generator | None = None) -> dict:
        features = self.feature_stats.normalise(batch["features"])
        past, target = features[:, :PAST], features[:, PAST:]
        items, device = target.shape[0], target.device
        t = torch.randint(self.schedule.steps, (items,), generator=generator, device=device)
        noise = torch.randn(target.shape, generator=generator, device=device)
        keep_past = torch.rand(items, generator=generator, device=device) >= self.config.past_drop
        keep_skill = torch.rand(items, generator=generator, device=device) >= self.config.skill_drop
        condition = replace(self.condition(batch, past), keep_past=keep_past, keep_skill=keep_skill)
        predicted = model(self.schedule.q_sample(target, t, noise), t, condition)
        return motion_losses(predicted, target, self.feature_stats, self.config)

    def condition(self, batch: dict, past: torch.Tensor) -> MotionCondition:
        """The condition of a batch with normalised past frames, nothing dropped."""
        return MotionCondition.of(batch["skill"], past, self.trajectory_stats.normalise(batch["future_trajectory"]))


# The CM baseline's recipe (CMTask has the reasons): its model and loss, and its run's length.
CM_MODEL = {"condition": "target", "steps": 4, "dropout": 0.2, "skill_drop": 0.0, "loss_simple": 5.0,
            "loss_velocity": 10.0, "loss_position": 1.0, "loss_foot": 1.0}
CM_RUN_STEPS = 6000


class CMTask(MotionTask):
    """The CM baseline, CAMDM-style: the motion denoiser's objective with the target of the
    window's true future (the straight path from the last past frame's root to the last future
    frame's, its speed over the 1.5 s and the heading there: smgdiff.motion.trajectory
    .target_from_trajectory) in place of its trajectory.

    The recipe (CM_MODEL, CM_RUN_STEPS, run_defaults, the learning rate) is CAMDM's where this
    loop and loss have the part: AdamW at 5e-4 with cosine decay to 0.1x, 4 diffusion steps in
    training and sampling, the past dropped for 15% of the items (for guidance on it, which it
    samples without, as SMGDiff's rows do), dropout 0.2 and loss weights x0 5, velocity 10, FK
    positions 1, foot 1 (their FK-velocity term has no counterpart here). CAMDM has no skill
    guidance, so the skill is never dropped. Scaled to 2
    CPU cores: SMGDiff's own fast layout at d 128 (theirs: d 256 over 147 tokens; d 256 costs
    about twice the step here), batch 128 (theirs 1024) and 6000 steps (theirs 500 epochs). A step
    costs two thirds of a motion-denoiser step (12 condition tokens instead of 56), about 0.75 s
    on 2 cores, so the run takes about 80 minutes (`smgdiff bench train --kind cm`)."""

    kind, title, file, learning_rate = "cm", "the CM baseline (CAMDM-style motion denoiser)", CM_FILE, 5e-4
    default_config = "camdm"
    configs = {"camdm": lambda: MotionConfig(**CM_MODEL),
               "tiny": lambda: MotionConfig(**{**CM_MODEL, "width": 32, "layers": 2, "heads": 2, "ff": 64})}
    run_defaults = {"steps": CM_RUN_STEPS, "batch_size": 128, "val_every": 250, "save_every": 250}

    def condition(self, batch: dict, past: torch.Tensor) -> MotionCondition:
        return MotionCondition.of(batch["skill"], past, target=target_from_trajectory(batch["future_trajectory"]))


class TrajectoryTask(Task):
    """The future trajectory from skill, past trajectory and waypoints of the true future,
    roughened (noise, dropped waypoints) the way keyboard waypoints are rough."""

    kind, title, file, learning_rate = "trajectory", "the trajectory model (TGM)", TRAJECTORY_FILE, 3e-4
    default_config = "default"
    configs = {"default": TrajectoryConfig, "tiny": lambda: TrajectoryConfig(width=32, layers=1, heads=2, ff=64)}
    config_type = TrajectoryConfig

    def build(self) -> torch.nn.Module:
        return TrajectoryModel(self.config)

    def losses(self, model, batch: dict, generator: torch.Generator | None = None) -> dict:
        stats = self.trajectory_stats
        waypoints = stats.normalise(batch["waypoints"])
        waypoints = waypoints + self.config.waypoint_noise * torch.randn(
            waypoints.shape, generator=generator, device=waypoints.device)
        keep = torch.rand(waypoints.shape[:2], generator=generator, device=waypoints.device) >= self.config.waypoint_drop
        condition = TrajectoryCondition(batch["skill"], waypoints, stats.normalise(batch["past_trajectory"]), keep)
        return trajectory_losses(model, condition, stats.normalise(batch["future_trajectory"]), self.config, generator)


TASKS = {task.kind: task for task in (TrajectoryTask, MotionTask, CMTask)}


def make_task(settings, resumed: dict | None, train_set: WindowDataset):
    """(task, config name) for a run's TrainSettings: a resumed run, or one started from another
    checkpoint, keeps that checkpoint's config and statistics; a new one takes the named config
    and the statistics of its training windows."""
    task_type = TASKS[settings.kind]
    if resumed:
        config, stats = task_type.config_type(**resumed["config"]), (stats_of(resumed, "feature_stats"),
                                                                      stats_of(resumed, "trajectory_stats"))
        name = resumed["meta"]["config_name"]
    else:
        name = settings.config or task_type.default_config
        if name not in task_type.configs:
            raise UserError(f"unknown {settings.kind} config {name!r}; choose from {', '.join(task_type.configs)}")
        config, stats = task_type.configs[name](), compute_stats(train_set)
    if settings.loss_ball is not None:
        config = replace(config, loss_ball=settings.loss_ball)
    return task_type(config, *stats), name
