"""``dynbench leaderboard RESULTS``: Table I, Table II and the figures, as markdown."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("leaderboard")
@click.argument("results", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--out", "out_md", type=click.Path(dir_okay=False, path_type=Path), default=Path("LEADERBOARD.md"),
              show_default=True, help="The markdown file; its figures go to plots/ next to it.")
@click.option("--datasets", multiple=True, metavar="NAMES",
              help="Datasets to show, in this order (comma-separated or repeated; default: all, by name).")
@click.option("--runtime-dataset", default=None, help="The dataset of Table II (default: the first shown).")
@click.option("--no-plots", is_flag=True, help="Markdown only.")
@click.option("--no-maps", is_flag=True, help="Skip the bird's-eye views (they read each dataset's ground truth).")
@click.option("--metric", "metrics", multiple=True, metavar="NAME",
              help="What Table I shows (repeatable): pointwise (SA/DA/AA, the default), voxel_prpr, "
                   "strict_voxel, per_scan_iou or any metric with higher-is-better values. The page gets "
                   "one Table I per metric; the first is printed.")
def command(results, out_md, datasets, runtime_dataset, no_plots, no_maps, metrics) -> None:
    """Render the leaderboard of the results store RESULTS and print Table I.

    \b
    Examples:
      dynbench leaderboard results/
      dynbench leaderboard results/ --out site/LEADERBOARD.md --datasets synthetic/kitti-urban,synthetic/av2-city
      dynbench leaderboard results/ --metric voxel_prpr --metric strict_voxel
    """
    from dynbench.harness.batch import split_names
    from dynbench.harness.results import ResultsStore
    from dynbench.leaderboard.report import table_one_markdown, write_leaderboard

    from dynbench.leaderboard.report import table_one_columns

    for metric in metrics:  # refused before anything is written
        table_one_columns(metric)
    store = ResultsStore(results, create=False)
    store.compact()
    order = split_names(datasets, "--datasets") or None
    write_leaderboard(store, out_md, datasets=order, runtime_dataset=runtime_dataset, plots=not no_plots,
                      bev=not no_maps, metrics=metrics)
    click.echo(table_one_markdown(store, order, metrics[0] if metrics else "pointwise"))
    click.echo(f"wrote {out_md}", err=True)
