"""``dynbench demo``: the end-to-end job. Generate the default simulator suite, run every registered
method on it through a results store, write the leaderboard with its figures, print Table I."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import click

#: What the leaderboard sample records beside its records: how it was rendered.
SAMPLE_SETTINGS = "leaderboard.json"
RUNTIME_DATASET = "synthetic/kitti-urban"


def default_datasets() -> list[str]:
    """Every simulator preset, in the simulator's order (the paper's datasets first)."""
    from dynbench.datasets.simulator.presets import PRESETS

    return [f"synthetic/{name}" for name in PRESETS]


def export_sample(store, sample_dir: Path, settings: dict) -> None:
    """Copy the records (not the run folders) to ``sample_dir``: a small store the leaderboard's
    markdown can be rendered from again (``tests/test_leaderboard_sample.py`` does)."""
    from dynbench.harness.atomic import atomic_write_text
    from dynbench.harness.results import ResultsStore

    tmp = sample_dir.with_name(sample_dir.name + ".new")
    shutil.rmtree(tmp, ignore_errors=True)
    sample = ResultsStore(tmp)
    for record in store.records():
        sample.write_record(record)
    for sub in ("runs", "locks", "tmp"):
        shutil.rmtree(tmp / sub, ignore_errors=True)
    atomic_write_text(tmp / SAMPLE_SETTINGS, json.dumps(settings, indent=1) + "\n")
    shutil.rmtree(sample_dir, ignore_errors=True)
    os.rename(tmp, sample_dir)


@click.command("demo")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("demo-out"),
              show_default=True, help="Folder for the results store (OUT/results).")
@click.option("--datasets", "datasets", multiple=True, metavar="NAMES",
              help="Datasets (default: the whole simulator suite).")
@click.option("--methods", "methods", multiple=True, metavar="NAMES", help="Methods (default: all registered).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=min(2, os.cpu_count() or 1), show_default=True,
              help="Runs at once.")
@click.option("--leaderboard", "leaderboard_md", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Where to write the leaderboard (default: OUT/LEADERBOARD.md).")
@click.option("--sample", "sample_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also export the records here, as the leaderboard's committed sample store.")
@click.option("--readme", "readme", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="Also rewrite the Table I section of this README (between its leaderboard markers).")
@click.option("--quiet", is_flag=True, help="No progress lines.")
def command(out_dir, datasets, methods, jobs, leaderboard_md, sample_dir, readme, quiet) -> None:
    """Run every registered method on the simulator suite and print the leaderboard's Table I.

    Runs already in OUT/results are reused, so a second demo only renders. It exits 1 when any run
    did not end ok (the same rule as `dynbench bench`). Without --leaderboard,
    --sample or --readme it writes only under OUT.

    \b
    Examples:
      dynbench demo
      dynbench demo --datasets synthetic/kitti-urban --methods keep_all,erasor --out /tmp/demo
      dynbench demo --leaderboard leaderboard/LEADERBOARD.md --sample leaderboard/results \\
        --readme README.md                                                    # make leaderboard
    """
    from dynbench.harness.batch import Progress, plan_batch, run_batch, split_names
    from dynbench.harness.cli.bench_cmd import print_summary
    from dynbench.harness.executors import LocalExecutor
    from dynbench.harness.registry import get_registry
    from dynbench.harness.results import ResultsStore
    from dynbench.harness.status import RunState
    from dynbench.harness.atomic import atomic_write_text
    from dynbench.leaderboard.report import table_one_markdown, with_readme_table, write_leaderboard

    registry = get_registry()
    order = split_names(datasets, "--datasets") or default_datasets()
    store = ResultsStore(out_dir / "results")
    echo_err = (lambda text: None) if quiet else (lambda text: click.echo(text, err=True))
    runs = plan_batch(registry, store, methods or None, order,
                      on_dataset=lambda name, path: echo_err(f"dataset {name}: {path}"))
    progress = Progress(sum(r.state == RunState.PENDING for r in runs), jobs, quiet=quiet)
    summary = run_batch(runs, store, LocalExecutor(jobs), progress=progress)
    print_summary(summary, echo=lambda text: click.echo(text, err=True))
    if summary.interrupted:
        sys.exit(130)
    names = list(dict.fromkeys(r.dataset for r in runs))
    settings = {"datasets": names, "runtime_dataset": RUNTIME_DATASET if RUNTIME_DATASET in names else names[0]}
    # Only this batch's keys: a store reused across code changes may hold older records.
    leaderboard_md = leaderboard_md or out_dir / "LEADERBOARD.md"
    view = _current_view(store, runs)
    write_leaderboard(view, leaderboard_md, datasets=names, runtime_dataset=settings["runtime_dataset"])
    if sample_dir is not None:
        export_sample(view, sample_dir, settings)
    table = table_one_markdown(view, names)
    if readme is not None:
        atomic_write_text(readme, with_readme_table(readme.read_text(), table))
    click.echo(table)
    click.echo(f"wrote {leaderboard_md}", err=True)
    if not summary.ok:
        sys.exit(1)


class _current_view:
    """The store restricted to this batch's keys (records and run folders as in the store)."""

    def __init__(self, store, runs) -> None:
        self._store, self._ids = store, [r.key.id for r in runs]
        self.root = store.root

    def records(self):
        return [rec for rec in (self._store.get(i) for i in sorted(set(self._ids))) if rec is not None]

    def run_dir(self, key):
        return self._store.run_dir(key)
