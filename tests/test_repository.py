"""The repository stands on its own.

The paper is cited by its full reference in ``docs/paper.md``.  That no tracked file points
outside the repository (a sibling folder, reading notes, tracker numbers) is checked by
``make lint`` (``tools/check_references.py``) over the whole checkout; here the check is run
on a small checkout made for it, to show that it finds each kind of pointer it is meant to
find and passes a clean one (the lint cannot show that of itself).  The planted lines are
assembled from pieces so that this file does not match.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECK = ROOT / "tools" / "check_references.py"


def _checkout(tmp_path: Path, files: dict[str, bytes]) -> Path:
    repo = tmp_path / "repo"
    repo.mkdir()
    for name, data in files.items():
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        (repo / name).write_bytes(data)
    try:
        subprocess.run(["git", "init", "-q"], cwd=repo, check=True, capture_output=True)
        subprocess.run(["git", "add", "."], cwd=repo, check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"no usable git: {exc}")
    return repo


def _lint(repo: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(CHECK), str(repo)], capture_output=True,
                          text=True, timeout=60)


def test_reference_lint_finds_each_pointer_outside(tmp_path):
    planted = {
        "docs/a.md": f"see ../{'shared'}/paper for the derivation\n",
        "drillctl/b.py": f"# from the reading {'NO'}{'TES'}, section 2\n",
        "README.md": f"fixed in {'issue'} 12\n",
        "tests/c.py": f"x = 1  # {'Issues'} 3 and 4\n",
    }
    files = {k: v.encode() for k, v in planted.items()}
    files["docs/ok.md"] = b"Inyang and Whidborne, eq (60): no pointer here\n"
    files["data/blob.bin"] = b"\xff\xfe\x00 binary, not UTF-8"  # skipped, not an error
    repo = _checkout(tmp_path, files)
    res = _lint(repo)
    assert res.returncode == 1, res.stderr
    named = {ln.split(":")[0] for ln in res.stderr.splitlines() if ":1: " in ln}
    assert named == set(planted)  # every planted file, at its line, and nothing else
    assert "4 line(s) point outside the repository" in res.stderr


def test_reference_lint_passes_a_clean_checkout_and_needs_git(tmp_path):
    repo = _checkout(tmp_path, {"README.md": b"drillctl: the paper is in docs/paper.md\n"})
    res = _lint(repo)
    assert (res.returncode, res.stderr) == (0, "")
    bare = tmp_path / "not-a-checkout"
    bare.mkdir()
    res = _lint(bare)
    assert res.returncode == 2 and "not a git checkout" in res.stderr


def test_paper_doc_cites_the_full_reference():
    text = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    flat = " ".join(text.replace("\n>", " ").split())  # a block quote may wrap the line
    assert ('Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling and Control of '
            'Directional Drilling"') in flat
