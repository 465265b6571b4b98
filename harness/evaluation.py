"""Scoring one method output against one sequence's ground truth.

:class:`EvalInputs` loads the ground truth and the output once and is handed to every metric, so
reading a 17 M-point map and transferring a cleaned map onto it happen once per evaluation, not
once per metric. :func:`evaluate` runs the registered metrics and returns plain, JSON-ready data.

A method output is a file or a folder holding one:

- ``labels.parquet``: column ``label`` (0 static, 1 dynamic) with one row per input point, in the
  order of the concatenated scans (the ground-truth order); optional float ``score``, higher =
  more dynamic. Scored exactly.
- ``cleaned_map.pcd`` or ``<method>_output.pcd``: the static points the method kept, scored by the
  nearest-point transfer of the published benchmark (the harness's scoring contract, ``dynbench.harness.transfer``).

A folder with several is read in that order of preference: the exact labels first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Literal

import numpy as np

from dynbench.harness.errors import InputError
from dynbench.harness.transfer import TRANSFER_DISTANCE_M

OutputKind = Literal["cleaned_map", "labels"]
LABELS_FILE = "labels.parquet"
CLEANED_MAP_FILE = "cleaned_map.pcd"
BENCHMARK_OUTPUT_SUFFIX = "_output.pcd"


class NotApplicable(Exception):
    """Raised by a metric that cannot be computed for this output (a PR curve needs scores)."""


@dataclass
class MethodOutput:
    """What a method wrote: the kept points of a cleaned map, or per-point labels (and scores)."""

    path: Path
    kind: OutputKind
    points: np.ndarray | None = None  # (M, 3) float32, cleaned maps only
    labels: np.ndarray | None = None  # (N,) uint8, labels outputs only
    scores: np.ndarray | None = None  # (N,) float64, when the labels file has a score column


@dataclass
class EvalInputs:
    """The ground truth and one method output, shared by all metrics of one evaluation."""

    seq_dir: Path
    gt_path: Path
    gt_xyz: np.ndarray  # (N, 3) float32
    gt_labels: np.ndarray  # (N,) uint8, 0 static / 1 dynamic
    output: MethodOutput
    _predicted: dict[float, np.ndarray] = field(default_factory=dict, repr=False)
    _frames: Any = field(default=None, repr=False)
    #: The cached ground truth these arrays are, when loaded through datasets.array_cache: what is
    #: built over it (the transfer's cell index) is shared by every evaluation on it in this process.
    _truth: Any = field(default=None, repr=False)

    @classmethod
    def load(cls, seq_dir: str | Path, output_path: str | Path) -> "EvalInputs":
        """The ground truth of ``seq_dir`` (read once per process while its files stay the same)
        and the output at ``output_path``."""
        from dynbench.datasets import array_cache

        seq_dir = Path(seq_dir)
        gt_path = ground_truth_path(seq_dir)
        truth = array_cache.ground_truth(seq_dir)
        _check_finite(truth.xyz, gt_path)
        _check_binary(truth.labels, gt_path, "ground-truth label")
        output = load_method_output(output_path, num_points=len(truth.labels), gt_path=gt_path)
        return cls(seq_dir, gt_path, truth.xyz, truth.labels, output, _truth=truth)

    @property
    def gt_dynamic(self) -> np.ndarray:
        return self.gt_labels == 1

    @property
    def scores(self) -> np.ndarray | None:
        return self.output.scores

    def derive(self, key: Any, make: Callable[[], Any]) -> Any:
        """What ``make()`` builds over the ground truth alone (a voxel grid, a cell index), built
        once per ground truth in this process when it came through the array cache."""
        return self._truth.derive(key, make) if self._truth is not None else make()

    def kept(self, transfer_distance_m: float = TRANSFER_DISTANCE_M) -> np.ndarray:
        """Per ground-truth point, True where the method kept it: the complement of
        :meth:`predicted_dynamic`, by the same scoring contract."""
        return ~self.predicted_dynamic(transfer_distance_m)

    def output_points(self) -> np.ndarray:
        """The points the method kept, as a cloud: a cleaned map's own points, or for a labels
        output the ground-truth points it labelled static."""
        if self.output.kind == "labels":
            return self.gt_xyz[self.output.labels == 0]
        return self.output.points

    def frames(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(offsets (F + 1,), sensor origins (F, 3))`` of the scans whose concatenation is the
        ground truth, or ``None`` when the ground truth is not that concatenation."""
        if self._frames is None:
            from dynbench.datasets.io import read_sequence

            sequence = read_sequence(self.seq_dir)
            offsets = sequence.frame_offsets()
            aligned = sequence.ground_truth is None and int(offsets[-1]) == len(self.gt_labels)
            self._frames = (offsets, np.asarray(sequence.poses, np.float64)[:, :3]) if aligned else ()
        return self._frames or None

    def predicted_dynamic(self, transfer_distance_m: float = TRANSFER_DISTANCE_M) -> np.ndarray:
        """Per ground-truth point, True where the method says dynamic (removed).

        Labels are used as they are; a cleaned map is transferred onto the ground truth with this
        distance (by default the harness's scoring contract, 0.05 m), once per distance however
        many metrics ask.
        """
        if self.output.kind == "labels":
            return self.output.labels == 1
        key = float(transfer_distance_m)
        if key not in self._predicted:
            from dynbench.harness.transfer import removed_by_cleaned_map

            self._predicted[key] = removed_by_cleaned_map(self.gt_xyz, self.output.points, key)
        return self._predicted[key]


