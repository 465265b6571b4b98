"""``dynbench convert``: rewrite a sequence folder in the other encoding, losslessly."""

from __future__ import annotations

from pathlib import Path

import click

from dynbench.datasets.pcd_encodings import PCD_ENCODINGS


@click.command("convert")
@click.argument("src", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("dst", type=click.Path(path_type=Path))
@click.option("--to", "to", type=click.Choice(["parquet", "pcd"]), required=True, help="Encoding to write.")
@click.option(
    "--pcd-data",
    type=click.Choice(PCD_ENCODINGS),
    default=None,
    help="DATA kind of the PCD files written (default: as the source stored them, else binary).",
)
@click.option("--overwrite", is_flag=True, help="Replace DST if it exists (only once the new one is complete).")
@click.option("--quiet", is_flag=True, help="Print nothing on success.")
def command(src: Path, dst: Path, to: str, pcd_data: str | None, overwrite: bool, quiet: bool) -> None:
    """Convert the sequence SRC (PCD or Parquet) into DST in the other encoding.

    \b
    Examples:
      dynbench convert kitti_00 kitti_00_pq --to parquet
      dynbench convert kitti_00_pq kitti_00_again --to pcd
      dynbench convert seq seq_ascii --to pcd --pcd-data ascii   # readable in a text editor
    """
    from dynbench.datasets.convert import convert_sequence

    out = convert_sequence(src, dst, to, pcd_data, overwrite=overwrite)
    if not quiet:
        click.echo(f"wrote {out} ({to})")
