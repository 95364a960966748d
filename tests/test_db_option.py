"""``--db DIR`` as documented: the commands that read a database need one there, the
commands that compute (``sweep``, ``reproduce``) make it.

Reading commands (``runs list``, ``runs show``, ``db check``, ``db upgrade``, ``report``) on
a directory that does not exist, or that exists without ``studies/`` and ``runs/``, exit 2
with one line naming the directory and what was expected, and create nothing.  ``sweep``
creates a missing directory (with its parents) and accepts an empty one, but refuses a
file or a directory holding other things; ``reproduce`` does as ``sweep``.
"""

from __future__ import annotations

import pytest
from test_runner import study_file
from typer.testing import CliRunner

from drillctl.cli import app

READERS = {
    "runs list": ["runs", "list"],
    "runs show": ["runs", "show", "x"],
    "db check": ["db", "check"],
    "db upgrade": ["db", "upgrade"],
    "report": ["report", "x"],
}


def cli(*args, env=None):
    return CliRunner().invoke(app, [str(a) for a in args], env=env)


def one_error_line(result) -> str:
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.parametrize("command", list(READERS))
def test_a_missing_directory_is_a_user_error_for_readers(tmp_path, command):
    missing = tmp_path / "no" / "db"
    result = cli(*READERS[command], "--db", missing)
    assert result.exit_code == 2, result.output
    line = one_error_line(result)
    assert f"no run database at {missing}: the directory does not exist" in line
    assert "`drillctl sweep` makes one" in line
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("command", list(READERS))
def test_a_directory_without_a_database_is_a_user_error_for_readers(tmp_path, command):
    other = tmp_path / "papers"
    other.mkdir()
    (other / "notes.txt").write_text("not a database\n")
    result = cli(*READERS[command], "--db", other)
    assert result.exit_code == 2, result.output
    line = one_error_line(result)
    assert (f"no drillctl database at {other}: expected its studies/ and runs/ directories, "
            "found notes.txt") in line
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]  # nothing created


def test_an_empty_directory_is_not_a_database_to_read(tmp_path):
    result = cli("runs", "list", "--db", tmp_path)
    assert result.exit_code == 2
    assert "found an empty directory" in one_error_line(result)


def test_the_environment_variable_is_checked_like_the_option(tmp_path):
    missing = tmp_path / "gone"
    result = cli("runs", "list", env={"DRILLCTL_DB": str(missing)})
    assert result.exit_code == 2
    assert f"no run database at {missing}" in one_error_line(result)


def test_sweep_creates_the_database_and_readers_then_read_it(tmp_path):
    db = tmp_path / "a" / "b" / "db"  # parents created too
    f = study_file(tmp_path, design="")
    assert cli("sweep", f, "--db", db, "--jobs", "1").exit_code == 0
    for command in ("runs list", "db check", "db upgrade"):
        result = cli(*READERS[command], "--db", db)
        assert result.exit_code == 0, (command, result.output)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli("sweep", f, "--db", empty, "--jobs", "1").exit_code == 0
    assert (empty / "runs").is_dir() and (empty / "studies").is_dir()


@pytest.mark.parametrize("command", ["sweep", "reproduce"])
def test_computing_commands_refuse_a_directory_holding_other_things(tmp_path, command):
    other = tmp_path / "papers"
    other.mkdir()
    (other / "notes.txt").write_text("not a database\n")
    args = ["sweep", study_file(tmp_path, design="")] if command == "sweep" else ["reproduce"]
    result = cli(*args, "--db", other, "--jobs", "1")
    assert result.exit_code == 2, result.output
    line = one_error_line(result)
    assert f"no drillctl database at {other}" in line and "give a new or empty directory" in line
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    afile = tmp_path / "file.db"
    afile.write_text("")
    result = cli(*args, "--db", afile, "--jobs", "1")
    assert result.exit_code == 2 and "it is a file, not a directory" in one_error_line(result)
