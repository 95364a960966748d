"""Provenance of results: drillctl version, git commit, Python and library versions, host.

:func:`provenance` is what a study record (:mod:`drillctl.store.records`) stores about where
its runs were computed; it asks git (a subprocess, read-only) and the installed package
metadata, and never fails for a missing git or package.
"""

from __future__ import annotations

import os
import platform
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from drillctl import __version__

__all__ = ["PROVENANCE_PACKAGES", "provenance"]

#: Libraries whose versions go into :func:`provenance` (looked up without importing them).
PROVENANCE_PACKAGES = ("numpy", "scipy", "numba", "pandas", "pyarrow", "joblib")


def _git_commit(source_dir: Path) -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the git checkout holding ``source_dir``, or ``(None, None)``."""
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}  # never write .git/index.lock

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(source_dir), *args], capture_output=True,
                              text=True, timeout=5, check=False, env=env)

    try:
        top = git("rev-parse", "--show-toplevel", "HEAD")
        if top.returncode != 0:
            return None, None
        lines = top.stdout.split()
        if len(lines) != 2 or not (source_dir.resolve().is_relative_to(Path(lines[0]).resolve())):
            return None, None
        status = git("status", "--porcelain", "--untracked-files=no")
        dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
        return lines[1], dirty
    except (OSError, subprocess.SubprocessError):
        return None, None


def provenance() -> dict[str, Any]:
    """Where results come from, for the study record.

    Returns
    -------
    dict
        ``drillctl_version``; ``git_commit`` and ``git_dirty`` (tracked files modified) of
        the source tree if drillctl runs from a git checkout, else ``None``; ``python``;
        ``packages`` (name -> version, ``None`` if not installed) for
        :data:`PROVENANCE_PACKAGES`; ``host``; ``platform``.  Never raises for a missing
        git or package.
    """
    commit, dirty = _git_commit(Path(__file__).resolve().parent)
    packages: dict[str, str | None] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {
        "drillctl_version": __version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "python": platform.python_version(),
        "python_executable": sys.executable,
        "packages": packages,
        "host": socket.gethostname(),
        "platform": platform.platform(),
    }
