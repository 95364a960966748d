"""docs/tutorial.md, run as written: the study file it shows is written under its name, each
``drillctl ...`` line of its shell blocks is run (typer's CliRunner, in an empty directory with
the database there) and each Python snippet is executed, in the order of the page, so the page
and what drillctl does cannot drift apart.  Every line of output the page shows (but
elisions and timings) must be among the lines the steps before it printed, and each step's
output is checked for what the page says it means (exit codes, runs stored and drilled to
``until_md``, the report's files, the tuned gains and the margins and objective the tuning
prints against the tuned sweep's stored runs, the row counts pandas and DuckDB read).

The report's figures are not rasterised (``no_pixels``: drawing them is the report tests'
job and costs most of this test's time); every other step runs in full.
"""

import contextlib
import io
import json
import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from drillctl.cli import app
from drillctl.spec import read_toml
from drillctl.store.db import RunDatabase

PAGE = Path(__file__).resolve().parent.parent / "docs" / "tutorial.md"
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)
FILE_LINE = re.compile(r"^# file: (\S+)$")


def blocks() -> list[tuple[str, str]]:
    """The page's fenced blocks, (language, text), in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(PAGE.read_text())]


def steps() -> list[tuple[str, object]]:
    """What the page has the reader do, in order: ("file", (name, text)), ("cli", argv),
    ("python", code), and what it shows them get: ("shown", text)."""
    out: list[tuple[str, object]] = []
    for lang, text in blocks():
        first = text.splitlines()[0] if text else ""
        if lang == "toml" and FILE_LINE.match(first):
            out.append(("file", (FILE_LINE.match(first).group(1), text)))
        elif lang == "sh":
            for line in text.replace("\\\n", " ").splitlines():
                line = line.split("  #")[0].strip()
                if line.startswith("drillctl "):
                    out.append(("cli", shlex.split(line)[1:]))
        elif lang == "python":
            out.append(("python", text))
        elif lang == "text":
            out.append(("shown", text))
    return out


def test_the_page_has_the_steps_it_promises():
    kinds = [k for k, _ in steps() if k != "shown"]
    commands = [argv[0] if argv[0] != "runs" else " ".join(argv[:2])
                for k, argv in steps() if k == "cli"]
    assert kinds.count("file") == 1 and kinds.count("python") == 2
    assert commands == ["validate", "simulate", "sweep", "report", "runs show", "tune",
                        "sweep", "runs show"]


def normalised(text: str) -> list[str]:
    """Lines without a table's rules and borders, runs of blanks made one."""
    return [" ".join(re.sub(r"[\u2500-\u257f]", " ", line).split()) for line in text.splitlines()]


def shown_lines_found(shown: str, output: str) -> None:
    """Every line the page shows, except elisions (``...``) and timings, is in the output."""
    got = set(normalised(output))
    for line in normalised(shown):
        if line and "..." not in line and not re.search(r"[0-9.]+ s( wall)?$", line):
            assert line in got, f"the page shows {line!r}; drillctl printed:\n{output}"


