"""``dynbench fidelity``: each reference method against its published build, point by point."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import click

#: Where a source checkout keeps the fixtures (tests/data/fidelity/README.md says what they are).
DEFAULT_FIXTURES = Path("tests") / "data" / "fidelity"
FIXTURES_ENV = "DYNBENCH_FIDELITY_DIR"


def _pct(value: float) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.3f}"


def _seconds(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def table_markdown(results) -> str:
    """The fidelity table as markdown, one row per method and fixture."""
    lines = [
        "| method | fixture | preset | points agree % | dynamic agree % | AA (dynbench) | AA (published) | "
        "AA diff | kept here only | removed here only | wall s (dynbench / published) | target |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.method} | {r.fixture} | {r.preset or 'default'} | {_pct(r.agreement)} | {_pct(r.dynamic_agreement)} | "
            f"{r.aa:.2f} | {r.published_aa:.2f} | {r.aa_difference:+.2f} | {r.kept_only_here} | {r.removed_only_here} | "
            f"{_seconds(r.wall_s)} / {_seconds(r.published_wall_s)} | {'met' if r.meets_target else 'MISSED'} |"
        )
    return "\n".join(lines)


@click.command("fidelity")
@click.argument("fixtures", required=False, type=click.Path(path_type=Path))
@click.option("--methods", default=None, metavar="NAMES",
              help="Comma-separated methods (default: the five reference methods).")
@click.option("--preset", default=None,
              help="Run every method with this preset instead of the one matching the published configuration.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Keep each run's output in OUT/<method>/<fixture> (default: a temporary folder).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
@click.option("--check", is_flag=True, help="Exit 1 when any run misses the fidelity target.")
def command(fixtures, methods, preset, out_dir, as_json, check) -> None:
    """Run each reference method on fidelity fixtures and compare its verdict on every ground-truth
    point with the published build's.

    FIXTURES is one fixture folder or a folder of them (default: $DYNBENCH_FIDELITY_DIR, else
    tests/data/fidelity of a source checkout). A fixture is a sequence with a published.npz of the
    published builds' verdicts (docs/fidelity.md).

    The target: verdicts agree on at least 99.5 % of all ground-truth points and 99 % of the
    dynamic ones, and AA within 0.3 points.

    \b
    Examples:
      dynbench fidelity
      dynbench fidelity tests/data/fidelity/semi-indoor --methods removert,erasor
      dynbench fidelity --preset corrected --methods octomap --json
    """
    from dynbench.harness.fidelity import find_fixtures, run_fidelity

    root = fixtures or Path(os.environ.get(FIXTURES_ENV) or DEFAULT_FIXTURES)
    names = [m.strip() for m in methods.split(",") if m.strip()] if methods else None
    echo_err = (lambda text: None) if as_json else (lambda text: click.echo(text, err=True))

    def progress(r) -> None:
        echo_err(f"{r.method:<11} {r.fixture:<24} agree {_pct(r.agreement)} % (dynamic {_pct(r.dynamic_agreement)} %)"
                 f"  AA {r.aa:.2f} vs {r.published_aa:.2f}")

    results = run_fidelity(find_fixtures(root), names, out_dir=out_dir, preset=preset, on_result=progress)
    if as_json:
        click.echo(json.dumps([r.as_dict() for r in results], indent=2))
    else:
        click.echo(table_markdown(results))
    if check and not all(r.meets_target for r in results):
        sys.exit(1)
