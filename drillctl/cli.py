"""The ``drillctl`` command line: parse, call one library function, render, map errors.

Exit codes: 0 success, 1 failure (a run failed or diverged where that counts, a store
problem), 2 user error (bad file, key, unit or value).  Data goes to stdout, progress and
messages to stderr.

The commands' options and help texts are most of the module (typer declares them in the
signatures), each command body a few lines over one library call; tables and JSON are
rendered by :mod:`drillctl.terminal`.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .errors import DrillctlError, QuarantineWarning, SpecError, StoreError
from .terminal import print_json as _print_json
from .terminal import (
    render_as_run,
    render_demand,
    render_design_scan,
    render_domains,
    render_frame,
    render_margin_curve,
    render_records,
    render_resolved,
    render_stability,
    render_summary,
)


def _no_flag_metavars() -> None:
    """Help without ``--fresh <bool>``: a flag takes no value, so it shows no type.  (Recent
    typer versions print a ``<bool>`` type beside every flag, ``--help`` included.)"""
    from typer import core

    opt = getattr(core, "TyperOption", None)
    shown = getattr(opt, "display_type_rich", None)
    if shown is None or getattr(shown, "_drillctl", False):
        return

    def display_type_rich(self, ctx):
        return None if getattr(self, "is_flag", False) else shown(self, ctx)

    display_type_rich._drillctl = True
    opt.display_type_rich = display_type_rich


_no_flag_metavars()

app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode="markdown",  # help paragraphs reflowed; "[stability.servo]" kept
    help="Attitude control of directional drilling tools: simulate, sweep, analyse, report.",
    pretty_exceptions_enable=False,
)
runs_app = typer.Typer(no_args_is_help=True, help="Browse the run database.")
app.add_typer(runs_app, name="runs")
db_app = typer.Typer(no_args_is_help=True, help="Check and repair the run database.")
app.add_typer(db_app, name="db")


def _version(value: bool) -> None:
    if value:
        from . import __version__

        sys.stdout.write(f"drillctl {__version__}\n")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True,
                     help="Print the version and exit."),
    ] = None,
) -> None:
    """Attitude control of directional drilling tools: simulate, sweep, analyse, report."""

out = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 200)
err = Console(stderr=True, soft_wrap=True, width=None if sys.stderr.isatty() else 200)

SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", metavar="KEY=VALUE",
                 help="Override a key: section.key=VALUE (VALUE read as TOML); repeatable."),
]


def _fail(exc: DrillctlError) -> None:
    err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
    raise typer.Exit(exc.exit_code)


class _Guard:
    """Context manager turning DrillctlError into one message and an exit code; warnings
    of the library (a damaged file moved to quarantine) are printed as one line each."""

    def __enter__(self):
        self._warnings = warnings.catch_warnings(record=True)
        self._caught = self._warnings.__enter__()
        warnings.simplefilter("always", QuarantineWarning)
        return self

    def __exit__(self, typ, exc, tb):
        self._warnings.__exit__(None, None, None)
        for w in self._caught:
            err.print(f"[bold yellow]warning:[/] {escape(str(w.message))}", highlight=False)
        if exc is not None and isinstance(exc, DrillctlError):
            _fail(exc)
        return False


@app.command()
def simulate(
    file: Annotated[Path, typer.Argument(help="Scenario TOML file.")],
    set_: SetOpt = None,
    out_path: Annotated[
        Path | None, typer.Option("--out", metavar="FILE",
                                  help="Write the time series: FILE.parquet or FILE.csv "
                                       "(units in the column names).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Run one scenario and print its metrics."""
    with _Guard():
        from .export import timeseries_format
        from .run_status import OK
        from .scenario_result import run_scenario, write_timeseries
        from .spec import load_scenario, parse_set_options

        if out_path is not None:
            timeseries_format(out_path)  # a wrong suffix is refused before anything runs
        scen, raw, _src = load_scenario(file, parse_set_options(set_))
        if "sweep" in raw or "montecarlo" in raw:
            err.print(f"note: {file} has a design; simulate runs its base scenario "
                      "(`drillctl sweep` runs the design)", highlight=False)
        result = run_scenario(scen)
        if out_path is not None:
            write_timeseries(result, out_path)
    summary = result.summary()
    if as_json:
        _print_json(summary)
    else:
        render_summary(out, summary)
    if out_path is not None:
        err.print(f"time series written to {out_path}")
    raise typer.Exit(0 if summary["status"] == OK else 1)


