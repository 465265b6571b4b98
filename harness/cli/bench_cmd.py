"""``dynbench bench``: every method on every dataset, into a resumable results store."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

DEFAULT_RESULTS = Path("results")


def print_summary(summary, echo=click.echo) -> None:
    from dynbench.harness.status import METHOD_STATES, RunState

    counts = summary.as_dict()["counts"]
    overhead = summary.overhead()
    state_text = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    echo(f"batch {'INTERRUPTED' if summary.interrupted else 'finished'} in {summary.wall_s:.1f} s "
         f"on {summary.executor}: {state_text or 'nothing to do'}")
    if sum(counts[s.value] for s in METHOD_STATES):
        echo(f"harness overhead {100 * overhead['overhead_share']:.1f} % of the batch's worker time "
             f"(scoring {100 * overhead['eval_share']:.1f} %)")
    for run in summary.problems:
        if run.state == RunState.SKIPPED:
            reason = (run.record or {}).get("reason", "")
            echo(f"  {run.outcome} (stored; --rerun runs it again): {run.label}: {reason}")
        elif run.state not in (RunState.PENDING, RunState.CANCELLED):
            echo(f"  {run.state}: {run.label}: {run.reason}")
    if not summary.ok:
        echo(f"{len(summary.problems)} of {len(summary.runs)} runs did not end ok")
    if summary.interrupted or counts[RunState.PENDING.value] or counts[RunState.CANCELLED.value]:
        echo("run the same command again to finish the remaining runs")


@click.command("bench")
@click.option("--methods", "methods", multiple=True, metavar="NAMES",
              help="Methods to run (comma-separated or repeated; default: all registered).")
@click.option("--datasets", "datasets", multiple=True, metavar="NAMES",
              help="Registered datasets or sequence folders (comma-separated or repeated; default: all).")
@click.option("--params", "preset", default=None, metavar="PRESET",
              help="A named parameter preset; methods without it run with their defaults.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs at once in the local process pool.")
@click.option("--scheduler", default=None, metavar="ADDR",
              help="Run on a Dask cluster (tcp://host:port) instead of the local pool.")
@click.option("--results", "results_dir", type=click.Path(file_okay=False, path_type=Path),
              default=DEFAULT_RESULTS, show_default=True, help="The results store.")
@click.option("--rerun", is_flag=True, help="Run keys the store already has again (replacing their records).")
@click.option("--timeout", type=float, default=None, help="Seconds before a method is killed (default: its own).")
@click.option("--quiet", is_flag=True, help="No progress lines, only the summary.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
def command(methods, datasets, preset, jobs, scheduler, results_dir, rerun, timeout, quiet, as_json) -> None:
    """Run the matrix of METHODS x DATASETS and keep every result in a store.

    A run's key is its method (name, version, parameters), the content of its inputs and the
    metric configs; keys the store already has are skipped, so an interrupted batch is finished
    by running the same command again. Progress goes to stderr.

    Exit status: 0 when every run ended ok (or another batch is running it); 1 when any run
    failed, timed out, wrote an invalid output or was lost, including runs skipped because the
    store holds such a result (--rerun runs them again); 130 when interrupted.

    \b
    Examples:
      dynbench bench                                   # everything, one run at a time
      dynbench bench -j 2 --datasets synthetic/kitti-urban,synthetic/av2-city
      dynbench bench --methods erasor --params kitti --results results/
      dynbench bench --scheduler tcp://10.0.0.5:8786    # on a Dask cluster (docs/distributed.md)
      dynbench leaderboard results/ --out LEADERBOARD.md
    """
    from dynbench.harness.batch import Progress, plan_batch, run_batch
    from dynbench.harness.executors import make_executor
    from dynbench.harness.registry import get_registry
    from dynbench.harness.results import ResultsStore
    from dynbench.harness.status import RunState

    echo_err = (lambda text: None) if quiet else (lambda text: click.echo(text, err=True))
    registry = get_registry()
    store = ResultsStore(results_dir)
    # The workers start up (about a second each) while the matrix is planned and its inputs hashed.
    with make_executor(jobs, scheduler).start() as executor:
        runs = plan_batch(registry, store, methods or None, datasets or None, preset=preset, rerun=rerun,
                          on_dataset=lambda name, path: echo_err(f"dataset {name}: {path}"))
        pending = sum(1 for r in runs if r.state == RunState.PENDING)
        progress = Progress(pending, 1, quiet=quiet)
        summary = run_batch(runs, store, executor, progress=progress, timeout_s=timeout, rerun=rerun)
    if as_json:
        click.echo(json.dumps(summary.as_dict(), indent=2))
    else:
        print_summary(summary, echo=click.echo)
    if summary.interrupted:
        sys.exit(130)
    if not summary.ok:
        sys.exit(1)
