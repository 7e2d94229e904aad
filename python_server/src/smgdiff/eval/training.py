"""`smgdiff train evaluator`: train the skill classifier behind FID on the training players and
write OUT/evaluator.pt and OUT/MODEL_CARD.md with its accuracy on the held-out test players."""
import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F

from ..atomic import atomic_path
from ..timing import machine
from ..data.soccerx import read_tree
from ..data.splits import load_split
from ..errors import UserError
from ..motion.clip import Clip
from ..motion.features import encode_clip
from ..progress import Progress
from ..skills import SKILL_INDEX, SKILLS
from .features import EVALUATOR_FILE, INPUT_CHANNELS, Evaluator, EvaluatorConfig, SkillClassifier, evaluator_input, save_evaluator

CARD = "MODEL_CARD.md"
TEST_STRIDE = 15          # frames between the test windows the card's accuracy is measured on


@dataclass
class EvaluatorSettings:
    data: Path
    out: Path
    epochs: int = 12
    batch_size: int = 128
    stride: int = 5           # frames between training windows
    lr: float = 2e-3
    seed: int = 0
    force: bool = False       # overwrite OUT/evaluator.pt
    progress: bool = True


def clip_windows(clips: list[Clip], window: int, stride: int, with_clip_index: bool = False):
    """Evaluator inputs [W, window, C] of every `stride`-th window of the clips, and their skills
    [W] (a clip's windows all carry its label, as Soccer-X labels whole clips); with
    `with_clip_index`, also the index in `clips` of each window's clip [W]."""
    inputs, skills = [torch.zeros(0, window, INPUT_CHANNELS)], [torch.zeros(0, dtype=torch.long)]
    owners = [torch.zeros(0, dtype=torch.long)]
    for index, clip in enumerate(clips):
        starts = torch.arange(0, clip.frames - window + 1, stride)
        if len(starts) == 0:
            continue
        features = encode_clip(clip)[starts[:, None] + torch.arange(window)]
        inputs.append(evaluator_input(features, clip.skeleton))
        skills.append(torch.full((len(starts),), SKILL_INDEX[clip.skill]))
        owners.append(torch.full((len(starts),), index))
    if with_clip_index:
        return torch.cat(inputs), torch.cat(skills), torch.cat(owners)
    return torch.cat(inputs), torch.cat(skills)


def confusion_matrix(predicted: torch.Tensor, truth: torch.Tensor, classes: int = len(SKILLS)) -> torch.Tensor:
    """[true skill, predicted skill] window counts."""
    return torch.bincount(truth * classes + predicted, minlength=classes * classes).reshape(classes, classes)


def accuracy_figures(model: SkillClassifier, inputs: torch.Tensor, skills: torch.Tensor) -> dict:
    _, logits = Evaluator(model).embed(inputs)
    confusion = confusion_matrix(logits.argmax(-1), skills)
    per_skill = {SKILLS[i]: float(confusion[i, i] / confusion[i].sum()) for i in range(len(SKILLS)) if confusion[i].sum()}
    return {"accuracy": float(confusion.diagonal().sum() / confusion.sum()),
            "balanced_accuracy": sum(per_skill.values()) / len(per_skill),
            "per_skill": per_skill, "confusion": confusion.tolist(), "windows": len(skills)}


