"""The spec layer: TOML scenario and study files -> validated, typed objects.

Input from files and ``--set`` is checked here, at the boundary: units are resolved (pint,
via :mod:`drillctl.units`), names and ranges validated, and every problem becomes one
:class:`~drillctl.errors.SpecError` naming the file, the dotted key, the line when it can be
found, and what was expected (with the closest valid key for a typo).  Code below trusts
what it returns.  (Two inputs that are not TOML keys are checked where they are read: the
design values of ``[sweep]``/``[montecarlo]`` by :mod:`drillctl.study.design`, a plan's
stations and CSV by :mod:`drillctl.wellpath.plan`; both raise the same errors.)

* :mod:`~drillctl.spec.fields` -- the contract of a file (:data:`SCHEMA`: keys, kinds,
  units, help) and the conversion of one value;
* :mod:`~drillctl.spec.source` -- reading a file, ``--set`` overrides, errors that locate a
  key;
* :mod:`~drillctl.spec.sections` -- one reader per scenario section;
* :mod:`~drillctl.spec.scenario` -- a file -> :class:`~drillctl.scenario.Scenario`
  (:func:`load_scenario`, :func:`scenario_from_raw`, :func:`load_plan`);
* :mod:`~drillctl.spec.study` -- the study sections ``[storage]`` and ``[stability]``.

The package face re-exports the entry points the commands and users call (loading a file,
``--set``); the layers below import the rest from the module that defines it.
"""

from .fields import SCHEMA, kind_of
from .scenario import load_plan, load_plan_and_error_model, load_scenario, scenario_from_raw
from .source import Source, apply_overrides, parse_set_options, parse_set_value, read_toml

__all__ = [
    "SCHEMA",
    "Source",
    "apply_overrides",
    "kind_of",
    "load_plan",
    "load_plan_and_error_model",
    "load_scenario",
    "parse_set_options",
    "parse_set_value",
    "read_toml",
    "scenario_from_raw",
]