def run_page(tmp_path, monkeypatch) -> tuple[dict, dict[str, list], dict]:
    """Every step of the page in an empty directory: what each command returned (keyed by
    its first two words), the snippets' variables, the study file as TOML.  Each output the
    page shows is checked against what the steps before it printed."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DRILLCTL_DB", raising=False)  # the default, data/db under tmp_path
    runner = CliRunner()
    scope: dict = {}
    results: dict[str, list] = {}
    raw: dict = {}
    printed: list[str] = []  # since the last output the page shows
    for kind, what in steps():
        if kind == "file":
            name, text = what
            Path(name).write_text(text)
            raw = read_toml(Path(name))[0]
        elif kind == "python":
            buffer = io.StringIO()
            with contextlib.redirect_stdout(buffer):
                exec(compile(what, str(PAGE), "exec"), scope)  # noqa: S102 - the page's code
            printed.append(buffer.getvalue())
        elif kind == "shown":
            shown_lines_found(what, "\n".join(printed))
            printed = []
        else:
            res = runner.invoke(app, what)
            assert res.exit_code == 0, (what, res.output)
            results.setdefault(" ".join(what[:2]), []).append(res)
            printed.append(res.output)
    return scope, results, raw


def test_tutorial_runs_as_written(tmp_path, monkeypatch, no_pixels):
    scope, results, raw = run_page(tmp_path, monkeypatch)
    name, samples = raw["study"]["name"], raw["montecarlo"]["samples"]
    until_md_ft = float(raw["solver"]["until_md"].split()[0])
    db = RunDatabase(tmp_path / "data" / "db")

    # validate: the file is read, its design listed
    (validated,) = results["validate well.toml"]
    assert "well.toml is valid" in validated.stdout
    assert f"design: {samples} runs" in validated.stdout

    # simulate --json: the file's own well, drilled to until_md, its plan distance
    (simulated,) = results["simulate well.toml"]
    one = json.loads(simulated.stdout)
    assert one["status"] == "ok"
    assert abs(one["metrics"]["final_md_ft"] - until_md_ft) < 1e-6
    assert 0.0 < one["metrics"]["max_plan_distance_ft"] < 50.0

    # sweep: every design point stored, ok, drilled to until_md
    runs = db.read_runs(name)
    assert len(runs) == samples and (runs["status"] == "ok").all()
    assert (runs["final_md_ft"] - until_md_ft).abs().max() < 1e-6

    # report: the page and its companions exist
    for part in ("report.html", "summary.md", "metrics.csv"):
        assert (tmp_path / "reports" / name / part).is_file()

    # runs show: one row per run
    shown = results["runs show"]
    assert f"{name} ({samples} rows)" in shown[0].stdout
    assert f"{name}-tuned ({samples} rows)" in shown[1].stdout

    # pandas and DuckDB read the rows the sweep stored
    assert len(scope["runs"]) == samples and set(scope["runs"]["run_id"]) == set(runs["run_id"])
    assert scope["n_runs"] == samples
    assert scope["worst"]["max_plan_distance_ft"] == runs["max_plan_distance_ft"].max()

    # tune: a choice that differs from the start and meets the margins it prints
    (tuned_res,) = results["tune well.toml"]
    text = tuned_res.stdout
    required_ft = float(raw["tune"]["require"]["delay_margin"].split()[0])
    required_deg = float(raw["tune"]["require"]["phase_margin"].split()[0])
    delay = re.search(r"delay margin\W+>= ([0-9.]+) ft\W+([0-9.]+) ft", text)
    phase = re.search(r"phase margin\W+>= ([0-9.]+) deg\W+([0-9.]+) deg", text)
    objective = re.search(r"objective max\(max_plan_distance_ft\): ([0-9.]+) ft, the study's "
                          r"own values: ([0-9.]+) ft", text)
    assert delay and phase and objective, text
    assert float(delay.group(1)) == required_ft and float(delay.group(2)) >= required_ft
    assert float(phase.group(1)) == required_deg and float(phase.group(2)) >= required_deg
    tuned_ft, start_ft = float(objective.group(1)), float(objective.group(2))
    assert tuned_ft < start_ft
    assert start_ft == pytest.approx(runs["max_plan_distance_ft"].max(), rel=1e-5)  # 6 digits
    start, tuned = raw["controller"], read_toml(tmp_path / "tuned.toml")[0]
    assert tuned["study"]["name"] == f"{name}-tuned"
    assert tuned["controller"]["kpa"] != start["kpa"] and tuned["controller"]["kia"] != start["kia"]
    assert tuned["controller"]["kpi"] == tuned["controller"]["kpa"]  # the ties
    assert tuned["controller"]["kii"] == tuned["controller"]["kia"]

    # the tuned file swept: the worst well is the tuning's, its loops' margins the printed ones
    again = db.read_runs(f"{name}-tuned")
    assert len(again) == samples and (again["status"] == "ok").all()
    assert again["max_plan_distance_ft"].max() == pytest.approx(tuned_ft, rel=1e-5)
    least_ft = min(again["inc_run_delay_margin_ft"].min(), again["azi_run_delay_margin_ft"].min())
    least_deg = min(again["inc_run_phase_margin_deg"].min(),
                    again["azi_run_phase_margin_deg"].min())
    assert least_ft == pytest.approx(float(delay.group(2)), rel=1e-5) and least_ft >= required_ft
    assert least_deg == pytest.approx(float(phase.group(2)), rel=1e-5)