def train_evaluator(settings: EvaluatorSettings) -> dict:
    """Train, write OUT/evaluator.pt and OUT/MODEL_CARD.md; returns the checkpoint's meta."""
    started = time.monotonic()
    path = Path(settings.out) / EVALUATOR_FILE
    if path.exists() and not settings.force:
        raise UserError(f"{path} exists; pass --force to train a new one over it")
    for option, value in (("--epochs", settings.epochs), ("--batch-size", settings.batch_size), ("--stride", settings.stride)):
        if value < 1:
            raise UserError(f"{option} must be at least 1, got {value}")
    report = read_tree(settings.data, progress=settings.progress)
    if settings.progress:
        report.print_left_out(settings.data, "the evaluator's training")
    if not report.clips:
        raise UserError(f"no usable clips in {settings.data}; `smgdiff data check {settings.data}` says why")
    split = load_split(Path(settings.data), report.clips)
    train_clips, test_clips = split.train, split.test
    config = EvaluatorConfig()
    train_inputs, train_skills = clip_windows(train_clips, config.window, settings.stride)
    validation_inputs, validation_skills = clip_windows(split.validation, config.window, TEST_STRIDE)
    test_inputs, test_skills = clip_windows(test_clips, config.window, TEST_STRIDE)
    if min(len(train_inputs), len(validation_inputs), len(test_inputs)) == 0:
        raise UserError(f"{settings.data} has no {config.window}-frame windows for training, validation or "
                        f"testing; the evaluator needs clips of {config.window} frames or more of all three groups")

    torch.manual_seed(settings.seed)
    model = SkillClassifier(config)
    model.input_mean.copy_(train_inputs.mean((0, 1)))
    model.input_std.copy_(train_inputs.std((0, 1)).clamp_min(1e-3))
    # Skills have unequal shares of windows; weighting each by its inverse share makes every
    # skill count alike, as the per-skill FID does.
    counts = torch.bincount(train_skills, minlength=config.skills).clamp_min(1).float()
    class_weights = counts.sum() / (config.skills * counts)
    optimizer = torch.optim.AdamW(model.parameters(), lr=settings.lr, weight_decay=0.01)
    steps_per_epoch = math.ceil(len(train_inputs) / settings.batch_size)
    total = settings.epochs * steps_per_epoch
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, settings.lr, total_steps=total)
    bar = Progress(total, "training evaluator") if settings.progress else None
    history = []
    for epoch in range(settings.epochs):
        model.train()
        order = torch.randperm(len(train_inputs))
        for first in range(0, len(order), settings.batch_size):
            batch = order[first:first + settings.batch_size]
            loss = F.cross_entropy(model(train_inputs[batch]), train_skills[batch], weight=class_weights)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            schedule.step()
            if bar:
                bar.update(note=f"epoch {epoch + 1}, loss {loss.item():.3f}")
        # Reported per epoch on the validation players, never used to choose weights.
        history.append(accuracy_figures(model, validation_inputs, validation_skills)["accuracy"])
    if bar:
        bar.close()
    model.eval()
    meta = {"data": str(settings.data), "seed": settings.seed, "epochs": settings.epochs,
            "batch_size": settings.batch_size, "stride": settings.stride, "learning_rate": settings.lr,
            "train": {"clips": len(train_clips), "windows": len(train_inputs)},
            "test": {"clips": len(test_clips), **accuracy_figures(model, test_inputs, test_skills)},
            "train_accuracy": accuracy_figures(model, train_inputs, train_skills)["accuracy"],
            "split_rule": split.rule, "validation_accuracy_by_epoch": history, "wall_seconds": time.monotonic() - started,
            "machine": machine(), "threads": torch.get_num_threads(), "torch": str(torch.__version__)}
    save_evaluator(path, model, meta)
    write_card(Path(settings.out), model, meta)
    return meta


def write_card(folder: Path, model: SkillClassifier, meta: dict) -> Path:
    test = meta["test"]
    header = "| true \\ predicted | " + " | ".join(SKILLS) + " |"
    rows = [header, "|" + "---|" * (len(SKILLS) + 1)]
    rows += [f"| {SKILLS[i]} | " + " | ".join(str(n) for n in row) + " |" for i, row in enumerate(test["confusion"])]
    parameters = sum(p.numel() for p in model.parameters())
    card = "\n".join([
        "# SMGDiff-RT evaluator (skill classifier behind FID)", "",
        "A 1D-convolution + MLP classifier over 60-frame windows of joint positions and the ball, in",
        "the frame of each window's first root (smgdiff.eval.features). Its 128-d penultimate features",
        "give diversity and, projected on their first principal directions over the training players'",
        "real windows (smgdiff.eval.fid), FID; its predictions give skill accuracy.",
        f"Reproduce with `smgdiff train evaluator --data {meta['data']} --out {folder} --force`.", "",
        "## Accuracy on the held-out test players", "",
        f"- Windows: {test['windows']} (one every {TEST_STRIDE} frames of {test['clips']} test clips); "
        f"accuracy **{100 * test['accuracy']:.1f}%**, balanced (mean over skills) "
        f"{100 * test['balanced_accuracy']:.1f}%; training windows {100 * meta['train_accuracy']:.1f}%.",
        "- Per skill: " + ", ".join(f"{skill} {100 * value:.1f}%" for skill, value in test["per_skill"].items()),
        "- Validation-player accuracy after each epoch (reported, not used to pick weights): " +
        ", ".join(f"{100 * value:.1f}" for value in meta["validation_accuracy_by_epoch"]), "",
        *rows, "",
        "Clips carry one label each (as in Soccer-X), so the windows of a transition clip (stand>dribble",
        "and the like) all carry the skill it ends in: part of the confusion is the labels', not the",
        "classifier's.", "",
        "## Training", "",
        f"- {meta['train']['windows']} windows (one every {meta['stride']} frames) of {meta['train']['clips']} "
        f"training-player clips of `{meta['data']}`; {meta['epochs']} epochs at batch {meta['batch_size']}, "
        f"AdamW, one-cycle learning rate to {meta['learning_rate']}, class-balanced cross-entropy, seed {meta['seed']}.",
        f"- Training time: {meta['wall_seconds'] / 60:.1f} min on {meta['machine']}, {meta['threads']} torch "
        f"thread(s), torch {meta['torch']}.",
        "- Config: " + ", ".join(f"{key}={value}" for key, value in model.config.to_dict().items()) +
        f"; {parameters} parameters, {(folder / EVALUATOR_FILE).stat().st_size / 1e6:.2f} MB.", "",
        "## Known limits", "",
        "- Trained on the built-in procedural dataset: FID measured with it says how close motion is to",
        "  that data. For Soccer-X, train a new one on it (the same command).",
        "- Its features see joint positions and the ball only, not contact labels: foot slide and contacts",
        "  have their own metrics.", ""])
    with atomic_path(folder / CARD) as temporary:
        temporary.write_text(card)
    return folder / CARD
