"""``drillctl tune``: a known answer, exact reproduction by the tuned file, infeasible
bounds and every bad input of ``[tune]``.

The known answer: per-a gains make both attitude loops ``L(s) = (k_p s + k_i) / s^2`` in
1/min with the delay ``d_t / V_rop`` (eq 72, gain scale ``1 / (a 1 min)``), so their delay
margin in feet is ``V_rop atan2(k_p w_c, k_i) / w_c`` with ``w_c^2 = (k_p^2 + sqrt(k_p^4 +
4 k_i^2)) / 2``, smallest at the lowest ROP.  More gain tracks better (the mean azimuth IAE
falls with ``k_p``) and leaves less margin, so the optimum lies on the boundary where that
margin equals the requirement: the test solves for it with ``brentq`` on the formula above
(independent of the margins kernel) and scans a dense grid of gains for the best feasible
objective.  Runs are short (200 min at 0.1 min, 3 ROPs): the tests exercise the search, the
envelope and the store, the file well within its share of the suite's time.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq, minimize_scalar
from typer.testing import CliRunner

from drillctl.analysis.statistics import parse_statistic
from drillctl.cli import app
from drillctl.schema import TUNING
from drillctl.store.db import RunDatabase
from drillctl.store.tunings import read_tuning
from drillctl.study.plan import load_study, make_plan
from drillctl.tune import load_tuning, run_tuning
from drillctl.tune.objective import MonteCarlo, design_statistic

CASE = """\
[study]
name = "known-answer"
seed = 5

[solver]
duration = "200 min"
step = "0.1 min"
record_every = "1 min"

[tool]
kdls = "8 deg/100ft"
rop = "200 ft/hr"
sensor_offset = "15 ft"

[initial]
inc = "15 deg"
azi = "15 deg"

[target]
inc_offset = "0.015 rad"
azi_offset = "0.015 rad"

[controller]
kind = "qbpi"
gain_basis = "per-a"
kpi = 0.05
kii = "0.0005 /min"
kpa = 0.05
kia = "0.0005 /min"

[sweep]
tool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]

