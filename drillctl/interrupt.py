"""Ctrl-C during a long command that is never lost: :class:`CtrlC`.

Python turns SIGINT into a ``KeyboardInterrupt`` raised in the main thread at the next
bytecode it runs, wherever that is.  Three places lose it, all met by ``drillctl sweep``
under load when SIGINT is sent at random moments:

* a finalizer or weakref callback running in the main thread (the import system's module
  locks after every import, ``__del__`` methods, generators closed by the garbage
  collector): the exception is printed as "Exception ignored in ..." and dropped, and the
  sweep runs to its end;
* C code that calls back into Python while it runs (a compiled numba dispatcher): the
  interrupt surfaces as another exception (``SystemError: ... returned a result with an
  exception set``) and the command fails with a traceback;
* worker processes that got the signal too (a terminal sends it to the whole process group):
  the parent sees a worker error instead of the interrupt.

:class:`CtrlC` installs a SIGINT handler for the duration of a command that *records* the
signal before raising ``KeyboardInterrupt``.  The command then checks the record at safe
points (:meth:`CtrlC.check`: after every stored batch, when the library call returns) and
treats any exception raised once the signal was recorded as the interrupt itself
(:meth:`CtrlC.caused`).  While it is active, Python's "Exception ignored in ..." report
of a KeyboardInterrupt dropped in a finalizer is left out (``sys.unraisablehook``): the
signal is not lost, so there is nothing to report.  A process started with SIGINT ignored
(a background job of a non-interactive shell) keeps ignoring it.
"""

from __future__ import annotations

import signal
import sys
import threading

__all__ = ["CtrlC", "ignore_in_worker"]


def ignore_in_worker() -> None:
    """Initializer of a worker process: SIGINT ignored.  A Ctrl-C at the terminal reaches the
    whole process group; the parent stops the sweep and its workers, which would otherwise
    each print a KeyboardInterrupt traceback of their own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class CtrlC:
    """Context manager: SIGINT recorded in :attr:`received` and raised as KeyboardInterrupt.

    Outside the main thread, or when SIGINT is ignored, it changes nothing.
    """

    def __init__(self) -> None:
        self.received = False
        self._raise = True
        self._previous = None
        self._hook = None

    def __enter__(self) -> CtrlC:
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN):
            self._previous = signal.signal(signal.SIGINT, self._handler)
            self._hook = sys.unraisablehook
            sys.unraisablehook = self._unraisable
        return self

    def __exit__(self, *exc) -> bool:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            sys.unraisablehook = self._hook
            self._previous = None
        return False

    def _unraisable(self, info) -> None:
        if not (self.received and issubclass(info.exc_type, KeyboardInterrupt)):
            self._hook(info)

    def _handler(self, signum, frame) -> None:
        self.received = True
        if self._raise:
            raise KeyboardInterrupt

    def check(self) -> None:
        """Raise KeyboardInterrupt if a SIGINT was received (and lost on its way)."""
        if self.received and self._raise:
            raise KeyboardInterrupt

    def caused(self, exc: BaseException) -> bool:
        """Whether ``exc`` is the interrupt: a KeyboardInterrupt, or any exception raised
        after a SIGINT was received."""
        return isinstance(exc, KeyboardInterrupt) or self.received

    def hold(self) -> None:
        """From now on a further SIGINT is only recorded (while the interrupt is reported)."""
        self._raise = False
