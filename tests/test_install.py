"""The package as a user installs it: a wheel built from the tracked sources, installed into a
fresh directory and run from another working directory.

The shipped studies are package data (``drillctl/studies`` is a symlink to the top-level
``studies/``; the wheel build copies the files).  Before, ``pip install .`` and then
``drillctl reproduce`` from another directory failed: the studies were looked up beside the
source tree.  The wheel is built without touching the worktree (from a copy of the tracked
files), offline: ``pip wheel --no-build-isolation`` with the build backend of this environment,
else ``pip wheel`` with the configured (local) index; the test is skipped, saying why, when
neither can build it.  No kernel runs here (the installed copy would compile the numba kernels
afresh, tens of seconds): the commands used parse and plan only.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.name for p in (ROOT / "studies").glob("*.toml"))


def _tracked_copy(dest: Path) -> None:
    """Copy the files git tracks (symlinks as symlinks) plus untracked new package files."""
    try:
        names = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                               cwd=ROOT, check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:  # not a git checkout
        pytest.skip(f"cannot list the tracked files: {exc}")
    for name in names.splitlines():
        src = ROOT / name
        if not (src.is_file() or src.is_symlink()) or name.startswith(("tests/", "benchmarks/")):
            continue
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), target)
        else:
            shutil.copy2(src, target)


def _build_wheel(src: Path, out: Path) -> Path:
    base = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out)]
    errors = []
    for extra in (["--no-build-isolation"], []):
        res = subprocess.run([*base, *extra, str(src)], capture_output=True, text=True,
                             timeout=120, env={**os.environ, "PIP_NO_INPUT": "1"})
        wheels = sorted(out.glob("drillctl-*.whl"))
        if res.returncode == 0 and wheels:
            return wheels[0]
        errors.append(res.stderr.strip().splitlines()[-1:] or ["?"])
    pytest.skip(f"no build backend available to build the wheel: {errors}")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The wheel's contents installed into an empty target directory (its own site dir)."""
    tmp = tmp_path_factory.mktemp("wheel")
    _tracked_copy(tmp / "src")
    wheel = _build_wheel(tmp / "src", tmp / "dist")
    with zipfile.ZipFile(wheel) as zf:
        shipped = sorted(Path(n).name for n in zf.namelist() if n.startswith("drillctl/studies/"))
    assert shipped == SHIPPED, "the wheel must carry every study of studies/"
    site = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index",
                    "--quiet", "--target", str(site), str(wheel)], check=True, timeout=120)
    return site


def _run(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site), "DRILLCTL_DB": ""}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_installed_package_runs_from_another_directory(installed: Path, tmp_path: Path):
    from drillctl import __version__

    where = _run(installed, tmp_path, "-c",
                 "import drillctl, drillctl.reproduce as c; print(drillctl.__file__); "
                 "print(c.STUDIES)")
    assert where.returncode == 0, where.stderr
    module, studies = where.stdout.split()
    # the installed copy, not the source tree this test runs from
    assert Path(module).is_relative_to(installed)
    assert Path(studies).is_relative_to(installed)
    assert sorted(p.name for p in Path(studies).glob("*.toml")) == SHIPPED

    version = _run(installed, tmp_path, "-m", "drillctl", "--version")
    assert version.returncode == 0, version.stderr
    assert version.stdout.strip() == f"drillctl {__version__}"

    script = installed / "bin" / "drillctl"
    if script.is_file():
        res = subprocess.run([sys.executable, str(script), "--version"], cwd=tmp_path,
                             env={**os.environ, "PYTHONPATH": str(installed)},
                             capture_output=True, text=True, timeout=60)
        assert res.stdout.strip() == f"drillctl {__version__}", res.stderr

    # a quick command on an installed study file, from an unrelated directory
    res = _run(installed, tmp_path, "-m", "drillctl", "validate",
               str(Path(studies) / "paper-table3-lfm.toml"), "--json")
    assert res.returncode == 0, res.stderr
    assert '"points": 4' in res.stdout
    assert not (tmp_path / "data").exists(), "validate must not write a database"
