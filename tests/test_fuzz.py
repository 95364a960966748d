"""Fuzzing the input: every shipped study file mutated (keys deleted, types swapped, strange
numbers, unicode, truncation) must be accepted (exit 0) or refused with one message (exit 2)
within seconds, never a traceback; every accepted file must simulate without one.  Also the
sweep options that make no sense.

Hypothesis runs a fixed, derandomized profile (the same examples on every machine, no
example database written), small enough for ``make test``; each CLI call is bounded by an
alarm so that a hang is a failure with the input that caused it, not a stuck suite.
"""

from __future__ import annotations

import json
import math
import os
import signal
import tomllib
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from drillctl.cli import app

STUDIES = sorted((Path(__file__).resolve().parent.parent / "studies").glob("*.toml"))
#: Seconds one validate or simulate call of a mutated file may take (the largest shipped
#: study validates in ~0.3 s here; a hang or a runaway design is what this catches).
CALL_LIMIT_S = 10
#: Examples per shipped study file (11 files: ~90 validate and up to ~90 simulate calls of
#: 0.01-0.3 s each, about 15-25 s in all on this machine).  ``DRILLCTL_FUZZ_EXAMPLES=N``
#: runs N random (not derandomized) examples per file instead: a longer hunt, by hand.
EXAMPLES_PER_FILE = int(os.environ.get("DRILLCTL_FUZZ_EXAMPLES", "8"))
#: Simulation settings of the "accepted files simulate" check: a few RK4 steps, not the
#: study's duration.
TINY = ['solver.duration="2 min"', 'solver.step="0.05 min"', 'solver.record_every="0.5 min"']

settings.register_profile(
    "drillctl-fuzz", derandomize="DRILLCTL_FUZZ_EXAMPLES" not in os.environ, database=None,
    deadline=None, print_blob=False, max_examples=EXAMPLES_PER_FILE,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.function_scoped_fixture])
FUZZ = settings.get_profile("drillctl-fuzz")


class CallTooLong(Exception):
    pass


@contextmanager
def time_limit(seconds: float):
    def on_alarm(signum, frame):
        raise CallTooLong(f"took longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def invoke(*args: str):
    with time_limit(CALL_LIMIT_S):
        return CliRunner().invoke(app, list(args))


def assert_clean(result, allowed: tuple[int, ...], what: str) -> None:
    """Exit code in ``allowed``, no exception other than the CLI's exit, no traceback."""
    exc = result.exception
    assert exc is None or isinstance(exc, SystemExit), (
        f"{what}: {type(exc).__name__}: {exc}\n{result.output[-2000:]}")
    assert result.exit_code in allowed, f"{what}: exit {result.exit_code}\n{result.output}"
    assert "Traceback" not in result.output, f"{what}:\n{result.output}"
    if result.exit_code == 2:
        assert "error:" in result.stderr and len(result.stderr.strip().splitlines()) <= 3


# ----------------------------------------------------------------------------- TOML writing


def _toml_key(k: str) -> str:
    return json.dumps(k, ensure_ascii=False)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v))  # dates and times: as text