def ground_truth_path(seq_dir: Path) -> Path:
    """The file that holds the labelled map, for messages (PCD ``gt_cloud.pcd``, else Parquet)."""
    from dynbench.datasets.io import detect_encoding

    if detect_encoding(seq_dir) == "pcd":
        return seq_dir / "gt_cloud.pcd"
    if (seq_dir / "gt_cloud.parquet").is_file():
        return seq_dir / "gt_cloud.parquet"
    return seq_dir / "labels.parquet"


def find_output_file(output_path: str | Path) -> Path:
    """The file to score: ``output_path`` itself, or the one output file inside that folder."""
    path = Path(output_path)
    if path.is_file():
        return path
    if not path.exists():
        raise InputError("method output does not exist", path)
    for name in (LABELS_FILE, CLEANED_MAP_FILE):
        if (path / name).is_file():
            return path / name
    benchmark_style = sorted(path.glob(f"*{BENCHMARK_OUTPUT_SUFFIX}"))
    if len(benchmark_style) == 1:
        return benchmark_style[0]
    if len(benchmark_style) > 1:
        names = ", ".join(p.name for p in benchmark_style)
        raise InputError(f"holds several method outputs ({names}): name the file to score", path)
    raise InputError(
        f"holds no method output ({LABELS_FILE}, {CLEANED_MAP_FILE} or <method>{BENCHMARK_OUTPUT_SUFFIX})", path
    )


def load_method_output(output_path: str | Path, num_points: int, gt_path: Path) -> MethodOutput:
    path = find_output_file(output_path)
    if path.suffix == ".parquet":
        labels, scores = _read_labels_file(path, num_points, gt_path)
        return MethodOutput(path, "labels", labels=labels, scores=scores)
    if path.suffix == ".pcd":
        from dynbench.datasets import array_cache

        points = array_cache.cleaned_map_points(path)  # read already if the run validated it
        _check_finite(points, path)
        return MethodOutput(path, "cleaned_map", points=points)
    raise InputError("is not a method output: expected a .pcd cleaned map or labels.parquet", path)


