"""Progress display of the long commands: rich bars on stderr, or nothing at all.

`for_command(quiet)` is what a command uses: enabled unless `--quiet` is given or stderr
is not a terminal; disabled, it writes nothing at all (not even a control code). A
`Display` is a context manager: when the block ends, by return or by exception, the bars
are stopped and their lines cleared (transient), so the command's summary on stdout and
its error message on stderr come after a clean line.

Two kinds of task, both on one line each:

- counted (`counter(what)` -> a `progress(done, total)` callback): description, bar,
  done/total, elapsed time and time remaining;
- open-ended (`solver`, a per-iteration callback of the SLSQP planner, and `spinner`): a
  spinner, a description (for the solver: phase label, iteration, objective, violation,
  rewritten at most ten times a second) and the elapsed time.

Only the standard library and rich: this module sits in the lowest layer.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from types import TracebackType

from rich.console import Console, RenderableType
from rich.progress import (
    BarColumn,
    Progress,
    ProgressColumn,
    SpinnerColumn,
    Task,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

SOLVER_INTERVAL = 0.1  # seconds between two rewrites of the solver line
DESCRIPTION_WIDTH = 110  # characters of a description shown at most


class _BarIfCounted(BarColumn):
    def render(self, task: Task) -> RenderableType:
        return super().render(task) if task.total is not None else Text("")


class _CountIfCounted(ProgressColumn):
    def render(self, task: Task) -> Text:
        if task.total is None:
            return Text("")
        return Text(f"{int(task.completed)}/{int(task.total)}", style="progress.download")


class _RemainingIfCounted(TimeRemainingColumn):
    def render(self, task: Task) -> Text:
        return super().render(task) if task.total is not None else Text("")


def _columns() -> tuple[ProgressColumn, ...]:
    return (
        SpinnerColumn(),
        TextColumn("{task.description}"),
        _BarIfCounted(bar_width=30),
        _CountIfCounted(),
        TimeElapsedColumn(),
        _RemainingIfCounted(),
    )


def solver_line(info: dict) -> str:
    """The solver task's description: phase label, iteration, objective and violation."""
    line = (
        f"{info.get('label', '')} iteration {info['iteration']}: "
        f"objective {info['objective']:.6g}, violation {info['violation']:.3g}"
    )
    return line.strip()[:DESCRIPTION_WIDTH]


class Display:
    """The progress bars of one command on `console`; `console=None`: disabled, silent.

    Callbacks may be called before the block is entered or after it is left: the bars
    start at the first update and a stopped display ignores further updates.
    """

    def __init__(self, console: Console | None) -> None:
        self.console = console
        self._progress: Progress | None = None
        self._tasks: dict[str, TaskID] = {}
        self._solver_shown = -float("inf")
        self._stopped = False

    @property
    def enabled(self) -> bool:
        return self.console is not None and not self._stopped

    def __enter__(self) -> Display:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()

    def _task(self, key: str, description: str, total: int | None) -> TaskID | None:
        if not self.enabled:
            return None
        if self._progress is None:
            self._progress = Progress(
                *_columns(),
                console=self.console,
                transient=True,
                redirect_stdout=False,
                redirect_stderr=False,
                refresh_per_second=10,
            )
            self._progress.start()
        if key not in self._tasks:
            self._tasks[key] = self._progress.add_task(description, total=total)
        return self._tasks[key]

    def counter(self, what: str) -> Callable[[int, int], None]:
        """A `progress(done, total)` callback drawing the bar `what done/total`."""

        def update(done: int, total: int) -> None:
            task = self._task(f"count:{what}", what, total)
            if task is not None and self._progress is not None:
                self._progress.update(task, completed=done, total=total)

        return update

    def solver(self, info: dict) -> None:
        """The planner's per-iteration callback (`label`, `iteration`, `objective`,
        `violation`): one spinner line, rewritten at most every SOLVER_INTERVAL s."""
        now = time.monotonic()
        if not self.enabled or now - self._solver_shown < SOLVER_INTERVAL:
            return
        self._solver_shown = now
        line = solver_line(info)
        task = self._task("solver", line, None)
        if task is not None and self._progress is not None:
            self._progress.update(task, description=line)

    def spinner(self, description: str) -> None:
        """An open-ended task: a spinner, `description` and the elapsed time."""
        self._task(f"spinner:{description}", description, None)

    def stop(self) -> None:
        """Stop the bars and clear their lines (idempotent)."""
        self._stopped = True
        if self._progress is not None:
            progress, self._progress = self._progress, None
            progress.stop()


def stderr_is_terminal() -> bool:
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def stderr_console() -> Console:
    return Console(stderr=True)


def for_command(quiet: bool) -> Display:
    """The display of a command: on stderr, unless `quiet` or stderr is no terminal."""
    if quiet or not stderr_is_terminal():
        return Display(None)
    return Display(stderr_console())
