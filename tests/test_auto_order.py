"""`uncertainty.order: auto`: the order chosen for a requested accuracy meets it.

Truth: exact quadrature (40-point Gauss rule) of the true dynamics at the chosen plan
(`motionuq.commands.convergence.auto_order_rows`, the table of docs/gpc-auto-order.md).
"""

from __future__ import annotations

from pathlib import Path

from motionuq.commands.convergence import auto_order_rows
from motionuq.output.report import plan_summary
from motionuq.planning import order as order_module
from motionuq.planning.order import solve_record
from motionuq.spec import load_problem

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper" / "uncertain-effort.yaml"
TOLERANCE = 1e-3


def _auto(tolerance: float = TOLERANCE):
    return load_problem(
        PAPER, overrides=("uncertainty.order=auto", f"uncertainty.tolerance={tolerance}")
    )


def test_the_chosen_order_meets_the_tolerance_against_quadrature() -> None:
    rows, selection = auto_order_rows(_auto())
    chosen = rows[-1]
    assert selection["met"] and selection["chosen_order"] == chosen["order"]
    # The requested accuracy holds against the truth (measured: order 5, 2.8e-4).
    assert chosen["true_error"] < TOLERANCE, chosen
    # The estimate bounds the true error at every order tried (the factor 2 of
    # motionuq.planning.order), and the lower orders did not meet the tolerance.
    for row in rows:
        assert row["estimate"] >= row["true_error"], row
    assert all(row["estimate"] > TOLERANCE for row in rows[:-1])


def test_the_record_says_which_order_and_why(tmp_path) -> None:
    record = solve_record(_auto())
    section = record.sections["order_selection"]
    assert record.status == "converged", record.message
    assert section["orders"][0] == 2 and section["chosen_order"] == section["orders"][-1]
    assert section["chosen_estimate"] <= TOLERANCE
    assert record.attrs["n_b"] == section["chosen_order"] + 1  # one uncertain input
    # The summary says which order and why.
    summary = plan_summary(record)
    assert f"order (auto, tolerance 0.001)  {section['chosen_order']} (met)" in summary


def test_an_order_cap_below_the_need_is_inaccurate(monkeypatch) -> None:
    monkeypatch.setattr(order_module, "MAX_AUTO_ORDER", 3)
    record = solve_record(_auto())
    section = record.sections["order_selection"]
    assert section["orders"] == [2, 3] and not section["met"]
    assert record.status == "inaccurate"
    assert "uncertainty.tolerance" in record.message