def to_toml(doc: dict) -> str:
    """TOML text of ``doc``: top-level tables as [sections], deeper tables inline."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_toml_key(k)}]")
            lines += [f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- mutations


def paths_of(node, prefix=()) -> list[tuple]:
    """Every path (tuple of keys and list indices) to a value under ``node``."""
    out = []
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for k, v in items:
        out.append((*prefix, k))
        out += paths_of(v, (*prefix, k))
    return out


def _parent(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    return node


NUMBERS = st.one_of(
    st.sampled_from([0, -1, 1, 2, 7, 0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 5e-324,
                     math.nan, math.inf, -math.inf, 2 ** 31, 0.1, 1e15]),
    st.integers(-200, 200),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
)
UNITS = st.sampled_from(["min", "s", "ms", "ft/hr", "m/min", "deg", "rad", "deg/100ft",
                         "/min", "1/s", "ft", "m", "parsec", "", "°", "µs", "ft/hr/hr",
                         "delta_degC", "dimensionless", "deg/30m"])
QUANTITIES = st.builds(lambda n, u: f"{n} {u}".strip(), NUMBERS, UNITS)
WEIRD_TEXT = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["", " ", "pi", "qbpi", "hfm", "lfm", "openloop", "none", "NaN min",
                     "ñame", "名前", "\u202e", "drop_rate", "choice", "sobol", "lhs", "all"]),
)
LEAVES = st.one_of(NUMBERS, QUANTITIES, WEIRD_TEXT, st.booleans())
VALUES = st.one_of(
    LEAVES,
    st.lists(LEAVES, max_size=4),
    st.dictionaries(st.sampled_from(["a", "dist", "low", "high", "mean", "std", "start",
                                     "stop", "num", "step", "values", "every", "t", "rop"]),
                    LEAVES, max_size=3),
)


@st.composite
def mutated_text(draw, path: Path) -> str:
    """The text of a shipped file, mutated."""
    text = path.read_text(encoding="utf-8")
    how = draw(st.sampled_from(["tree", "tree", "tree", "truncate", "insert"]))
    if how == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if how == "insert":
        at = draw(st.integers(0, len(text)))
        return text[:at] + draw(st.text(min_size=1, max_size=8)) + text[at:]
    doc = tomllib.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(doc)
        if not paths:
            break
        path_ = draw(st.sampled_from(paths))
        parent = _parent(doc, path_)
        if draw(st.booleans()) and isinstance(parent, dict):
            del parent[path_[-1]]
        else:
            parent[path_[-1]] = draw(VALUES)
    return to_toml(doc)


@pytest.mark.parametrize("study", STUDIES, ids=[p.stem for p in STUDIES])
def test_mutated_study_files_validate_or_fail_cleanly(study, tmp_path):
    @FUZZ
    @given(text=mutated_text(study))
    def check(text):
        f = tmp_path / study.name
        f.write_text(text, encoding="utf-8")
        result = invoke("validate", str(f))
        assert_clean(result, (0, 2), f"validate of mutated {study.name}:\n{text}")
        if result.exit_code == 0:
            args = ["simulate", str(f)]
            for s in TINY:
                args += ["--set", s]
            if 'model = "hfm"' in text:
                args += ["--set", 'solver.servo_step="1 ms"']
            sim = invoke(*args)
            assert_clean(sim, (0, 1, 2), f"simulate of accepted mutated {study.name}:\n{text}")

    check()


# Cases found by hand (and by the fuzzing above), kept as a fixed corpus.
CORPUS = [
    ("formation-montecarlo", 'dist = "uniform"', "dist = { a = 1 }", "unknown distribution"),
    ("formation-montecarlo", 'method = "lhs"', "method = { a = 1 }", "unknown method"),
    ("formation-montecarlo", "samples = 200", 'samples = "many"', "montecarlo.samples"),
    ("formation-montecarlo", "samples = 200", "samples = -1", "positive integer"),
]


def _corpus_file(tmp_path: Path, stem: str, old: str, new: str) -> Path:
    text = (STUDIES[0].parent / f"{stem}.toml").read_text(encoding="utf-8")
    assert old in text, f"{old!r} not in {stem}.toml"
    f = tmp_path / f"{stem}.toml"
    f.write_text(text.replace(old, new, 1), encoding="utf-8")
    return f


@pytest.mark.parametrize(("stem", "old", "new", "expected"), CORPUS,
                         ids=["dist-table", "method-table", "samples-text", "samples-negative"])
def test_corpus_is_refused_with_a_message(tmp_path, stem, old, new, expected):
    result = invoke("validate", str(_corpus_file(tmp_path, stem, old, new)))
    assert_clean(result, (2,), "corpus")
    assert expected in result.stderr


@pytest.mark.parametrize("new", ["samples = 1000000000000"], ids=["samples-1e12"])
def test_huge_designs_are_refused(tmp_path, new):
    f = _corpus_file(tmp_path, "formation-montecarlo", "samples = 200", new)
    result = invoke("validate", str(f))
    assert_clean(result, (2,), "huge design")


# ----------------------------------------------------------------------------- CLI options

BAD_OPTIONS = [
    (["--jobs", "0"], "--jobs"),
    (["--jobs", "-5"], "--jobs"),
    (["--batch-size", "-3"], "--batch-size"),
    (["--batch-size", "0"], "--batch-size"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--backend dask"),
    (["--backend", "dask", "--scheduler", "notaurl"], "tcp://HOST:PORT"),
    (["--backend", "mpi"], "unknown backend"),
    (["--wait", "-1"], "--wait"),
]


@pytest.mark.parametrize(("args", "expected"), BAD_OPTIONS,
                         ids=["jobs-0", "jobs-neg", "batch-neg", "batch-0", "scheduler-no-dask",
                              "scheduler-not-url", "backend", "wait-neg"])
def test_bad_sweep_options_exit_2_and_write_nothing(tmp_path, args, expected):
    db = tmp_path / "db"
    result = invoke("sweep", str(STUDIES[0].parent / "paper-table3-lfm.toml"), "--db", str(db),
                    *args)
    assert_clean(result, (2,), f"sweep {args}")
    assert expected in result.stderr
    assert not db.exists()


def test_jobs_minus_one_means_all_cores(tmp_path, monkeypatch):
    """``--jobs -1`` (the default) is one worker per core of the machine, N is N (at most 4
    per core): the number the sweep hands to the backend, on a machine made to have 3
    cores (neither 1 nor the 2 of the test machine, nor a --jobs given)."""
    from tiny import tiny_scenario

    import drillctl.study.runner as runner
    from drillctl.study.backends import n_workers

    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert [n_workers(j) for j in (-1, 1, 2, 12, 13)] == [3, 1, 2, 12, 12]
    seen = []
    execute = runner.execute

    def spy(ctx, batches, n_jobs, *rest):
        seen.append(n_jobs)
        return execute(ctx, batches, n_jobs, *rest)

    monkeypatch.setattr(runner, "execute", spy)
    study = tmp_path / "cores.toml"
    study.write_text(tiny_scenario("cores", 1) + '[sweep]\ncontroller.kind = ["pi", "qbpi"]\n')
    for k, (args, workers) in enumerate([([], 3), (["--jobs", "-1"], 3), (["-j", "2"], 2)]):
        seen.clear()
        result = invoke("sweep", str(study), "--db", str(tmp_path / f"db{k}"), *args)
        assert_clean(result, (0,), f"sweep {args}")
        assert seen == [workers], args


def test_unreachable_dask_scheduler_is_a_message_not_a_traceback(tmp_path):
    pytest.importorskip("dask.distributed")
    result = invoke("sweep", str(STUDIES[0].parent / "paper-table3-lfm.toml"), "--db",
                    str(tmp_path / "db"), "--backend", "dask", "--scheduler",
                    "tcp://127.0.0.1:1")
    assert_clean(result, (1,), "unreachable scheduler")
    assert "cannot reach the dask scheduler at tcp://127.0.0.1:1" in result.stderr
