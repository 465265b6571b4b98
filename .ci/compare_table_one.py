"""Exit 1, with a diff, unless two leaderboard pages have the same Table I (runtimes, memory and the
machine are in other sections, so they may differ)."""

from __future__ import annotations

import difflib
import sys
from pathlib import Path

from dynbench.leaderboard.report import table_one_section


def main(demo: str, committed: str) -> int:
    ours, theirs = (table_one_section(Path(p).read_text()) for p in (demo, committed))
    if ours == theirs:
        print(f"Table I of {demo} equals {committed}")
        return 0
    sys.stdout.writelines(difflib.unified_diff(theirs.splitlines(True), ours.splitlines(True), committed, demo))
    print(f"\nTable I of {demo} differs from the committed {committed}: the demo does not reproduce it", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