def _read_labels_file(path: Path, num_points: int, gt_path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        names = pq.read_schema(path).names
        if "label" not in names:
            raise InputError(f"has no 'label' column (columns: {', '.join(names) or 'none'})", path)
        table = pq.read_table(path, columns=["label"] + (["score"] if "score" in names else []))
    except (pa.ArrowException, OSError) as err:
        raise InputError(f"cannot read Parquet: {err}", path) from None
    if table.num_rows != num_points:
        raise InputError(
            f"has {table.num_rows} labels but the ground truth {gt_path} has {num_points} points "
            "(one label per input point, in input order)",
            path,
        )
    label_column = table.column("label")
    if not (pa.types.is_integer(label_column.type) or pa.types.is_boolean(label_column.type)):
        raise InputError(f"column 'label' must be integers 0/1, not {label_column.type}", path)
    if label_column.null_count:
        raise InputError(f"column 'label' has {label_column.null_count} missing values", path)
    raw = label_column.to_numpy()
    _check_binary(raw, path, "label")
    scores = None
    if "score" in table.column_names:
        score_column = table.column("score")
        if not (pa.types.is_floating(score_column.type) or pa.types.is_integer(score_column.type)):
            raise InputError(f"column 'score' must be numbers, not {score_column.type}", path)
        if score_column.null_count:
            raise InputError(f"column 'score' has {score_column.null_count} missing values", path)
        scores = score_column.to_numpy().astype(np.float64, copy=False)
        bad = np.count_nonzero(~np.isfinite(scores))
        if bad:
            raise InputError(f"column 'score' has {bad} NaN or infinite values", path)
    return raw.astype(np.uint8), scores


def _check_finite(xyz: np.ndarray, path: Path) -> None:
    if np.isfinite(xyz).all():  # the usual case, several times faster than counting rows
        return
    bad = np.count_nonzero(~np.isfinite(xyz).all(axis=1))
    if bad:
        raise InputError(f"has {bad} points with NaN or infinite coordinates", path)


def _check_binary(labels: np.ndarray, path: Path, what: str) -> None:
    outside = (labels != 0) & (labels != 1)
    bad = int(np.count_nonzero(outside))
    if bad:
        examples = ", ".join(str(v) for v in np.unique(labels[outside])[:5])
        raise InputError(f"has {bad} {what}s outside {{0, 1}} (e.g. {examples})", path)


#: The bird's-eye raster of a run's outcome: this many cells along the longer side of the box.
OUTCOME_RASTER_CELLS = 400
#: Outcome classes, in the raster's first axis: static kept, static removed, dynamic kept, removed.
OUTCOME_CLASSES = ("TN", "FP", "FN", "TP")


def outcome_arrays(inputs: EvalInputs, predicted: np.ndarray) -> dict[str, np.ndarray]:
    """The per-point outcome of a run, compactly, for the results store: the predicted and the
    true class of every ground-truth point (packed bits; with both, TP / FP / TN / FN), and a
    bird's-eye raster of each outcome's point count over the ground truth's 1st-99th percentile
    box in x and y, so a renderer draws the maps without reading the ground truth."""
    xyz, truth = inputs.gt_xyz, inputs.gt_dynamic
    arrays = {"packed": np.packbits(predicted), "truth_packed": np.packbits(truth), "n": np.int64(len(truth))}
    if len(xyz) == 0:
        return arrays
    step = max(1, len(xyz) // 1_000_000)  # percentiles of an evenly strided sample: the same box every time
    sample = xyz[::step, :2].astype(np.float64)
    low, high = np.percentile(sample, 1, axis=0), np.percentile(sample, 99, axis=0)
    span = np.maximum(high - low, 1e-6)
    cell = float(span.max()) / OUTCOME_RASTER_CELLS
    shape = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
    ix = np.floor((xyz[:, 0] - low[0]) / cell).astype(np.int64)
    iy = np.floor((xyz[:, 1] - low[1]) / cell).astype(np.int64)
    inside = (ix >= 0) & (ix < shape[0]) & (iy >= 0) & (iy < shape[1])
    outcome = truth.astype(np.int64) * 2 + predicted.astype(np.int64)  # TN 0, FP 1, FN 2, TP 3
    flat = (outcome * shape[0] + ix) * shape[1] + iy
    counts = np.bincount(flat[inside], minlength=4 * int(shape[0]) * int(shape[1]))
    arrays["raster"] = counts.reshape(4, int(shape[0]), int(shape[1])).astype(np.uint32)
    arrays["raster_box"] = np.array([low[0], low[1], low[0] + shape[0] * cell, low[1] + shape[1] * cell])
    return arrays


def evaluate(
    seq_dir: str | Path, output_path: str | Path, metrics: Iterable[str] | None = None
) -> dict[str, dict[str, Any]]:
    """Score ``output_path`` on ``seq_dir``: ``{metric name: {"config_id": ..., values...}}``.

    ``metrics=None`` runs every registered metric; one that does not apply to this output (a PR
    curve without scores) reports ``{"not_applicable": reason}``. A metric asked for by name that
    does not apply is an :class:`InputError`.
    """
    return evaluate_inputs(EvalInputs.load(seq_dir, output_path), metrics)


def evaluate_inputs(inputs: EvalInputs, metrics: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    """:func:`evaluate` on inputs already loaded (a caller that also needs them keeps them)."""
    from dynbench.harness.registry import get_registry

    catalogue = get_registry().metrics
    specs = list(catalogue) if metrics is None else [catalogue[name] for name in metrics]
    results: dict[str, dict[str, Any]] = {}
    for spec in specs:
        try:
            values = dict(spec.evaluate(inputs))
        except NotApplicable as why:
            if metrics is not None:
                raise InputError(f"metric {spec.name!r} does not apply: {why}", inputs.output.path) from None
            values = {"not_applicable": str(why)}
        results[spec.name] = {"config_id": spec.config_id, **values}
    return results
