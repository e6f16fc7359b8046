"""A resident worker: one process that builds one object once and runs its methods on
request, so that a call ships only its arguments and its result, never the object.

    resident = Resident(factory, *args)      # starts the process; factory(*args) runs there
    resident.submit("motion", a, b)          # returns at once
    value = resident.result()                # the method's return value, or its exception

Requests are answered in the order they were submitted. The process is started by
joblib's loky: a fresh interpreter (no fork of a process that may hold threads: BLAS,
numba, loky) that, unlike multiprocessing's `spawn`, does not import the caller's main
module again (a script needs no `if __name__ == "__main__"` guard). It ignores
SIGINT, so an interrupt reaches the caller alone, which stops the worker (`close`, or at
garbage collection or interpreter exit: it is a daemon). A worker that dies makes
`result` raise `BrokenRunError` (exit 4), naming its exit code. An exception raised by the
method is re-raised in the caller as it was raised there (pickled with its attributes).

Used by `motionuq.models.split` to integrate a part of a batch of systems on a second core.
"""

from __future__ import annotations

import signal
import weakref
from collections.abc import Callable
from typing import Any

from motionuq.errors import BrokenRunError

__all__ = ["Resident"]

STOP_SECONDS = 2.0
"""How long `close` waits for the worker to stop by itself before terminating it [s]."""


def _serve(connection: Any, factory: Callable[..., Any], args: tuple) -> None:
    """The worker's loop: build the object, answer ("name", args) requests with (True,
    value) or (False, exception), stop on None or when the caller's end closes. If the
    object cannot be built, the handshake and every request are answered with that error
    (the worker keeps reading, so a caller sending a large request is not cut off)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        target = factory(*args)
        failure = None
    except BaseException as error:
        target, failure = None, error
    if not _send(connection, (failure is None, failure)):
        return
    while True:
        try:
            request = connection.recv()
        except (EOFError, OSError):
            return
        if request is None:
            return
        name, call_args = request
        if failure is not None:
            reply = (False, failure)
        else:
            try:
                reply = (True, getattr(target, name)(*call_args))
            except BaseException as error:
                reply = (False, error)
        if not _send(connection, reply):
            return


def _send(connection: Any, reply: tuple[bool, Any]) -> bool:
    """Send a reply (an unpicklable one as a RuntimeError); False when the caller is gone."""
    try:
        connection.send(reply)
        return True
    except (BrokenPipeError, EOFError, ConnectionError):
        return False
    except Exception as error:  # an unpicklable result or exception
        try:
            connection.send((False, RuntimeError(f"the resident worker cannot send its "
                                                 f"answer: {error}")))
            return True
        except OSError:
            return False


def _stop(connection: Any, process: Any) -> None:
    """Ask the worker to stop, wait STOP_SECONDS, then terminate it."""
    try:
        connection.send(None)
    except (OSError, ValueError):
        pass
    connection.close()
    process.join(STOP_SECONDS)
    if process.is_alive():
        process.terminate()
        process.join(STOP_SECONDS)


class Resident:
    """One worker process holding `factory(*args)` (module docstring). The factory and its
    arguments must be picklable; so must every method's arguments and result."""

    def __init__(self, factory: Callable[..., Any], *args: Any) -> None:
        from joblib.externals.loky.backend.context import get_context

        context = get_context("loky")
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_serve, args=(child, factory, args), daemon=True, name="motionuq-resident"
        )
        self._process.start()
        child.close()
        self._ready = False
        self._pending = 0
        self._stop = weakref.finalize(self, _stop, self._connection, self._process)

    def submit(self, name: str, *args: Any) -> None:
        """Ask for target.name(*args); its answer comes from the next unanswered `result`."""
        try:
            self._connection.send((name, args))
        except (OSError, ValueError):
            raise self._broken() from None
        self._pending += 1

    def result(self) -> Any:
        """The answer to the oldest unanswered request: its value, or its exception raised
        here; `BrokenRunError` if the worker died. An interrupted wait (or any failure to
        read) stops the worker, since its answers could no longer be matched to requests;
        so does a worker whose object could not be built (its error is raised)."""
        if self._pending == 0:
            raise RuntimeError("no request is waiting for its result")
        try:
            if not self._ready:
                ok, error = self._receive()
                if not ok:
                    raise error
                self._ready = True
            ok, value = self._receive()
        except BaseException:
            self.close()
            self._pending = 0
            raise
        self._pending -= 1
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """Stop the worker (unanswered requests are dropped). Idempotent."""
        self._stop()

    @property
    def alive(self) -> bool:
        return self._process.is_alive()

    def _receive(self) -> tuple[bool, Any]:
        try:
            return self._connection.recv()
        except (EOFError, OSError):
            raise self._broken() from None

    def _broken(self) -> BrokenRunError:
        self._process.join(STOP_SECONDS)
        code = self._process.exitcode
        self._pending = 0
        return BrokenRunError(f"a resident worker process died unexpectedly (exit code {code})")
