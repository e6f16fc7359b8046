"""`panda_table`: the worst-case closed loop of configs/robots/panda-table.yaml, as a user
runs it.

`motionuq solve configs/robots/panda-table.yaml --set controller=<the file's closed-loop
gains> --workers 2 --no-figures --json` in a child process (the file's mode: worst-case;
the loop integrated by the URDF default, the implicit W-method; every worst-case round
ends in a certification of 2,400 systems by the compiled reference): the child's wall
seconds (imports and loading included), the solve's own `wall_seconds` (as the summary
reports it), its status, effort and certification. Issue 20's target: the solve <= 30 s
(`benchmarks.targets`). Not run with `--quick` (minutes).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import common

NAME = "panda_table"
ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "robots" / "panda-table.yaml"
# The file's closed loop (its comment "closed loop, worst-case").
CONTROLLER = "controller={kind: pd, kp: [600, 600, 600, 600, 250, 150, 50], kd: [50, 50, 50, 20, 20, 20, 10]}"  # noqa: E501
WORKERS = 2
TIMEOUT_S = 1800.0


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/panda_table.json`, return the record (one solve; quick:
    none, the record says it was skipped)."""
    record = common.machine()
    record["benchmark"] = NAME
    record["config"] = str(CONFIG.relative_to(ROOT))
    record["overrides"] = [CONTROLLER]
    record["workers"] = WORKERS
    if quick:
        return common.skipped(NAME, record, "--quick (the solve takes minutes)", out_dir)
    with tempfile.TemporaryDirectory(prefix="motionuq-panda-table-") as folder:
        command = [sys.executable, "-m", "motionuq", "solve", str(CONFIG),
                   "--set", CONTROLLER, "--workers", str(WORKERS), "--out", folder,
                   "--no-figures", "--json"]  # fmt: skip
        common.log(f"{NAME}: worst-case closed loop, {WORKERS} workers (minutes)")
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT_S,
                              cwd=ROOT, check=False)  # fmt: skip
        wall = time.perf_counter() - start
    record["exit_code"] = done.returncode
    record.update(common.timings("child", [wall]))
    try:
        summary = json.loads(done.stdout)
    except json.JSONDecodeError:
        record["stderr_tail"] = done.stderr[-2000:]
        common.write(NAME, record, out_dir)
        message = f"motionuq solve printed no JSON summary (exit {done.returncode})"
        raise RuntimeError(message) from None
    certify = summary["sections"].get("certify", {})
    record.update(common.timings("solve", [float(summary["timing"]["wall_seconds"])]))
    record.update({
        "status": summary["status"],
        "message": summary["message"],
        "effort": summary["objective"].get("effort"),
        "certify_systems": certify.get("systems"),
        "certify_share_violating": certify.get("share_violating"),
        "certify_worst_violation": certify.get("worst_violation"),
    })  # fmt: skip
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    if "skipped" in record:
        return [("panda-table worst-case closed loop", "-", f"skipped: {record['skipped']}")]
    return [("panda-table worst-case closed loop, solve", common.cell(record, "solve"),
             f"{record['status']} (exit {record['exit_code']}), effort {record['effort']:.1f}; "
             f"the child {record['child_median_s']:.0f} s")]  # fmt: skip
