"""The study sections of a file, ``[storage]`` and ``[stability]`` (drillctl.spec.study).

Each bad section is one SpecError naming the file, the key, the key's line in the file and
what was expected; the expected line is found in the test's own text, independently of
:meth:`drillctl.spec.source.Source.line_of`.  Good sections give the values written.
"""

from __future__ import annotations

import pytest

from drillctl.errors import SpecError
from drillctl.scenario import StabilitySpec, Storage
from drillctl.study.plan import load_study

SCENARIO = """\
[study]
name = "sections"
model = "lfm"

[solver]
duration = "10 min"
step = "0.05 min"
record_every = "1 min"

[tool]
kdls = "8 deg/100ft"
rop = "200 ft/hr"

[initial]
inc = "70 deg"
azi = "70 deg"

[target]
inc_offset = "1 deg"
azi_offset = "1 deg"
"""

GOOD_SERVO = """\
[stability.servo]
ta = ["0.5 s", "3 s"]
kvp = [0.25, 0.7]
kvi = ["3 /s", "6 /s"]
kp = ["0.2 /s", "0.42 /s"]
"""

# (section text, key the error names, text of the line it must point at (None: the section
# header), words the message must hold)
BAD = {
    "storage-unknown-key": ('[storage]\ntimeseries = "all"\nkeep = 3\n', "storage.keep",
                            "keep = 3", ("unknown key", "timeseries")),
    "storage-policy": ('[storage]\ntimeseries = "some"\n', "storage.timeseries",
                       'timeseries = "some"', ("'all'", "'none'", "'failed'", "every = N")),
    "storage-every-zero": ("[storage]\ntimeseries = { every = 0 }\n", "storage.timeseries",
                           "timeseries = { every = 0 }", ("every = N", ">= 1")),
    "storage-every-bool": ("[storage]\ntimeseries = { every = true }\n", "storage.timeseries",
                           "timeseries = { every = true }", ("integer N",)),
    "stability-unknown-key": ("[stability]\ndrop_rate = true\n", "stability.drop_rate",
                              "drop_rate = true", ("unknown key", "include_drop_rate")),
    "stability-drop-not-bool": ('[stability]\ninclude_drop_rate = "yes"\n',
                                "stability.include_drop_rate", 'include_drop_rate = "yes"',
                                ("true or false", "'yes'")),
    "servo-unknown-parameter": (GOOD_SERVO + "kvd = [1, 2]\n", "stability.servo.kvd",
                                "kvd = [1, 2]", ("unknown servo parameter", "ta, kvp, kvi, kp")),
    "servo-not-interval": (GOOD_SERVO.replace('kvp = [0.25, 0.7]', "kvp = 0.5"),
                           "stability.servo.kvp", "kvp = 0.5", ("interval [low, high]",)),
    "servo-wrong-unit": (GOOD_SERVO.replace('ta = ["0.5 s", "3 s"]', 'ta = ["0.5 ft", "3 s"]'),
                         "stability.servo.ta", 'ta = ["0.5 ft", "3 s"]', ("time",)),
    "servo-bare-number": (GOOD_SERVO.replace('kvi = ["3 /s", "6 /s"]', "kvi = [3, 6]"),
                          "stability.servo.kvi", "kvi = [3, 6]", ("unit",)),
    "servo-reversed": (GOOD_SERVO.replace("kvp = [0.25, 0.7]", "kvp = [0.7, 0.25]"),
                       "stability.servo.kvp", "kvp = [0.7, 0.25]", ("0 < low <= high",)),
    "servo-missing": (GOOD_SERVO.replace('kp = ["0.2 /s", "0.42 /s"]\n', ""),
                      "stability.servo", None, ("missing interval", "kp")),
}


def _line_of(text: str, needle: str) -> int:
    """1-based number of the one line of ``text`` that is ``needle``."""
    hits = [i for i, line in enumerate(text.splitlines(), 1) if line.strip() == needle]
    assert len(hits) == 1, (needle, hits)
    return hits[0]


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_study_section_names_file_line_key(tmp_path, case):
    section, key, line_text, words = BAD[case]
    text = SCENARIO + "\n" + section
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_study(path)
    err = info.value
    assert err.file == str(path) and err.key == key
    want_line = _line_of(text, line_text if line_text is not None else f"[{key}]")
    assert err.line == want_line
    for w in words:
        assert w in err.message, (w, err.message)


def test_good_study_sections(tmp_path):
    text = (SCENARIO + "\n[storage]\ntimeseries = { every = 3 }\n\n[stability]\n"
            "include_drop_rate = true\n" + GOOD_SERVO)
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    study = load_study(path)
    assert study.storage == Storage("every", 3)
    # servo intervals in s and 1/s, as written
    assert study.stability == StabilitySpec(
        {"ta_s": (0.5, 3.0), "kvp": (0.25, 0.7), "kvi_per_s": (3.0, 6.0),
         "kp_per_s": (0.2, 0.42)}, True)
    bare = tmp_path / "bare.toml"
    bare.write_text(SCENARIO, encoding="utf-8")
    plain = load_study(bare)
    assert plain.storage == Storage("all") and plain.stability == StabilitySpec(None, False)
