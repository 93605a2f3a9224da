"""Known answers of the termination head's scores: the ROC area, the recall at a false-positive budget."""

from __future__ import annotations

import math

import pytest
import torch

from lecrop_torchrl.training.metrics import termination_scores


def test_a_head_whose_probabilities_are_all_low_still_ranks_collisions_first():
    # ten collisions at p 0.2-0.3, ninety others at p 0.0-0.1: nothing passes 0.5, yet the ranking is perfect
    p = torch.cat([torch.linspace(0.2, 0.3, 10), torch.linspace(0.0, 0.1, 90)])
    ended = torch.cat([torch.ones(10), torch.zeros(90)]).bool()
    s = termination_scores(p, ended, fp_budget=0.05)
    assert s["recall"] == 0.0 and s["false_pos_rate"] == 0.0
    assert s["auc"] == pytest.approx(1.0)
    assert s["recall_at_fp_budget"] == 1.0 and s["threshold_at_fp_budget"] <= 0.1 + 1e-9


def test_the_budget_bounds_the_false_positives_and_sets_the_recall():
    # negatives at 0.00, 0.01, ..., 0.99 (100); positives at 0.955, 0.965, 0.5, 0.2
    neg = torch.arange(100) / 100
    p = torch.cat([neg, torch.tensor([0.955, 0.965, 0.5, 0.2])])
    ended = torch.cat([torch.zeros(100), torch.ones(4)]).bool()
    s = termination_scores(p, ended, fp_budget=0.05)
    t = s["threshold_at_fp_budget"]
    assert int((neg > t).sum()) <= 5 and t == pytest.approx(0.94)  # at most 5 of the 100 negatives above it
    assert s["recall_at_fp_budget"] == 0.5  # 0.955 and 0.965 lie above 0.94
    # AUC by hand: each positive beats that many of the 100 negatives (0.5 and 0.2 each tie one: half each)
    beats = [96, 97, 50.5, 20.5]
    assert s["auc"] == pytest.approx(sum(beats) / 400)


def test_ties_count_half_and_empty_classes_are_nan():
    s = termination_scores(torch.tensor([0.5, 0.5]), torch.tensor([True, False]))
    assert s["auc"] == pytest.approx(0.5)
    s = termination_scores(torch.tensor([0.1, 0.2]), torch.tensor([False, False]))
    assert math.isnan(s["auc"]) and math.isnan(s["recall"]) and s["false_pos_rate"] == 0.0
    with pytest.raises(ValueError, match="3 probabilities for 2 flags"):
        termination_scores(torch.tensor([0.1, 0.2, 0.3]), torch.tensor([True, False]))
