"""The one error hierarchy of drillctl.

::

    DrillctlError                 base; the CLI maps it to an exit code
    ├── SpecError                 bad user input (TOML, key, unit, range): exit code 2
    ├── SimulationError           a model or kernel could not run: exit code 1
    └── StoreError                the run database is unusable or locked: exit code 1
        └── LockedError           another process holds the study lock

    QuarantineWarning             (a UserWarning) a damaged file of the run database was
                                  moved aside; the CLI prints it as one line

A :class:`SpecError` carries the file, the dotted key and the line where known, so that
the CLI prints one message ``FILE:LINE: key: what was expected`` and nothing else.
"""

from __future__ import annotations


class DrillctlError(Exception):
    """Base of every error drillctl raises on purpose."""

    exit_code = 1


class SpecError(DrillctlError):
    """Invalid scenario or study definition (user error, exit code 2).

    Parameters
    ----------
    message : str
        What was wrong and what was expected.
    file : str, optional
        The file the value came from (``"--set"`` for command-line overrides).
    key : str, optional
        Dotted key, e.g. ``"tool.rop"``.
    line : int, optional
        1-based line in ``file`` where known.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        key: str | None = None,
        line: int | None = None,
    ):
        self.message = message
        self.file = file
        self.key = key
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file + (f":{self.line}" if self.line else "") + ": "
        key = f"{self.key}: " if self.key else ""
        return f"{where}{key}{self.message}"

    def at(self, *, file: str | None = None, key: str | None = None) -> SpecError:
        """Return a copy with file/key filled in where still unknown."""
        return SpecError(
            self.message, file=self.file or file, key=self.key or key, line=self.line
        )


class SimulationError(DrillctlError):
    """A simulation could not be carried out (not a diverged run: those are results)."""


class StoreError(DrillctlError):
    """The run database cannot be read or written."""


class LockedError(StoreError):
    """Another process is writing the same study in the same database."""


class QuarantineWarning(UserWarning):
    """A damaged file of the run database was moved to its ``quarantine/`` directory
    (:mod:`drillctl.store.quarantine`)."""
