"""The report's figures: per-item means with intervals, paired marks against the baseline row,
FID resampled with its reference, per-skill figures."""
import math

import pytest
import torch

from smgdiff.eval.fid import fit_feature_space
from smgdiff.eval import metrics
from smgdiff.eval.scoring import PER_SKILL, ItemScores, WindowSet, per_item, per_item_windows, summarise

ITEMS, WINDOWS_PER_ITEM, DIMENSIONS = 120, 4, 8


def windows(shift: float = 0.0, seed: int = 0) -> WindowSet:
    """Windows of ITEMS items of two skills, features drawn around the skill's own mean."""
    generator = torch.Generator().manual_seed(seed)
    item = torch.arange(ITEMS).repeat_interleave(WINDOWS_PER_ITEM)
    skill = item % 2
    features = torch.randn(len(item), DIMENSIONS, generator=generator, dtype=torch.float64) + 3.0 * skill[:, None]
    features[:, 0] += shift
    logits = torch.nn.functional.one_hot(skill, 6).double()
    return WindowSet(features, logits, skill, item)


def row(values: torch.Tensor, window_set: WindowSet) -> ItemScores:
    """A row whose every metric (those of the per-skill tables among them) reads `values`."""
    return ItemScores({metric: values.clone() for metric in PER_SKILL}, torch.arange(ITEMS) % 2, window_set, {})


def test_a_shift_smaller_than_the_spread_is_marked_only_when_it_is_paired():
    spread = torch.randn(ITEMS, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    reference = windows(seed=1)
    space = fit_feature_space(windows(seed=2).features, 4)
    rows = {"SMGDiff": row(spread, windows(seed=3)),
            "shifted": row(spread + 0.1, windows(seed=3)),
            "same": row(spread.clone(), windows(seed=3)),
            "other noise": row(torch.randn(ITEMS, generator=torch.Generator().manual_seed(6), dtype=torch.float64),
                               windows(seed=3)),
            "far": row(spread, windows(shift=2.0, seed=3))}
    out = summarise(rows, reference, space, "SMGDiff", count=500)
    base = out["SMGDiff"]["figures"]["camdm_foot_slide"]
    assert "vs_baseline" not in base and base["low"] <= base["value"] <= base["high"]
    shifted = out["shifted"]["figures"]["camdm_foot_slide"]
    # 0.1 is a tenth of the items' spread: the two rows' intervals overlap, the pairing separates them
    assert shifted["low"] < base["high"] and shifted["vs_baseline"]["separable"]
    assert math.isclose(shifted["vs_baseline"]["value"], 0.1)
    assert not out["same"]["figures"]["camdm_foot_slide"]["vs_baseline"]["separable"]
    assert out["same"]["figures"]["fid"]["vs_baseline"]["value"] == 0.0
    assert not out["other noise"]["figures"]["camdm_foot_slide"]["vs_baseline"]["separable"]
    far = out["far"]["figures"]["fid"]
    assert far["vs_baseline"]["separable"] and far["value"] > out["SMGDiff"]["figures"]["fid"]["value"]
    assert set(out["SMGDiff"]["per_skill"]["skill_accuracy"]) == {"dribble", "trick"}


def test_per_item_windows_measures_each_items_windows_alone():
    window_set = WindowSet(torch.zeros(5, 2), torch.tensor([[1.0, 0], [0, 1], [1, 0], [1, 0], [0, 1]]),
                           torch.tensor([0, 0, 0, 0, 0]), torch.tensor([0, 0, 1, 1, 1]))
    values = per_item_windows(metrics.skill_accuracy, window_set, 3, window_set.logits, window_set.skill)
    assert values[:2].tolist() == pytest.approx([0.5, 2 / 3]) and math.isnan(values[2])


def test_per_item_applies_a_pooled_measure_to_each_item_alone():
    values = torch.tensor([[1.0, 3.0], [5.0, 7.0]])
    assert per_item(lambda x: x.mean(), values).tolist() == [2.0, 6.0]
