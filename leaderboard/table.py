"""The seed paper's tables as markdown: Table I (SA / DA / AA per dataset per method, best in bold)
and Table II (runtime per frame, number of tunable parameters, peak memory)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

COLUMNS = ("SA", "DA", "AA")


@dataclass(frozen=True)
class ScoreRow:
    method: str
    dataset: str
    offline: bool
    ranked: bool
    scores: dict[str, float | None]


def _fmt(value: float | None, bold: bool) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    text = f"{value:.2f}"
    return f"**{text}**" if bold else text


def render_table_one(
    rows: Iterable[ScoreRow], datasets: Sequence[str] | None = None, method_order: Sequence[str] | None = None,
    columns: Sequence[str] = COLUMNS,
) -> str:
    """Rows are methods, column groups datasets. Offline methods are starred, as in the paper.

    The best ranked value of each column is bold (ties all bold); unranked rows (the oracle)
    are listed below a separator and never bold.
    """
    rows = list(rows)
    datasets = list(datasets or dict.fromkeys(r.dataset for r in rows))
    by_key = {(r.method, r.dataset): r for r in rows}
    methods = list(dict.fromkeys(r.method for r in sorted(rows, key=lambda r: (not r.ranked, r.method))))
    if method_order is not None:
        rank = {m: i for i, m in enumerate(method_order)}
        methods.sort(key=lambda m: (rank.get(m, len(rank)), m))
    offline = {r.method: r.offline for r in rows}
    ranked = {r.method: r.ranked for r in rows}

    best: dict[tuple[str, str], float] = {}
    for dataset in datasets:
        for column in columns:
            values = [
                by_key[(m, dataset)].scores.get(column)
                for m in methods
                if ranked[m] and (m, dataset) in by_key
            ]
            values = [v for v in values if v is not None and not math.isnan(v)]
            if values:
                best[(dataset, column)] = round(max(values), 2)

    header = "| Methods | " + " | ".join(f"{d} {c} ↑" for d in datasets for c in columns) + " |"
    rule = "|---|" + "---:|" * (len(datasets) * len(columns))
    lines = [header, rule]
    for method in methods:
        name = f"{method}*" if offline[method] else method
        if not ranked[method]:
            name = f"_{name} (sanity, unranked)_"
        cells = []
        for dataset in datasets:
            row = by_key.get((method, dataset))
            for column in columns:
                value = None if row is None else row.scores.get(column)
                is_best = (
                    ranked[method]
                    and value is not None
                    and not math.isnan(value)
                    and round(value, 2) == best.get((dataset, column))
                )
                cells.append(_fmt(value, is_best))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class RuntimeRow:
    method: str
    offline: bool
    frame_mean_s: float | None
    frame_std_s: float | None
    parameters: int | None
    peak_memory_bytes: int | None
    ranked: bool = True


def _lowest(values) -> float | None:
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return min(values) if values else None


def render_table_two(
    rows: Iterable[RuntimeRow], runtime_label: str = "Runtime/frame [s]", memory: bool = True
) -> str:
    """Rows in the order given; the lowest runtime, parameter count and memory of ranked rows bold.

    Runtime is ``mean ± std`` in seconds, three decimals as in the paper (the comparison for bold
    is on the printed mean); memory is the method's peak resident set in MiB.
    """
    rows = list(rows)
    ranked = [r for r in rows if r.ranked]
    best_time = _lowest(round(r.frame_mean_s, 3) for r in ranked if r.frame_mean_s is not None)
    best_params = _lowest(r.parameters for r in ranked)
    best_memory = _lowest(round(r.peak_memory_bytes / 2**20) for r in ranked if r.peak_memory_bytes is not None)

    def bold(text: str, flag: bool) -> str:
        return f"**{text}**" if flag else text

    header = f"| Methods | {runtime_label} | # Parameters |" + (" Peak memory [MiB] |" if memory else "")
    lines = [header, "|---|---:|---:|" + ("---:|" if memory else "")]
    for row in rows:
        name = f"{row.method}*" if row.offline else row.method
        if not row.ranked:
            name = f"_{name} (sanity, unranked)_"
        if row.frame_mean_s is None:
            runtime = "–"
        else:
            runtime = f"{row.frame_mean_s:.3f} ± {(row.frame_std_s or 0.0):.3f}"
            runtime = bold(runtime, row.ranked and round(row.frame_mean_s, 3) == best_time)
        params = "–" if row.parameters is None else bold(str(row.parameters), row.ranked and row.parameters == best_params)
        cells = [runtime, params]
        if memory:
            if row.peak_memory_bytes is None:
                cells.append("–")
            else:
                mib = round(row.peak_memory_bytes / 2**20)
                cells.append(bold(str(mib), row.ranked and mib == best_memory))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: What Table I shows of each metric (``dynbench leaderboard --metric NAME``): all higher-is-better.
TABLE_ONE_COLUMNS = {
    "pointwise": COLUMNS,
    "voxel_prpr": ("PR", "RR", "F1"),
    "strict_voxel": ("PR", "RR", "F1"),
    "per_scan_iou": ("IoU", "precision", "recall"),
}

#: The protocol comparison: (metric, value, header) per column.
PROTOCOL_COLUMNS = (
    ("pointwise", "SA", "SA"), ("pointwise", "DA", "DA"), ("pointwise", "AA", "AA"),
    ("pointwise", "HA", "HA"), ("pointwise", "F1", "F1"),
    ("voxel_prpr", "PR", "ERASOR PR"), ("voxel_prpr", "RR", "ERASOR RR"), ("voxel_prpr", "F1", "ERASOR F1"),
    ("strict_voxel", "PR", "strict PR"), ("strict_voxel", "RR", "strict RR"), ("strict_voxel", "F1", "strict F1"),
    ("resolution_loss", "SA_without_resolution_loss", "SA w/o res. loss"),
)


@dataclass(frozen=True)
class ProtocolRow:
    method: str
    dataset: str
    offline: bool
    metrics: dict[str, dict]


def render_protocol_table(rows: Iterable[ProtocolRow]) -> str:
    """One row per (method, dataset): the same run scored point-wise and voxel-wise, side by side;
    a protocol that does not apply (or was not computed) is ``–``."""
    header = "| Method | Dataset | " + " | ".join(h for _, _, h in PROTOCOL_COLUMNS) + " |"
    lines = [header, "|---|---|" + "---:|" * len(PROTOCOL_COLUMNS)]
    for row in rows:
        cells = []
        for metric, value, _ in PROTOCOL_COLUMNS:
            number = (row.metrics.get(metric) or {}).get(value)
            cells.append(_fmt(number if isinstance(number, (int, float)) else None, False))
        name = f"{row.method}*" if row.offline else row.method
        lines.append(f"| {name} | {row.dataset} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