@app.command()
def validate(
    file: Annotated[Path, typer.Argument(help="Scenario or study TOML file.")],
    set_: SetOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Parse and check a file; print the resolved scenario (and the design of a study)."""
    with _Guard():
        from .spec import parse_set_options
        from .study.plan import load_study, make_plan

        study = load_study(file, parse_set_options(set_))  # --set on a design key refused
        make_plan(study)  # the whole design must be valid (columns checked, not points)
        if _has_tune(file):
            from .tune import load_tuning

            load_tuning(file, parse_set_options(set_))  # [tune] too, at its box corners
    resolved = asdict(study.scenario)
    info = {"file": str(file), "scenario": resolved}
    if study.design is not None:
        info["design"] = {
            "points": len(study.design),
            "grid_points": study.design.n_grid,
            "samples": study.design.n_samples,
            "parameters": [asdict(p) for p in study.design.parameters],
            "head": study.design.head(5),
        }
    if as_json:
        _print_json(info)
        return
    from .question import question_from_raw
    from .resolved import describe, design_rows

    render_resolved(out, str(file), describe(study.scenario, study.raw))
    if study.design is not None:
        d = study.design
        params = ", ".join(f"{p.key} [{p.unit or '-'}]" for p in d.parameters)
        out.print(
            f"design: {len(d)} runs = {d.n_grid} grid points x {d.n_samples} samples; "
            f"parameters: {params}", markup=False, highlight=False
        )
        for row in design_rows(d, 5):
            out.print(f"  {row}", markup=False, highlight=False)
    for note in question_from_raw(study.raw, study.design).defaults_said():
        out.print(f"note: {note}", markup=False, highlight=False)


def _has_tune(file: Path) -> bool:
    from .spec import read_toml

    return "tune" in read_toml(file)[0]


DbOpt = Annotated[
    str | None,
    typer.Option("--db", metavar="DIR",
                 help="Run database directory (default: $DRILLCTL_DB or data/db)."),
]


class _ProgressView:
    """Progress on stderr: a live bar on a terminal, plain log lines otherwise."""

    def __init__(self, label: str, check=None):
        self.label = label
        self.check = check  # called first on every update (raises to stop the sweep)
        self.tty = err.is_terminal
        self.bar = None
        self.task = None
        self.last_log = 0.0
        self.last = None

    def __call__(self, p) -> None:
        import time

        if self.check is not None:
            self.check()
        self.last = p
        if self.tty:
            if self.bar is None:
                from rich.progress import (
                    BarColumn,
                    MofNCompleteColumn,
                    Progress,
                    TextColumn,
                    TimeElapsedColumn,
                    TimeRemainingColumn,
                )

                self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                                    MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                                    TimeElapsedColumn(), TimeRemainingColumn(), console=err)
                self.bar.start()
                self.task = self.bar.add_task(self.label, total=p.total, rate="")
            self.bar.update(self.task, completed=p.stored, total=p.total,
                            rate=f"{p.rate_per_s:.0f} runs/s")
            return
        now = time.monotonic()
        if p.done == 0 or p.done == p.to_run or now - self.last_log > 5.0:
            self.last_log = now
            eta = "" if p.done == 0 or p.done == p.to_run else f", eta {p.eta_s:.0f} s"
            err.print(f"{self.label}: {p.stored}/{p.total} runs stored ({p.already_stored} "
                      f"before this run), {p.rate_per_s:.0f} runs/s{eta}", highlight=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _refuse_stability_only(file: Path) -> None:
    """A file with a [stability] section and nothing to simulate over ([sweep] or
    [montecarlo]) is a stability analysis, not a study: point to `drillctl stability`."""
    from .spec import read_toml

    raw, source = read_toml(file)
    if "stability" in raw and not ({"sweep", "montecarlo"} & set(raw)):
        raise SpecError(f"a stability-only file (a [stability] section, no [sweep] or "
                        f"[montecarlo]): run `drillctl stability {file}` for its analysis; "
                        "sweep needs a [sweep] or [montecarlo] section",
                        file=source.name, key="stability",
                        line=next((i for i, t in enumerate(source.text.splitlines(), 1)
                                   if t.lstrip().startswith("[stability")), None))


@app.command()
def sweep(
    file: Annotated[Path, typer.Argument(help="Study TOML file.")],
    set_: SetOpt = None,
    db: DbOpt = None,
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", metavar="N",
                          help="Parallel workers: threads, processes with --backend loky, local "
                               "cluster processes with --backend dask (-1: one per core).")
    ] = -1,
    backend: Annotated[
        str, typer.Option(help="threads (default: local, kernels run without the GIL), "
                               "loky (local worker processes) or dask (a cluster).")
    ] = "threads",
    scheduler: Annotated[
        str | None, typer.Option(help="dask scheduler address, tcp://HOST:PORT.")
    ] = None,
    fresh: Annotated[bool, typer.Option("--fresh", help="Delete the study's runs first.")] = False,
    fail_fast: Annotated[
        bool, typer.Option("--fail-fast", help="Stop at the first failed or diverged run.")
    ] = False,
    batch_size: Annotated[int | None, typer.Option(help="Runs per batch.")] = None,
    wait: Annotated[
        float, typer.Option(help="Seconds to wait for another sweep holding the study lock.")
    ] = 0.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Run a study: plan the design, skip stored runs, run the rest into the database."""
    from .interrupt import CtrlC

    with _Guard(), CtrlC() as ctrl_c:
        study = view = database = None
        try:
            from .spec import parse_set_options
            from .study.plan import load_study
            from .study.runner import RunOptions, run_study

            _refuse_stability_only(file)
            study = load_study(file, parse_set_options(set_))
            database = _db_to_write(db)
            view = _ProgressView(study.study_id, check=ctrl_c.check)
            summary = run_study(
                study, database,
                RunOptions(jobs=jobs, backend=backend, scheduler=scheduler, fresh=fresh,
                           fail_fast=fail_fast, batch_size=batch_size, lock_wait_s=wait),
                progress=view,
            )
            ctrl_c.check()  # a SIGINT whose KeyboardInterrupt was lost on its way
            _print_summary(summary, as_json, _demand(database, study.study_id))
        except BaseException as exc:
            if not ctrl_c.caused(exc):
                raise
            ctrl_c.hold()
            _interrupted(study, database, view)
            raise typer.Exit(130) from None
        finally:
            if view is not None:
                view.close()
    raise typer.Exit(summary.exit_code)


def _demand(database, study_id: str):
    """The curvature demand of the study's runs without saturation (None: all clipped)."""
    from .analysis.runs import DEMAND_COLUMNS, curvature_demand

    return curvature_demand(database.read_runs(study_id, columns=list(DEMAND_COLUMNS)))


def _print_summary(summary, as_json: bool, demand=None) -> None:
    if as_json:
        _print_json({**summary.to_dict(),
                     "curvature_demand": None if demand is None else asdict(demand)})
        return
    for line in (summary.healed, summary.upgraded):
        if line:
            err.print(line, highlight=False)
    err.print(
        f"{summary.study_id}: {summary.planned} runs planned, {summary.skipped} already "
        f"stored, {summary.ran} run: {summary.ok} ok, {summary.diverged} diverged, "
        f"{summary.failed} failed; {summary.wall_s:.2f} s wall"
        + (" (stopped early: --fail-fast)" if summary.stopped_early else "")
        + f"; stored in {Path(summary.db_root).resolve()}",
        highlight=False,
    )
    if summary.failed or summary.diverged:
        err.print(f"(`drillctl runs show {summary.study_id} --where \"status != 'ok'\" "
                  "--columns run_id,status,message` lists them with their run ids)",
                  highlight=False)
    if demand is not None:
        render_demand(err, demand)


def _interrupted(study, database, view) -> None:
    """Ctrl-C: what the database holds of the study (a batch may be stored but not yet
    counted) and how to go on."""
    if view is not None:
        view.close()
    if study is None or database is None:
        err.print("interrupted before the sweep started; nothing was stored", highlight=False)
        return
    total = view.last.total if view is not None and view.last is not None else len(study)
    try:
        stored = len(database.done_run_ids(study.study_id))
    except DrillctlError:
        stored = view.last.stored if view is not None and view.last is not None else 0
    err.print(f"interrupted: {stored} of {total} runs stored; run the same command to resume",
              highlight=False)


@app.command()
def tune(
    file: Annotated[Path, typer.Argument(help="Study TOML file with a [tune] section.")],
    set_: SetOpt = None,
    db: DbOpt = None,
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", metavar="N",
                          help="Worker threads for the Monte Carlo runs (-1: one per core).")
    ] = -1,
    out_path: Annotated[
        Path | None, typer.Option("--out", metavar="TUNED.toml",
                                  help="Write the study with the chosen values (full "
                                       "precision), renamed NAME-tuned.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Choose [tune.params] that meet [tune.require] at every design point and minimise
    the [tune] objective over the design's runs; store the candidates in the database.

    Exit 1 when no values within the bounds meet the requirements (the closest is said)."""
    with _Guard():
        from .spec import parse_set_options
        from .store.db import RunDatabase, resolve_db_root
        from .study.options import check_options
        from .study.runner import RunOptions
        from .tune import load_tuning, run_tuning
        from .tune.record import store_tuning
        from .tune.tuned import tuned_text, write_tuned

        check_options(RunOptions(jobs=jobs))
        if out_path is not None and (out_path.suffix != ".toml"
                                     or out_path.resolve() == file.resolve()):
            raise SpecError("expected a new .toml file for the tuned study (not the study "
                            f"file itself), got {out_path}", key="--out")
        tuning = load_tuning(file, parse_set_options(set_))
        database = RunDatabase(resolve_db_root(db))
        result = run_tuning(tuning, jobs, progress=_TuneProgress(tuning.study.study_id))
        stored = store_tuning(database, result)
        info = result.to_dict()
        if result.feasible and out_path is not None:
            obj = info["objective"]
            write_tuned(out_path, tuned_text(
                tuning.study, result.params(result.search.chosen),
                f"Tuned by `drillctl tune {file}`: {obj['statistic']}({obj['metric']}) = "
                f"{obj['value']!r} {obj['unit']} over the design's runs (the study's own "
                f"values: {obj['baseline']!r}).\nThe tuned keys are marked '# tuned'."))
    if as_json:
        _print_json(info)
    else:
        from .terminal_tune import render_tuning
        from .tune.record import params_rows

        render_tuning(out, info, params_rows(result))
    err.print(f"candidates stored in {stored}", highlight=False)
    if result.feasible and out_path is not None:
        err.print(f"tuned study written to {out_path}", highlight=False)
    if not result.feasible:
        err.print(f"[bold red]error:[/] {escape(info['message'])}", highlight=False)
    raise typer.Exit(result.exit_code)


class _TuneProgress:
    """A tuning's progress on stderr: one line per phase, then every few seconds."""

    def __init__(self, label: str):
        import time

        self.label = label
        self.phase = None
        self.last = time.monotonic()

    def __call__(self, phase: str, evaluations: int, best: float | None) -> None:
        import time

        now = time.monotonic()
        if phase != self.phase or now - self.last > 5.0:
            self.phase, self.last = phase, now
            shown = "none feasible yet" if best is None else f"best {best:.6g}"
            err.print(f"{self.label}: {phase}, {evaluations} Monte Carlo evaluations, "
                      f"{shown}", highlight=False)


@runs_app.command("list")
def runs_list(
    db: DbOpt = None,
    fmt: Annotated[str, typer.Option("--format", metavar="FORMAT",
                                     help="table, csv or json.")] = "table",
) -> None:
    """List the studies in the database (from the study records and the footers of the runs
    parts: no row is read)."""
    with _Guard():
        from .store.status import LIST_COLUMNS, study_rows

        rows = study_rows(_existing_db(db))
        render_records(out, err, rows, LIST_COLUMNS, fmt, title="studies")


WHERE_HELP = ("condition in pandas query syntax over the runs' stored columns, e.g. "
              "\"status == 'ok' and rop_ft_per_hr > 100\" (comparisons, and/or/not, in "
              "[...], arithmetic, x.isna(); evaluated by the Parquet reader; a design key is "
              "stored in fixed units: tool.rop as rop_ft_per_hr); odd names in backquotes.")
FORMATS = ("table", "csv", "json")


@runs_app.command("show")
def runs_show(
    study: Annotated[str, typer.Argument(help="Study id (see `drillctl runs list`).")],
    db: DbOpt = None,
    where: Annotated[str | None, typer.Option(metavar="EXPR", help=WHERE_HELP)] = None,
    columns: Annotated[
        str | None, typer.Option(metavar="COLS", help="Comma-separated columns to show "
                                 "(default in a table: a narrow set; csv/json: all).")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", metavar="FORMAT",
                                     help="table, csv (units in the header) or json.")]
    = "table",
    sort: Annotated[str | None, typer.Option(
        metavar="COLUMN[:desc]", help="Order by a column (ascending, or :desc; ties in "
        "stored order, missing values last).")] = None,
    limit: Annotated[int | None, typer.Option(
        metavar="N", help="At most N rows (default: 50 in a table, all in csv/json; 0: all)."
    )] = None,
) -> None:
    """Show the runs of a study.

    A table shows the columns of the study's question (run id, design parameters,
    controller, status; the plan metrics on a plan study, settling times and final errors
    otherwise; the largest curvature demand when saturation is off); runs not ok are
    marked *. --columns picks others, --format csv or json exports every column,
    streamed (a million runs are never held at once).  --where, --columns, --sort and
    --limit are evaluated while the Parquet files are read: only the columns and rows they
    need are read."""
    with _Guard():
        if fmt not in FORMATS:
            raise SpecError(f"unknown format {fmt!r}; expected table, csv or json",
                            key="--format")
        if limit is not None and limit < 0:
            raise SpecError(f"expected a number of rows >= 0 (0: all); got {limit}",
                            key="--limit")
        cols = [c.strip() for c in columns.split(",")] if columns else None
        database = _existing_db(db)
        _require_study(database, study)
        rows = (50 if fmt == "table" else None) if limit is None else (limit or None)
        from .store.formats import NewerFormat

        def scan_of(cols):
            try:
                scan = database.scan_runs(study, where=where, sort=sort, limit=rows)
                if cols is None and fmt == "table":
                    cols = show_columns(database, study, scan.available)
                return scan.replace(columns=cols)
            except NewerFormat:
                raise
            except StoreError as exc:  # a bad --where, --columns or --sort: the user's input
                key = ("--where" if where and "where" in str(exc) else
                       "--sort" if sort and "sort" in str(exc) else "--columns")
                raise SpecError(str(exc), key=key) from None

        scan = scan_of(cols)
        if fmt != "table":
            _stream(scan, fmt)
            return
        df = scan.to_pandas()
        for _ in range(3):  # a compaction committed while it read: read again
            if not scan.vanished:
                break
            scan = scan_of(cols)
            df = scan.to_pandas()
        render_frame(out, err, df, fmt, title=study, total=scan.matched())


def _stream(scan, fmt: str) -> None:
    """Write a scan's rows to stdout as CSV or JSON as they are read; a part found damaged
    midway ends with a message and exit 1 (the rows written before it stand)."""
    from .export import write_csv, write_json
    from .store.scan import DamagedPart

    try:
        if fmt == "csv":
            write_csv(scan.tables(), scan.columns, scan.units, sys.stdout)
        else:
            write_json(scan.tables(), sys.stdout)
    except DamagedPart as exc:
        sys.stdout.flush()
        raise StoreError(f"{exc}; the output above is incomplete: run the command "
                         "again") from None
    if scan.vanished:
        sys.stdout.flush()
        raise StoreError("a runs part was deleted while it was read (`drillctl db compact` "
                         "committed meanwhile): the output above may lack its runs; run "
                         "the command again")


def show_columns(database, study: str, available: list[str]) -> list[str]:
    """The default columns of a `runs show` table: those of the study's own question
    (:meth:`drillctl.question.StudyQuestion.show_columns`: the design's columns, status,
    plan metrics on a plan study, settling and final errors on a step study); a record that
    cannot be read back gets the step study's."""
    from .question import StudyQuestion, stored_question

    q = stored_question(database.read_study(study)) or StudyQuestion(plan=False, model="lfm")
    return q.show_columns(available)


def _existing_db(db: str | None):
    """The run database of ``--db`` (or its default) to read: a directory that is not there
    or holds no database is a user error (exit 2) naming what was expected, never an empty
    database."""
    from .store.db import RunDatabase, database_problem, resolve_db_root

    root = resolve_db_root(db)
    problem = database_problem(root)
    if problem:
        raise SpecError(problem, key="--db")
    return RunDatabase(root)


def _db_to_write(db: str | None):
    """The run database of ``--db`` (or its default) for a command that computes (sweep,
    reproduce): created on the first write when missing; a file, or a directory holding
    other things, is a user error (exit 2)."""
    from .store.db import RunDatabase, database_problem, resolve_db_root

    root = resolve_db_root(db)
    problem = database_problem(root, creating=True)
    if problem:
        raise SpecError(problem, key="--db")
    return RunDatabase(root)


@db_app.command("check")
def db_check(
    db: DbOpt = None,
    repair: Annotated[bool, typer.Option("--repair", help="Quarantine unreadable, old-layout and "
                                         "unplanned parts, delete "
                                         "leftover temporary files and orphan parts.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the findings as JSON.")] = False,
) -> None:
    """Verify every file of the database against the studies' plans (unreadable files,
    orphan time series, leftover temporary files, duplicate run ids, missing runs, files of
    an older or newer format version) and count the format versions found; exit 1 when
    something is wrong or older."""
    with _Guard():
        from .store.check import check_database
        from .study.stored import stored_run_ids

        rep = check_database(_existing_db(db), repair=repair, planner=stored_run_ids)
    if as_json:
        _print_json({"ok": rep.ok, "summary": rep.summary(), "counts": rep.counts(),
                     "format_versions": {str(v): n for v, n in sorted(rep.versions.items())},
                     "findings": [{"kind": f.kind, "study_id": f.study_id, "detail": f.detail,
                                   "path": None if f.path is None else str(f.path),
                                   "repaired": f.repaired} for f in rep.findings]})
    else:
        for f in rep.findings:
            out.print(str(f), markup=False, highlight=False)
        out.print(rep.summary(), markup=False, highlight=False)
        kinds = {f.kind for f in rep.problems}
        if kinds - {"older-format", "newer-format", "missing"} and not repair:
            err.print("(`drillctl db check --repair` fixes what needs no simulation)",
                      highlight=False)
        if "older-format" in kinds:
            err.print("(`drillctl db upgrade` rewrites the files of an older format version)",
                      highlight=False)
    raise typer.Exit(0 if rep.ok else 1)


@db_app.command("upgrade")
def db_upgrade(
    study: Annotated[str | None, typer.Argument(
        help="Study id (default: every study of the database).")] = None,
    db: DbOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print what was done as JSON.")]
    = False,
) -> None:
    """Rewrite files of an older format version in this drillctl's, without simulating.

    Each file is replaced atomically; readers see every file whole, in its old or its new
    version, and read both the same way.  Interrupted, the next `db upgrade` (or sweep of
    the study) finishes it.  Exit 1 when something is left (a study being written, runs
    parts in the layout before format version 1)."""
    with _Guard():
        from .store.upgrade import upgrade_database

        database = _existing_db(db)
        if study is not None:
            _require_study(database, study)
        done = upgrade_database(database, None if study is None else [study])
    if as_json:
        _print_json([{"study_id": u.study_id, "done": u.done, "summary": u.summary(),
                      "rewritten": [{"path": str(p), "from_version": v}
                                    for p, v in u.rewritten]} for u in done])
    else:
        for u in done:
            out.print(u.summary(), markup=False, highlight=False)
    raise typer.Exit(0 if all(u.done for u in done) else 1)


@db_app.command("compact")
def db_compact(
    study: Annotated[str | None, typer.Argument(
        help="Study id (default: every study of the database).")] = None,
    db: DbOpt = None,
    file_rows: Annotated[int, typer.Option(
        "--file-rows", metavar="N", help="Most runs per compacted file (in row groups of "
        "65,536 runs).")] = 1_048_576,
    as_json: Annotated[bool, typer.Option("--json", help="Print what was done as JSON.")]
    = False,
) -> None:
    """Rewrite a study's runs parts (and their time series) into a few large files.

    A sweep writes one part per batch; compacting rewrites the parts smaller than
    --file-rows runs, in order, into files of whole row groups, with the same rows.  Each
    file is committed atomically and replaces its parts at once: readers see the rows
    before and after, never half; killed, nothing is lost and the next write of the study
    (or `db check --repair`) removes the leftovers.  Exit 1 when something is left (a
    study being written, a damaged part)."""
    with _Guard():
        from .store.compact import compact_database

        if file_rows < 1:
            raise SpecError(f"expected a number of runs per file >= 1; got {file_rows}",
                            key="--file-rows")
        database = _existing_db(db)
        if study is not None:
            _require_study(database, study)
        done = compact_database(database, None if study is None else [study],
                                file_rows=file_rows)
    if as_json:
        _print_json([{"study_id": c.study_id, "done": c.done, "summary": c.summary(),
                      "parts_before": c.parts_before, "parts_after": c.parts_after,
                      "seconds": c.seconds,
                      "files": [{"path": str(f.path), "rows": f.rows,
                                 "row_groups": f.row_groups, "replaced": list(f.replaced),
                                 "timeseries": None if f.timeseries is None
                                 else str(f.timeseries)} for f in c.files]}
                     for c in done])
    else:
        for c in done:
            out.print(c.summary(), markup=False, highlight=False)
    raise typer.Exit(0 if all(c.done for c in done) else 1)


def _require_study(database, study: str) -> None:
    """An unknown study id is a user error (exit 2), named with the known ones."""
    try:
        database.require_study(study)
    except StoreError as exc:
        raise SpecError(str(exc), key="STUDY") from None


@app.command()
def report(
    study: Annotated[str, typer.Argument(help="Study id (see `drillctl runs list`).")],
    db: DbOpt = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default reports/STUDY).")
    ] = None,
) -> None:
    """Build the HTML + Markdown + CSV report of a stored study (from the database alone),
    with its tuning when `drillctl tune` stored one (a tuning alone: its own report)."""
    with _Guard():
        from .report import build_report
        from .store.tunings import has_tuning

        database = _existing_db(db)
        if not has_tuning(database.root, study):
            _require_study(database, study)
        paths = build_report(database, study, out_dir or Path("reports") / study)
    err.print(f"report: {paths.html}  ({paths.n_figures} figures; also {paths.markdown}, "
              f"{paths.csv})", highlight=False)
    out.print(str(paths.html), highlight=False)


