"""Which files of ``pcd/`` are a sequence's scans, and in which order: one rule
(:func:`dynbench.datasets.pcd_sequence.is_scan_file`), kept by the Python readers, the staging of
a method's inputs and the native reader alike. The native side is checked through a real binary:
keep_all writes the scans it read, in the order it read them."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from test_native_common import keep_all, make_scan, write_scan, xyz  # noqa: F401  (keep_all: a fixture)

from dynbench.adapters.staging import stage_inputs
from dynbench.datasets.pcd import read_pcd
from dynbench.datasets.pcd_sequence import scan_paths
from dynbench.harness.registry import get_registry

#: Scans, and files a careless listing would take for scans. The names sort differently by
#: number, by byte and by case, to pin the order down.
SCANS = ("000002.pcd", "000010.pcd", "00009.pcd", "A.pcd", "link.pcd", "é.pcd", "a.pcd")
NOT_SCANS = (".000001.pcd", "._000003.pcd", "000004.PCD", "000005.pcd.tmp", "000006.pcd~", ".pcd")


@pytest.fixture()
def tricky_sequence(tmp_path):
    rng = np.random.default_rng(3)
    seq = tmp_path / "seq"
    scans = {}
    for i, name in enumerate(SCANS + NOT_SCANS):
        if name == "link.pcd":
            continue
        scans[name] = make_scan(rng, 10 + i)
        write_scan(seq / "pcd" / name, scans[name], "binary", (i, 0, 1.7, 1, 0, 0, 0))
    (seq / "pcd" / "link.pcd").symlink_to("000002.pcd")
    scans["link.pcd"] = scans["000002.pcd"]
    (seq / "pcd" / "000007.pcd").mkdir()  # a folder is not a scan either
    return seq, scans


def test_python_lists_exactly_the_scans_in_code_point_order(tricky_sequence):
    seq, _ = tricky_sequence
    assert [p.name for p in scan_paths(seq)] == sorted(SCANS)
    assert sorted(SCANS) == ["000002.pcd", "000010.pcd", "00009.pcd", "A.pcd", "a.pcd", "link.pcd", "é.pcd"]


def test_the_native_reader_reads_the_same_scans_in_the_same_order(keep_all, tricky_sequence, tmp_path):  # noqa: F811
    seq, scans = tricky_sequence
    params = tmp_path / "params.toml"
    params.write_text("")
    out = tmp_path / "out"
    out.mkdir()
    done = subprocess.run([str(keep_all), str(seq), str(params), str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    expected = np.concatenate([xyz(scans[p.name]) for p in scan_paths(seq)])
    assert np.array_equal(read_pcd(out / "cleaned_map.pcd").xyz(), expected)


def test_staging_hands_a_method_the_same_scans(tricky_sequence, tmp_path):
    seq, _ = tricky_sequence
    staged = stage_inputs(get_registry().methods["keep_all"], seq, tmp_path / "staged")
    assert sorted(p.name for p in (staged / "pcd").iterdir()) == sorted(SCANS)
