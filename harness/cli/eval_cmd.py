"""``dynbench eval``: score one method output against a sequence's ground truth."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from dynbench.harness.evaluation import evaluate


def _number(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _pointwise_lines(values: dict[str, Any]) -> list[str]:
    lines = ["  " + "  ".join(f"{k} {_number(values.get(k)):>6}" for k in ("SA", "DA", "AA", "HA", "F1")) + "   [%]"]
    lines.append(
        f"  TP {values['TP']}  FP {values['FP']}  TN {values['TN']}  FN {values['FN']}"
        f"   (static {values['static']}, dynamic {values['dynamic']})"
    )
    if values["DA"] is None:
        lines.append("  DA, AA and HA are undefined: the ground truth has no dynamic point")
    return lines


def _distribution_line(label: str, summary: dict[str, Any]) -> str:
    if not summary["count"]:
        return f"  {label}: none"
    if summary["percentiles"] is None:
        return f"  {label}: {summary['count']} points, no true positive to measure to"
    p = summary["percentiles"]
    return (f"  {label}: {summary['count']} points, p10 {_number(p['p10'], 3)} m, "
            f"p50 {_number(p['p50'], 3)} m, p90 {_number(p['p90'], 3)} m")


def render_text(results: dict[str, dict[str, Any]]) -> str:
    lines: list[str] = []
    for name, values in results.items():
        lines.append(f"{name}  ({values['config_id']})")
        if "not_applicable" in values:
            lines.append(f"  not applicable: {values['not_applicable']}")
        elif name == "pointwise":
            lines += _pointwise_lines(values)
        elif name in ("voxel_prpr", "strict_voxel"):
            lines.append("  " + "  ".join(f"{k} {_number(values[k]):>6}" for k in ("PR", "RR", "F1")) + "   [%]")
            lines.append(f"  voxels: static {values['static_voxels']} ({values['static_preserved']} preserved), "
                         f"dynamic {values['dynamic_voxels']} ({values['dynamic_preserved']} preserved)")
        elif name == "per_scan_iou":
            lines.append("  " + "  ".join(f"{k} {_number(values[k]):>6}" for k in ("IoU", "precision", "recall"))
                         + f"   [%], mean per scan {_number(values['mean_scan_IoU'])} over {values['scans_scored']} scans")
        elif name == "resolution_loss":
            lines.append(f"  static lost {values['static_lost']}: {values['resolution_lost']} to the output's "
                         f"resolution ({_number(values['resolution_m'], 3)} m), {values['false_removals']} false removals")
            lines.append(f"  SA {_number(values['SA'])} -> {_number(values['SA_without_resolution_loss'])} without "
                         f"resolution loss; output/input points {_number(values['point_ratio'], 3)}")
        elif name == "pr_curve":
            lines.append(f"  average precision {_number(values['average_precision'], 4)}"
                         f" over {len(values['thresholds'])} curve points")
        elif name == "error_distance":
            lines.append(_distribution_line("FN to nearest TP", values["fn_to_tp"]))
            lines.append(_distribution_line("FP to nearest TP", values["fp_to_tp"]))
        else:  # a third-party metric: print its plain numbers
            lines += [f"  {k} {v}" for k, v in values.items() if k != "config_id" and isinstance(v, (int, float))]
    return "\n".join(lines)


@click.command("eval")
@click.argument("seq_dir", metavar="SEQ", type=click.Path(path_type=Path))
@click.argument("output", metavar="OUTPUT", type=click.Path(path_type=Path))
@click.option("--metric", "metrics", multiple=True, metavar="NAME",
              help="Run only this metric (repeatable); default: every registered metric.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def command(seq_dir: Path, output: Path, metrics: tuple[str, ...], as_json: bool) -> None:
    """Score OUTPUT (cleaned_map.pcd, <method>_output.pcd, labels.parquet, or a folder holding one)
    against the ground truth of the sequence folder SEQ.

    \b
    Examples:
      dynbench eval data/00 runs/octomap/00/cleaned_map.pcd
      dynbench eval data/00 runs/mymethod/00 --metric pointwise --json
      dynbench eval data/00 runs/erasor/00 --metric pointwise --metric voxel_prpr --metric strict_voxel
    """
    results = evaluate(seq_dir, output, metrics=list(metrics) or None)
    if as_json:
        click.echo(json.dumps({"sequence": str(seq_dir), "output": str(output), "metrics": results},
                              indent=2, allow_nan=False))
    else:
        click.echo(f"{output} on {seq_dir}")
        click.echo(render_text(results))
