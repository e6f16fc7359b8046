"""The exception tree, and the exit code each one maps to at the CLI boundary.

    MotionUQError                 base of everything motionuq raises on purpose
    ├── SpecError(ValueError)     bad problem file or argument            -> exit 2
    ├── ResultFileError(OSError)  unreadable / wrong-version result file  -> exit 2
    ├── SimulationError           integration failed (non-finite state,
    │                             singular mass matrix) at a sample        -> exit 1
    └── BrokenRunError            a parallel run broke off (a worker died) -> exit 4

Any other exception is an internal error (exit 3); an interrupt (SIGINT, SIGTERM) exits
130. SPEC.md lists 0-3; 4 and 130 are motionuq's additions (README, "When things go
wrong"), so that a script can tell "rerun to finish" from a bug.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_NOT_CONVERGED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_BROKEN_OFF = 4
EXIT_INTERRUPTED = 130


class MotionUQError(Exception):
    """Base class of motionuq's own errors."""

    exit_code = EXIT_INTERNAL


class SpecError(MotionUQError, ValueError):
    """A problem file or argument is invalid.

    ``str(err)`` reads ``FILE:LINE: key.path: message`` (parts that are unknown are left out),
    so that every message names the file, the line and the key path.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(
        self,
        message: str,
        *,
        key_path: str = "",
        file: str | None = None,
        line: int | None = None,
    ) -> None:
        self.message = message
        self.key_path = key_path
        self.file = file
        self.line = line
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = f"{self.file}:{self.line}: " if self.line else f"{self.file}: "
        elif self.line:
            where = f"line {self.line}: "
        key = f"{self.key_path}: " if self.key_path else ""
        return f"{where}{key}{self.message}"


class ResultFileError(MotionUQError, OSError):
    """A result file cannot be read (missing, corrupt, or of another format version)."""

    exit_code = EXIT_BAD_INPUT


class SimulationError(MotionUQError):
    """The forward dynamics could not be integrated at some sample.

    Carries the sample index, the time [s] and the parameter values, when known.
    """

    exit_code = EXIT_NOT_CONVERGED

    def __init__(
        self,
        message: str,
        *,
        sample: int | None = None,
        time: float | None = None,
        parameters: dict[str, float] | None = None,
    ) -> None:
        self.sample = sample
        self.time = time
        self.parameters = parameters or {}
        parts = [message]
        if sample is not None:
            parts.append(f"sample {sample}")
        if time is not None:
            parts.append(f"t = {time:.6g} s")
        if self.parameters:
            parts.append(", ".join(f"{k} = {v:.6g}" for k, v in self.parameters.items()))
        super().__init__("; ".join(parts))


class BrokenRunError(MotionUQError):
    """A parallel run broke off: a worker process died or the cluster went away (exit 4).

    Everything finished before is kept; rerunning the same command finishes the rest."""

    exit_code = EXIT_BROKEN_OFF
