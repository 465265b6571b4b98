"""The leaderboard's figures (matplotlib, Agg backend; written with fixed metadata).

- :func:`plot_error_distance`: the seed paper's Fig. 5, per dataset: for each method, the share of
  its false negatives by distance to the nearest true positive, with its 10th percentile dashed.
- :func:`plot_bev`: per dataset, a bird's-eye view of every method's result, drawn from the outcome
  raster its run stored: kept static points grey, kept dynamic points (ghosts, FN) red, removed
  dynamic (TP) green, removed static (FP) blue.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

COLOURS = {"TN": "#b8b8b8", "FN": "#e8262a", "TP": "#1a9a3a", "FP": "#1f5fd1"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, dpi: int) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", metadata={"Software": None})
    _pyplot().close(fig)
    return path


def plot_error_distance(dataset: str, curves: Sequence[tuple[str, dict]], path: Path, dpi: int = 110) -> Path:
    """``curves``: (method label, the record's ``error_distance.fn_to_tp``) per method."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    cmap = plt.get_cmap("tab10")
    drawn = 0
    for index, (label, data) in enumerate(curves):
        histogram = (data or {}).get("histogram")
        if not histogram or not data.get("count"):
            continue
        edges = np.asarray(histogram["bin_edges_m"], float)
        counts = np.asarray(histogram["counts"], float)
        share = 100.0 * counts / float(data["count"])
        colour = cmap(index % 10)
        overflow = histogram.get("overflow", 0)
        p10 = (data.get("percentiles") or {}).get("p10")
        text = f"{label} (FN {data['count']}" + (f", {overflow} beyond {edges[-1]:g} m" if overflow else "")
        text += f", p10 {p10:.2f} m)" if p10 is not None else ")"
        ax.stairs(share, edges, color=colour, lw=1.6, label=text)
        if p10 is not None and p10 <= edges[-1]:
            ax.axvline(p10, color=colour, ls="--", lw=0.9)
        drawn += 1
    if not drawn:
        ax.text(0.5, 0.5, "no false negatives with a true positive to measure to", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("distance from a false negative to the nearest true positive [m]")
    ax.set_ylabel("share of the method's false negatives [%]")
    ax.set_title(f"{dataset}: where the missed dynamic points are (dashed: 10th percentile)")
    ax.set_xlim(0, 2.0)
    ax.grid(alpha=0.3)
    if drawn:
        ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path, dpi)


def plot_bev(dataset: str, panels: Sequence[tuple[str, dict | None]], path: Path, dpi: int = 90) -> Path:
    """One panel per method, from the outcome raster its run stored (``raster``: point counts of
    TN, FP, FN, TP per cell; ``raster_box``: x0, y0, x1, y1). A cell shows its most telling
    outcome: a ghost kept (FN) over a removed dynamic point (TP) over a static point removed (FP)
    over static kept (TN)."""
    plt = _pyplot()
    columns = min(4, max(1, len(panels)))
    rows = math.ceil(len(panels) / columns)
    box = next((np.asarray(o["raster_box"], float) for _, o in panels if o is not None), np.array([0, 0, 1, 1.0]))
    span = np.maximum(box[2:] - box[:2], 1e-6)
    panel_h = float(np.clip(4.2 * span[1] / span[0], 1.6, 5.5)) + 0.35  # + the panel's title
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, panel_h * rows + 0.6), squeeze=False)
    background = np.array([1.0, 1.0, 1.0])
    rgb = {name: np.array([int(COLOURS[name][i: i + 2], 16) / 255 for i in (1, 3, 5)]) for name in COLOURS}
    for ax, (label, outcome) in zip(axes.flat, panels):
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlim(box[0], box[2])
        ax.set_ylim(box[1], box[3])
        if outcome is None:
            ax.set_title(f"{label}: no outcome stored", fontsize=8)
            continue
        raster = np.asarray(outcome["raster"])  # (4, nx, ny): TN, FP, FN, TP
        image = np.broadcast_to(background, raster.shape[1:] + (3,)).copy()
        for index, name in ((0, "TN"), (1, "FP"), (3, "TP"), (2, "FN")):  # later ones win
            image[raster[index] > 0] = rgb[name]
        x0, y0, x1, y1 = np.asarray(outcome["raster_box"], float)
        ax.imshow(image.transpose(1, 0, 2), origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
        # The whole map's counts when the run stored them (the raster covers the central 98 %).
        counts = outcome.get("counts") or {name: int(raster[i].sum()) for i, name in ((3, "TP"), (1, "FP"), (2, "FN"))}
        ax.set_title(f"{label}: TP {counts['TP']}  FP {counts['FP']}  FN {counts['FN']}", fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    handles = [plt.Line2D([], [], ls="", marker="o", color=COLOURS[n], label=text) for n, text in (
        ("TN", "static, kept"), ("FP", "static, removed (FP)"), ("TP", "dynamic, removed (TP)"),
        ("FN", "dynamic, kept (FN)"))]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"{dataset}: each method's cleaned map, bird's-eye view", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    return _save(fig, path, dpi)
