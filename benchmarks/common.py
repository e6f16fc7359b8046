"""What every benchmark shares: the machine record, repeated timing, the JSON writer.

Timings are wall-clock (`time.perf_counter`) in seconds. Every timing NAME is stored as
`NAME_median_s`, `NAME_min_s`, `NAME_max_s` and `NAME_repeats`; the median is the number
to quote, min-max shows how much the machine's load moved it.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT_DIR = Path(__file__).resolve().parent / "out"
CONFIGS = ROOT / "configs" / "paper"


def config(name: str) -> Path:
    """Path of a paper problem file, `configs/paper/NAME.yaml`."""
    return CONFIGS / f"{name}.yaml"


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip()


def machine() -> dict[str, Any]:
    """Machine, versions, BLAS threads, git commit and time of a benchmark run."""
    import numba
    import scipy

    import motionuq

    status = _git("status", "--porcelain", "--", "motionuq")
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python_version": platform.python_version(),
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "numba_version": numba.__version__,
        "motionuq_version": motionuq.__version__,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "git_commit": _git("rev-parse", "HEAD") or None,
        # Uncommitted changes to the package (other work in progress) at run time.
        "git_dirty": None if status is None else bool(status),
        "timestamp": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "load_average_start": list(os.getloadavg()),
    }


def timings(name: str, seconds: list[float]) -> dict[str, float | int]:
    """`NAME_median_s`, `NAME_min_s`, `NAME_max_s`, `NAME_repeats` of repeated timings."""
    return {
        f"{name}_median_s": float(statistics.median(seconds)),
        f"{name}_min_s": float(min(seconds)),
        f"{name}_max_s": float(max(seconds)),
        f"{name}_repeats": len(seconds),
    }


def repeat(fn: Callable[[], Any], repeats: int, warmup: int = 1) -> tuple[list[float], Any]:
    """Wall times [s] of `repeats` calls of fn after `warmup` untimed calls, and the last
    call's return value."""
    result = None
    for _ in range(warmup):
        result = fn()
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        seconds.append(time.perf_counter() - start)
    return seconds, result


def _plain(value: Any) -> Any:
    """JSON-ready copy: numpy scalars and arrays to Python, non-finite floats to null."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write(name: str, record: dict[str, Any], out_dir: Path | None = None) -> Path:
    """Write `out_dir/NAME.json` (default benchmarks/out/) atomically; returns its path."""
    out_dir = Path(out_dir or OUT_DIR)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = dict(record)
    record["load_average_end"] = list(os.getloadavg())
    path = out_dir / f"{name}.json"
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps(_plain(record), indent=2, sort_keys=False) + "\n")
    partial.replace(path)
    return path


def skipped(name: str, record: dict[str, Any], why: str, out_dir: Path | None = None) -> dict:
    """A benchmark not run (`why`, e.g. "--quick (minutes)"): its record says so, and is
    written as `name`.json like a measured one; returns the record."""
    record["skipped"] = why
    write(name, record, out_dir)
    return record


def log(message: str) -> None:
    """Progress on stderr (the table goes to stdout)."""
    print(message, file=sys.stderr, flush=True)


def cell(record: dict[str, Any], name: str) -> str:
    """`median (min-max)` of a timing, in ms below a second, else s."""
    median = record.get(f"{name}_median_s")
    if median is None:
        return "-"
    low, high = record[f"{name}_min_s"], record[f"{name}_max_s"]
    if median < 1.0:
        return f"{median * 1e3:.1f} ms ({low * 1e3:.1f}-{high * 1e3:.1f})"
    return f"{median:.2f} s ({low:.2f}-{high:.2f})"


def verdict(record: dict[str, Any], name: str) -> str:
    """`target <= X: pass|FAIL` for a timing that has a target."""
    target = record.get(f"target_{name}_median_s")
    if target is None:
        return ""
    shown = f"{target * 1e3:g} ms" if target < 1.0 else f"{target:g} s"
    return f"target <= {shown}: {'pass' if record[f'pass_{name}'] else 'FAIL'}"
