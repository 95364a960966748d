"""The repository stands on its own: no tracked file points outside it (run by ``make lint``).

The paper is cited by its full reference and what drillctl takes from it is written down in
``docs/paper.md``; no file may send a reader to a sibling folder, to reading notes the
repository does not hold, or to tracker numbers.  The patterns are assembled from pieces so
that this file does not match itself.

Usage: ``python tools/check_references.py [ROOT]`` (default: the checkout holding this
file).  Every file ``git ls-files`` lists under ROOT is read as UTF-8 text (binary files,
such as the golden Parquet files, and symbolic links are skipped).  Exit 0 when no line
matches; 1 with one ``path:line: text`` per matching line on stderr; 2 when ROOT is not a
git checkout.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

OUTSIDE = re.compile("|".join([
    re.escape("../" + "shared"),
    "NO" + "TES",
    "[Ii]" + r"ssues? [0-9]",
]))


def tracked(root: Path) -> list[Path]:
    """The files git tracks under ``root`` (raises CalledProcessError outside a checkout)."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, check=True,
                         capture_output=True).stdout
    return [root / n for n in out.decode().split("\0") if n]


def hits(root: Path) -> list[str]:
    """``path:line: text`` of every line of a tracked text file that points outside."""
    found = []
    for path in tracked(root):
        if path.is_symlink() or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # binary
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                found.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    return found


def main(argv: list[str]) -> int:
    root = Path(argv[0]).resolve() if argv else Path(__file__).resolve().parents[1]
    try:
        found = hits(root)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"check_references: {root} is not a git checkout ({exc})", file=sys.stderr)
        return 2
    for line in found:
        print(line, file=sys.stderr)
    if found:
        print(f"check_references: {len(found)} line(s) point outside the repository (a "
              "sibling folder, reading notes or tracker numbers): write what is meant in "
              "the repository's own words", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