[tune]
objective = { metric = "azi_iae_rad_min", statistic = "mean" }
budget = 24
tradeoff = 0
[tune.params]
controller.kpa = { low = 0.005, high = 0.5, scale = "log" }
controller.kpi = { tie = "controller.kpa" }
[tune.require]
delay_margin = "40 ft"
"""
REQUIRED_FT, V_LOW_FT_PER_MIN, KI_PER_MIN = 40.0, 100.0 / 60.0, 0.0005


def delay_margin_ft(kp: float, ki: float = KI_PER_MIN, v: float = V_LOW_FT_PER_MIN) -> float:
    """tau* V of (k_p s + k_i) / s^2 [1/min] (module docstring)."""
    w = math.sqrt((kp**2 + math.sqrt(kp**4 + 4 * ki**2)) / 2)
    return v * math.atan2(kp * w, ki) / w


def most_margin_gain() -> float:
    """The k_p of the largest delay margin within the bounds (the formula's maximum)."""
    res = minimize_scalar(lambda lk: -delay_margin_ft(math.exp(lk)), method="bounded",
                          bounds=(math.log(0.005), math.log(0.5)), options={"xatol": 1e-12})
    return math.exp(res.x)


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def known(tmp_path_factory):
    path = tmp_path_factory.mktemp("known") / "known.toml"
    path.write_text(CASE)
    tuning = load_tuning(path)
    return tuning, run_tuning(tuning, jobs=2)


def test_known_answer_on_the_closed_form_boundary(known):
    tuning, result = known
    assert result.feasible
    kpa = result.search.chosen.x[0]
    # the margin rises with k_p from an integral-dominated loop, then falls: the feasible
    # gains are an interval, its upper end the optimum
    boundary = brentq(lambda k: delay_margin_ft(k) - REQUIRED_FT, most_margin_gain(), 0.5,
                      xtol=1e-14)
    margins = result.margins(result.search.chosen)
    # never below the requirement; on it to within the boundary search's resolution
    # (16**-4 of a segment of the box) and the closed form's exactness (1e-9)
    assert margins["delay_margin_ft"] >= REQUIRED_FT
    assert kpa == pytest.approx(boundary, rel=1e-3)
    assert delay_margin_ft(kpa) == pytest.approx(margins["delay_margin_ft"], rel=1e-9)
    assert margins["binding"] == "delay_margin"
    assert margins["worst_point"]["tool.rop"] == "100.0 ft/hr"
    assert result.params(result.search.chosen)["controller.kpi"] == kpa  # the tie


def test_known_answer_no_worse_than_a_dense_grid(known):
    tuning, result = known
    grid = np.geomspace(0.005, 0.5, 120)
    feasible = grid[[delay_margin_ft(k) >= REQUIRED_FT for k in grid]]
    with MonteCarlo(tuning.study, tuning.problem, jobs=2) as mc:
        values = [e.objective for e in mc.evaluate([(k,) for k in feasible])]
    assert int(np.argmin(values)) == len(feasible) - 1  # the optimum is on the boundary
    assert result.search.chosen.evaluation.objective <= min(values)
    assert result.search.evaluations <= tuning.problem.budget


def test_reproducible_whatever_the_jobs(known):
    tuning, result = known
    again = run_tuning(tuning, jobs=1)
    assert [(c.phase, c.x) for c in again.search.candidates] == \
        [(c.phase, c.x) for c in result.search.candidates]
    assert again.to_dict()["objective"] == result.to_dict()["objective"]


def test_candidates_stored_as_a_dataset(known, tmp_path):
    from drillctl.tune.record import store_tuning

    _, result = known
    path = store_tuning(RunDatabase(tmp_path), result)
    df, record = read_tuning(tmp_path, "known-answer")
    assert list(df.columns) == [c.name for c in TUNING]
    assert list(pd.read_parquet(tmp_path / "tunings").columns.drop("study_id")) == \
        [c.name for c in TUNING]
    assert len(df) == len(result.search.candidates) and path.is_file()
    chosen = df[df["candidate"] == result.search.chosen.number].iloc[0]
    assert chosen["kpa"] == chosen["kpi"] == result.search.chosen.x[0]
    assert chosen["feasible"] and chosen["objective"] == record["result"]["objective"]["value"]
    assert df.attrs["units"]["objective"] == "rad*min"
    assert set(df["phase"]) >= {"start", "map", "global", "refine", "slice"} - {"slice"}
    assert df.loc[df["phase"] == "map", "objective"].isna().all()


MC_CASE = CASE.replace("""[sweep]
tool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]""", """[montecarlo]
samples = 8
method = "random"
[montecarlo.params]
tool.rop = { dist = "uniform", low = "100 ft/hr", high = "250 ft/hr" }
disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.3 deg/100ft" }""")


def test_tuned_file_reproduces_the_objective_exactly(tmp_path):
    text = MC_CASE.replace('statistic = "mean"', 'statistic = "p90"').replace(
        "budget = 24\ntradeoff = 0", "budget = 14\ntradeoff = 2").replace(
        'controller.kpi = { tie = "controller.kpa" }',
        'controller.kpi = { tie = "controller.kpa" }\n'
        'controller.kia = { low = "0.0001 /hr", high = "0.1 /hr", scale = "log" }')
    study, tuned, db = tmp_path / "mc.toml", tmp_path / "tuned.toml", tmp_path / "db"
    study.write_text(text)
    res = invoke("tune", study, "--db", db, "--out", tuned, "--json", "--jobs", "2")
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["feasible"] and info["params"]["controller.kia"].endswith(" /hr")
    assert len(info["tradeoff"]) == 2
    res = invoke("sweep", tuned, "--db", db, "--jobs", "2")
    assert res.exit_code == 0, res.output
    runs = RunDatabase(db).read_runs("known-answer-tuned")
    value = design_statistic(runs["point_index"], runs["azi_iae_rad_min"],
                             parse_statistic("p90"))
    assert value == info["objective"]["value"]  # bit for bit
    least = min(runs["inc_delay_margin_ft"].min(), runs["azi_delay_margin_ft"].min())
    assert least == info["margins"]["delay_margin_ft"] >= REQUIRED_FT


def test_infeasible_bounds_exit_1_with_the_closest(tmp_path):
    p, out, db = tmp_path / "hard.toml", tmp_path / "t.toml", tmp_path / "db"
    p.write_text(CASE.replace('delay_margin = "40 ft"', 'delay_margin = "5000 ft"'))
    res = invoke("tune", p, "--db", db, "--out", out, "--json")
    assert res.exit_code == 1, res.output
    info = json.loads(res.stdout)
    best = delay_margin_ft(most_margin_gain())  # the most margin within the bounds
    assert not info["feasible"] and info["objective"]["value"] is None
    assert info["margins"]["delay_margin_ft"] == pytest.approx(best, rel=1e-6)
    assert "delay margin >= 5000 ft" in res.stderr and f"{best:.4g} ft" in res.stderr
    assert "tool.rop = 100.0 ft/hr" in res.stderr and "controller.kpa = " in res.stderr
    assert not out.exists() and (db / "tunings").is_dir()


BAD = [
    ("unknown-key", 'controller.kpa = { low', 'controller.kpq = { low',
     "tune.params.controller.kpq", "'controller.kpq' cannot be tuned; did you mean"),
    ("design-key", 'tool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]',
     'tool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]\ncontroller.kpa = [0.05, 0.06]',
     "tune.params.controller.kpa", "varied by the study's design"),
    ("low-high", "low = 0.005, high = 0.5", "low = 0.5, high = 0.005",
     "tune.params.controller.kpa", "expected low < high"),
    ("log-nonpositive", "low = 0.005, high = 0.5", "low = 0.0, high = 0.5",
     "tune.params.controller.kpa", "a log scale needs bounds > 0"),
    ("wrong-dimension", 'controller.kpi = { tie = "controller.kpa" }',
     'controller.kpi = { tie = "controller.kpa" }\n'
     'controller.kia = { low = "1 ft", high = "2 ft" }',
     "tune.params.controller.kia", "has dimension [length]"),
    ("unknown-metric", 'metric = "azi_iae_rad_min"', 'metric = "azi_iae"',
     "tune.objective", "unknown metric 'azi_iae'"),
    ("unknown-statistic", 'statistic = "mean"', 'statistic = "p200"',
     "tune.objective", "unknown statistic 'p200'"),
    ("no-unit", 'delay_margin = "40 ft"', "delay_margin = 40",
     "tune.require.delay_margin", "a bare number has no unit"),
    ("tie-untuned", 'controller.kpi = { tie = "controller.kpa" }',
     'controller.kpi = { tie = "controller.kia" }', "tune.params.controller.kpi",
     "is not tuned with bounds"),
    ("negative-bound", "low = 0.005, high = 0.5, scale = \"log\"", "low = -0.1, high = 0.5",
     "tune.params.controller.kpa", "outside the valid values"),
    ("stat-no-unit", 'delay_margin = "40 ft"',
     'max_plan_distance_ft = { statistic = "p95", max = 10 }',
     "tune.require.max_plan_distance_ft", "expected a value with its unit"),
    ("low-equals-high", "low = 0.005, high = 0.5", "low = 0.5, high = 0.5",
     "tune.params.controller.kpa", "expected low < high"),
    ("montecarlo-key", '[sweep]\ntool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]',
     '[montecarlo]\nsamples = 3\n[montecarlo.params]\n'
     'controller.kpa = { dist = "uniform", low = 0.01, high = 0.1 }',
     "tune.params.controller.kpa", "varied by the study's design"),
    ("requirement-wrong-dimension", 'delay_margin = "40 ft"', 'delay_margin = "40 deg"',
     "tune.require.delay_margin", "expected a length or a time with its unit"),
    ("stat-wrong-dimension", 'delay_margin = "40 ft"',
     'max_plan_distance_ft = { statistic = "p95", max = "10 deg" }',
     "tune.require.max_plan_distance_ft", "is not of the dimension of max_plan_distance_ft"),
    ("unknown-requirement", 'delay_margin = "40 ft"', 'delay_margn = "40 ft"',
     "tune.require.delay_margn", "did you mean 'delay_margin'?"),
    ("bad-loops", "tradeoff = 0", 'tradeoff = 0\nloops = "sampled"', "tune.loops",
     "expected one of 'continuous', 'as-run'"),
]


@pytest.mark.parametrize(("old", "new", "key", "expected"), [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_input_exit_2(tmp_path, old, new, key, expected):
    text = CASE.replace(old, new, 1)
    assert text != CASE
    p, out, db = tmp_path / "bad.toml", tmp_path / "t.toml", tmp_path / "db"
    p.write_text(text)
    res = invoke("tune", p, "--db", db, "--out", out)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and res.stdout == ""
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    leaf = key.removeprefix("tune.").removeprefix("params.").removeprefix("require.")
    lines = text.splitlines()
    line = next(i for i, t in enumerate(lines, 1)
                if i > lines.index("[tune]") and t.startswith(leaf + " ="))
    assert f"{p}:{line}: {key}: " in err
    assert not out.exists() and not db.exists()


def test_bad_option_exit_2(tmp_path):
    p = tmp_path / "case.toml"
    p.write_text(CASE)
    for args, key in (((p, "--jobs", "0"), "--jobs"), ((p, "--out", p), "--out"),
                      ((p, "--out", tmp_path / "t.txt"), "--out")):
        res = invoke("tune", *args, "--db", tmp_path / "db")
        assert res.exit_code == 2 and key in res.stderr, res.output
    assert not (tmp_path / "db").exists()


@pytest.mark.parametrize(("name", "q"), [("p95", 95), ("p0", 0), ("p100", 100),
                                         ("median", 50), ("p12.5", 12.5)])
def test_percentiles_are_numpys_linear(name, q):
    v = np.random.default_rng(3).lognormal(size=37)
    assert parse_statistic(name).of(v) == np.percentile(v, q)


def test_statistic_counts_nan_as_the_worst():
    v = np.array([1.0, 2.0, np.nan, 4.0])
    assert parse_statistic("max").of(v) == math.inf
    assert parse_statistic("min").of(v, worst=-math.inf) == -math.inf
    assert parse_statistic("p50").of(v) == 3.0  # 1, 2, 4, inf: between 2 and 4
    assert parse_statistic("p90").of(v) == math.inf  # interpolates towards inf
    assert parse_statistic("mean").of([1.0, 2.0, 3.0]) == 2.0
    with pytest.raises(ValueError, match="unknown statistic"):
        parse_statistic("p101")


def test_tunable_keys_are_the_declared_ones():
    from drillctl.parameters import PARAMS
    from drillctl.tune.keys import TUNABLE, tunable_key

    assert set(TUNABLE) == {k for k, p in PARAMS.items() if p.tunable} >= {
        "controller.kpi", "controller.kii", "controller.kpa", "controller.kia"}
    scen = load_study_text(CASE).scenario
    spec = tunable_key("controller.kia", scen)
    assert (spec.kind, spec.column, spec.controller_field) == ("rate", "kia_per_min",
                                                               "kia_per_min")
    assert {c.name for c in TUNING} >= {"kpi", "kii_per_min", "kii_per_ft", "kpa",
                                        "kia_per_min", "kia_per_ft", "look_ahead_ft"}


def load_study_text(text: str):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.toml"
        p.write_text(text)
        return load_study(p)


def test_report_of_a_tuning(tmp_path):
    text = CASE.replace("budget = 24\ntradeoff = 0", "budget = 12\ntradeoff = 3").replace(
        'controller.kpi = { tie = "controller.kpa" }',
        'controller.kpi = { tie = "controller.kpa" }\n'
        'controller.kia = { low = "0.0001 /min", high = "0.01 /min", scale = "log" }\n'
        'controller.kii = { tie = "controller.kia" }')
    p, db = tmp_path / "case.toml", tmp_path / "db"
    p.write_text(text)
    res = invoke("tune", p, "--db", db, "--json")
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    res = invoke("report", "known-answer", "--db", db, "--out", tmp_path / "rep")
    assert res.exit_code == 0, res.output
    md = (tmp_path / "rep" / "summary.md").read_text()
    assert "## Tuning" in md and "Trade-off" in md
    assert len(list((tmp_path / "rep").glob("fig-*.png"))) == 3  # convergence, region, curve
    df, record = read_tuning(db, "known-answer")
    assert (df["phase"] == "slice").sum() == 48 * 48  # the region's grid of margins
    levels = [r["delay_margin_ft"] for r in info["tradeoff"]]
    assert levels == sorted(levels) and len(levels) == 3
    best = [r["objective"] for r in info["tradeoff"]]
    assert best == sorted(best)  # more margin costs objective here (IAE rises)


@pytest.mark.parametrize("domain", ["time", "depth"])
def test_envelope_margins_are_the_stored_ones(tmp_path, domain):
    """The envelope's smallest margins of a candidate over the design (closed form, Smith
    predictor and depth-domain loops through their own analysis) are the smallest the runs
    of that candidate store when swept."""
    from drillctl.tune.envelope import build_envelope

    text = CASE.split("[tune]")[0].replace(
        'tool.rop = ["100 ft/hr", "150 ft/hr", "250 ft/hr"]',
        'tool.rop = ["100 ft/hr", "250 ft/hr"]\ncontroller.predictor = ["none", "smith"]') + \
        "\n[stability]\ninclude_drop_rate = true\n[disturbance]\ndrop_rate = \"1 deg/100ft\"\n"
    if domain == "depth":
        text = text.replace('"0.0005 /min"', '"0.0001 /ft"').replace(
            'gain_basis = "per-a"', 'gain_basis = "per-a"\ndomain = "depth"')
    p = tmp_path / "env.toml"
    p.write_text(text)
    study = load_study(p)
    envelope = build_envelope(make_plan(study))
    m = envelope.margins({"kpa": np.array([0.07, 0.05])})
    res = invoke("sweep", p, "--db", tmp_path / "db", "--set", "controller.kpa=0.07")
    assert res.exit_code in (0, 1), res.output
    runs = RunDatabase(tmp_path / "db").read_runs("known-answer")
    for field, value in (("delay_margin_ft", m.delay_margin_ft[0]),
                         ("delay_margin_min", m.delay_margin_min[0]),
                         ("phase_margin_deg", m.phase_margin_deg[0]),
                         ("gain_margin", m.gain_margin[0])):
        assert min(runs[f"inc_{field}"].min(), runs[f"azi_{field}"].min()) == value, field
    assert len(envelope.scenarios) == (4 if domain == "depth" else 2)


PLAN_CASE = """\
[study]
name = "as-run"
seed = 3

[solver]
duration = "300 min"
step = "0.1 min"
record_every = "5 min"

[tool]
kdls = "8 deg/100ft"
rop = "150 ft/hr"
sensor_offset = "15 ft"

[initial]
md = "1800 ft"

[plan]
stations = [
  { md = "0 ft",    inc = "0 deg",  azi = "75 deg" },
  { md = "1500 ft", inc = "0 deg",  azi = "75 deg" },
  { md = "2500 ft", inc = "35 deg", azi = "75 deg" },
  { md = "4000 ft", inc = "35 deg", azi = "75 deg" },
]
look_ahead = "30 ft"

[survey]
interval = "90 ft"

[controller]
kind = "qbpi"
gain_basis = "per-a"
kpi = 0.02
kii = "0.0001 /min"
kpa = 0.02
kia = "0.0001 /min"

[sweep]
tool.rop = ["60 ft/hr", "250 ft/hr"]

[tune]
objective = { metric = "max_plan_distance_ft", statistic = "max" }
loops = "as-run"
[tune.params]
controller.kpa = { low = 0.005, high = 0.2, scale = "log" }
plan.look_ahead = { low = "0 ft", high = "300 ft" }
[tune.require]
delay_margin = "30 ft"
"""


def test_envelope_as_run_margins_are_the_stored_ones(tmp_path):
    """With loops = "as-run" the envelope's smallest margins of a candidate (gains and
    look-ahead) are the smallest of the *_run_* columns its swept runs store (surveys
    sampled and held, the inclinations along the plan), the gain margin the smaller of the
    upper one and the inverse of the lower one; and the look-ahead moves them."""
    from drillctl.tune.envelope import build_envelope

    p = tmp_path / "plan.toml"
    p.write_text(PLAN_CASE)
    tuning = load_tuning(p)
    assert tuning.problem.loops == "as-run"
    envelope = build_envelope(tuning.plan, "as-run")
    m = envelope.margins({"kpa": np.array([0.03, 0.03]), "kpi": np.array([0.02, 0.02])},
                         np.array([300.0, 0.0]))
    res = invoke("sweep", p, "--db", tmp_path / "db", "--set", "controller.kpa=0.03",
                 "--set", "plan.look_ahead=300 ft")
    assert res.exit_code in (0, 1), res.output
    runs = RunDatabase(tmp_path / "db").read_runs("as-run")
    assert set(runs["run_margin_method"]) == {"sampled"}
    lower = np.concatenate([runs["inc_run_gain_margin_lower"], runs["azi_run_gain_margin_lower"]])
    upper = np.concatenate([runs["inc_run_gain_margin"], runs["azi_run_gain_margin"]])
    with np.errstate(divide="ignore"):
        gain = np.fmin(upper, np.where(lower > 0, 1 / lower, np.inf)).min()
    for field, value in (("delay_margin_ft", m.delay_margin_ft[0]),
                         ("delay_margin_min", m.delay_margin_min[0]),
                         ("phase_margin_deg", m.phase_margin_deg[0])):
        stored = min(runs[f"inc_run_{field}"].min(), runs[f"azi_run_{field}"].min())
        assert stored == value, field
    assert gain == m.gain_margin[0]
    # the look-ahead moves the inclinations along the run: at 60 ft/hr the run drills 300 ft
    # of the 3.5 deg/100ft build (1800 -> 2100 ft), the reference read up to 2100 ft plus
    # the look-ahead: 21 deg at 0 ft, 31.5 deg at 300 ft; from 10.5 deg at the start
    slow = int(np.flatnonzero(envelope.point_index == 0)[0])
    for look_ahead_ft, top_deg in ((0.0, 21.0), (300.0, 31.5)):
        inc_deg = np.degrees(envelope._inclinations_at(look_ahead_ft)[slow])
        assert inc_deg.min() == pytest.approx(10.5, abs=1e-9)
        assert inc_deg.max() == pytest.approx(top_deg, abs=1e-6)
