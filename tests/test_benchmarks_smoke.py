"""Smoke test of the benchmark machinery: the propagation benchmark's core, one repeat.

Checks that the JSON record is written where asked and holds every key the benchmark
promises (machine, versions, each timing's median / min / max / repeats, the target and
its verdict). Timing values are never asserted: they belong to the machine, not to the
code. The numba-compilation subprocesses (seconds each) are skipped here.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

MACHINE_KEYS = (
    "platform",
    "processor",
    "cpu_count",
    "python_version",
    "numpy_version",
    "scipy_version",
    "numba_version",
    "motionuq_version",
    "OPENBLAS_NUM_THREADS",
    "git_commit",
    "timestamp",
)
TIMINGS = (
    "propagation",
    "outputs",
    "plan_record",
    "naive_rk45",
    "naive_dop853",
    "numba_compile",
    "numba_cache_load",
)
OTHER_KEYS = (
    "target_propagation_median_s",
    "pass_propagation",
    "ratio_naive_rk45_to_ours",
    "ratio_naive_dop853_to_ours",
    "max_q_error_ours_rad",
    "max_q_error_naive_rk45_rad",
    "numba_compile_measured",
)


def _propagation_benchmark(monkeypatch):
    # Importing `benchmarks` pins OPENBLAS_NUM_THREADS for benchmark processes; keep that
    # from leaking into the rest of the test session.
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    if str(ROOT) not in sys.path:  # plain `pytest` (not `python -m pytest`) from elsewhere
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.propagation")


def test_propagation_benchmark_writes_every_key(tmp_path: Path, monkeypatch) -> None:
    benchmark = _propagation_benchmark(monkeypatch)
    returned = benchmark.run(out_dir=tmp_path, repeats=1, measure_compile=False)
    path = tmp_path / "propagation.json"
    assert path.is_file()
    record = json.loads(path.read_text())
    missing = [key for key in (*MACHINE_KEYS, *OTHER_KEYS) if key not in record]
    for name in TIMINGS:
        missing += [
            f"{name}_{suffix}"
            for suffix in ("median_s", "min_s", "max_s", "repeats")
            if f"{name}_{suffix}" not in record
        ]
    assert not missing, f"missing keys: {missing}"
    assert record["benchmark"] == "propagation"
    assert record["propagation_repeats"] == 1
    assert record["n_samples"] == 18 and record["n_grid"] == 101
    assert isinstance(record["pass_propagation"], bool)
    assert record["numba_compile_measured"] is False
    assert record["numba_compile_median_s"] is None
    assert set(returned) <= set(record) | {"load_average_end"}


def test_run_rejects_unknown_benchmark(capsys, monkeypatch) -> None:
    _propagation_benchmark(monkeypatch)
    run = importlib.import_module("benchmarks.run")
    try:
        run.main(["no-such-benchmark"])
    except SystemExit as exit_:
        assert exit_.code == 2
    else:  # pragma: no cover - argparse always exits on error
        raise AssertionError("expected argparse to exit")
    assert "unknown benchmark" in capsys.readouterr().err
