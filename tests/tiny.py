"""A tiny scenario for CLI and runner tests (importable helper, not a test file).

50 min at 0.05 min steps, the Table 3 tool and gains: a run costs well under a millisecond,
so the tests exercise the machinery, not the numerics.
"""

from __future__ import annotations


def tiny_scenario(name: str, seed: int, *, controller: bool = True) -> str:
    """TOML text of the tiny scenario (a study file without its design)."""
    text = f"""\
[study]
name = "{name}"
seed = {seed}

[solver]
duration = "50 min"
step = "0.05 min"
record_every = "1 min"

[tool]
kdls = "8 deg/100ft"
rop = "200 ft/hr"
sensor_offset = "14.997 ft"

[initial]
inc = "15 deg"
azi = "15 deg"

[target]
inc_offset = "0.015 rad"
azi_offset = "0.015 rad"
"""
    if controller:
        text += """
[controller]
kind = "qbpi"
kpi = 0.15
kii = "0.01 /min"
kpa = 0.13
kia = "0.01 /min"
"""
    return text