@app.command()
def stability(
    file: Annotated[Path, typer.Argument(help="Scenario or study TOML file.")],
    set_: SetOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Stability of a study: the loops as they run, the worst over its design, eigenvalues,
    Kharitonov/Routh.

    The exact delay/phase/gain margins of both attitude loops as they run (surveys sampled
    and held, position guidance, Smith predictor; frozen along the ROP schedule and the
    inclinations of the run) for the file's controller and the other kind; the worst over
    every design point of [sweep] / [montecarlo] and what the analysis does not cover; eq
    (71) eigenvalues; the paper's continuous loops; Kharitonov/Routh for the servo loops
    over the file's [stability.servo] intervals."""
    with _Guard():
        from .spec import parse_set_options
        from .stability.analysis import analyse
        from .stability.attitude import delay_margin_vs_inclination
        from .stability.design_scan import as_run, method_words, scan_design
        from .study.plan import load_study

        study = load_study(file, parse_set_options(set_))
        rep = analyse(study.scenario, study.stability.servo_intervals,
                      include_drop_rate=study.stability.include_drop_rate)
        running = () if study.scenario.model == "openloop" else as_run(
            study.scenario, study.stability.include_drop_rate)
        scan = scan_design(study)
        curve = delay_margin_vs_inclination(
            study.scenario, [math.radians(d) for d in MARGIN_CURVE_INC_DEG])
        from .stability.depth import domain_margins

        feet = domain_margins(study.scenario, study.stability.include_drop_rate)
    if as_json:
        _print_json({**rep.to_dict(), "as_run": [r.to_dict() for r in running],
                     "design": scan.to_dict(),
                     "delay_margin_vs_inclination": curve.to_dict(),
                     "margins_by_domain": feet})
        return
    render_stability(out, rep, lambda: render_as_run(out, running, method_words))
    render_design_scan(out, scan, method_words)
    render_margin_curve(out, curve, study.scenario.tool.rop_ft_per_min)
    render_domains(out, feet)


#: Inclinations of the delay-margin curve printed by `drillctl stability` [deg].
MARGIN_CURVE_INC_DEG = (5, 10, 15, 20, 30, 45, 60, 90, 120, 150)


@app.command()
def reproduce(
    db: DbOpt = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default reports/reproduction).")
    ] = None,
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", metavar="N",
                          help="Parallel worker threads (-1: one per core).")
    ] = -1,
) -> None:
    """Run the paper's studies and build the paper reproduction report.

    Sweeps the shipped studies paper-*.toml (package data) into the database and stores the
    analytic checks beside them, then reports the paper's claims C1-C6 from the database:
    what drillctl measured, whether each holds."""
    with _Guard():
        from .report.reproduction import build_reproduction_report
        from .reproduce import run_reproduction
        from .store.status import completeness

        def said(name: str, summary) -> None:
            for line in (summary.healed, summary.upgraded):
                if line:
                    err.print(line, highlight=False)
            done = completeness(database, summary.study_id)  # every stored run, not the new
            err.print(f"{name}: {summary.planned} runs ({summary.skipped} already stored, "
                      f"{summary.ran} run now): {done.by_status.get('ok', 0)} ok, "
                      f"{done.by_status.get('diverged', 0)} diverged, "
                      f"{done.by_status.get('failed', 0)} failed", highlight=False)

        database = _db_to_write(db)  # it sweeps: creates the database like `sweep`
        run_reproduction(database, jobs, said)
        paths = build_reproduction_report(out_dir or Path("reports") / "reproduction", database)
    t = Table(title="paper claims: what holds, under which reading")
    for c in ("claim", "physical units", "per-a reading"):
        t.add_column(c)
    for v in paths.verdicts:
        t.add_row(v["claim"], v["physical units"], v["per-a reading"])
    out.print(t)
    err.print(f"reproduction report ({paths.n_figures} figures; also {paths.markdown}):",
              highlight=False)
    out.print(str(paths.html), highlight=False)


