"""Point-wise SA / DA / AA / HA with the raw confusion counts (seed paper, Section IV.A).

Dynamic is the positive class: TP = dynamic point predicted dynamic (removed), FN = dynamic point
kept, TN = static point kept, FP = static point removed. SA = TN / static, DA = TP / dynamic, both
in percent; AA = sqrt(SA * DA); HA = 2 SA DA / (SA + DA); F1 = 2 TP / (2 TP + FP + FN), the
dynamic class's F-score (harmonic mean of its precision and recall). A ratio whose class is empty is
undefined and reported as ``None`` (JSON null), and so is every score built on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynbench.harness.evaluation import EvalInputs


@dataclass(frozen=True)
class ConfusionCounts:
    tp: int
    fp: int
    tn: int
    fn: int

    @property
    def static(self) -> int:
        return self.tn + self.fp

    @property
    def dynamic(self) -> int:
        return self.tp + self.fn


def confusion_counts(gt_dynamic: np.ndarray, predicted_dynamic: np.ndarray) -> ConfusionCounts:
    gt_dynamic = np.asarray(gt_dynamic, dtype=bool)
    predicted_dynamic = np.asarray(predicted_dynamic, dtype=bool)
    tp = int(np.count_nonzero(gt_dynamic & predicted_dynamic))
    fn = int(np.count_nonzero(gt_dynamic)) - tp
    fp = int(np.count_nonzero(predicted_dynamic)) - tp
    tn = len(gt_dynamic) - tp - fn - fp
    return ConfusionCounts(tp=tp, fp=fp, tn=tn, fn=fn)


def _percent(part: int, whole: int) -> float | None:
    return None if whole == 0 else 100.0 * part / whole


def accuracy_scores(counts: ConfusionCounts) -> dict[str, float | None]:
    sa = _percent(counts.tn, counts.static)
    da = _percent(counts.tp, counts.dynamic)
    if sa is None or da is None:
        return {"SA": sa, "DA": da, "AA": None, "HA": None}
    # The harmonic mean of two zeros is taken as its limit, 0, rather than undefined.
    ha = 0.0 if sa + da == 0 else 2.0 * sa * da / (sa + da)
    return {"SA": sa, "DA": da, "AA": math.sqrt(sa * da), "HA": ha}


def f1_score(counts: ConfusionCounts) -> float | None:
    return _percent(2 * counts.tp, 2 * counts.tp + counts.fp + counts.fn)


def evaluate_pointwise(inputs: EvalInputs, transfer_distance_m: float) -> dict[str, Any]:
    counts = confusion_counts(inputs.gt_dynamic, inputs.predicted_dynamic(transfer_distance_m))
    return {
        **accuracy_scores(counts),
        "F1": f1_score(counts),
        "TP": counts.tp,
        "FP": counts.fp,
        "TN": counts.tn,
        "FN": counts.fn,
        "static": counts.static,
        "dynamic": counts.dynamic,
    }