@app.command("plan")
def plan_command(
    file: Annotated[Path, typer.Argument(help="TOML file with a [plan] section.")],
    step: Annotated[str, typer.Option("--step", help="Resampling step, e.g. \"100 ft\", "
                                      "\"30 m\".")] = "100 ft",
    as_json: Annotated[bool, typer.Option("--json", help="Print {\"stations\": [...]}.")] = False,
) -> None:
    """List a well plan resampled every step (minimum curvature between its stations).

    With [survey.error_model] every listed depth is a survey station of the ISCWSA error
    model: each gains its 1-sigma north, east and TVD uncertainty (--json: also the
    covariance, the ellipsoid's semi-axes and the borehole-frame sigmas)."""
    with _Guard():
        from .spec import load_plan_and_error_model
        from .wellpath.plan import RESAMPLE_COLUMNS, step_option_ft
        from .wellpath.uncertainty.columns import SIGMA_COLUMNS, plan_listing

        step_ft = step_option_ft(step)
        plan, em = load_plan_and_error_model(file)
        cols = plan_listing(plan, step_ft, em)
    rows = [{c: v[k].tolist() for c, v in cols.items()} for k in range(cols["md_ft"].size)]
    if as_json:
        _print_json({"stations": rows})
        return
    shown = list(RESAMPLE_COLUMNS) + ([] if em is None else list(SIGMA_COLUMNS[:3]))
    t = Table(title=f"{file}: plan every {step}"
              + ("" if em is None else f", 1-sigma uncertainty of {em.model}"))
    for c in shown:
        t.add_column(c, justify="right")
    for r in rows:
        t.add_row(*(f"{r[c]:.4f}" if c.endswith("deg") else f"{r[c]:.2f}" for c in shown))
    out.print(t)


def main() -> None:  # pragma: no cover - console entry
    try:
        app()
    except SpecError as exc:
        _fail(exc)
