"""Convergence of the gPC/LSCM tip statistics with the order, against exact quadrature.

Reference: the true dynamics (adaptive DOP853, `motionuq.models.reference`) at the
nodes of a high-order tensor Gauss rule of the input distribution; its weighted sums give
the tip's mean and std to quadrature accuracy (the response is smooth in the inputs, so a
40-point rule per parameter is exact to rounding for these problems). The gPC side is
exactly what `motionuq simulate` computes. Errors are the largest over the grid and the
two tip coordinates, relative to the largest reference std.

    python -m motionuq.commands.convergence [FILE.yaml] [--out docs/gpc-convergence.md]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionuq.checks.montecarlo import true_trajectories
from motionuq.dual import Dual
from motionuq.models import environment_of
from motionuq.nlp.assemble import build, joint_distribution, planning_problem
from motionuq.planning.order import (
    at_order,
    plan_auto_order,
    quantity_statistics,
    relative_changes,
    spreads,
)
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import Problem, load_problem
from motionuq.uq.quadrature import tensor_gauss

DEFAULT_FILE = Path("configs/paper/uncertain-effort.yaml")


def reference_tip_statistics(problem: Problem, control_points: np.ndarray, n_quad: int):
    """Tip mean and std (n_t, 2) by an n_quad-point-per-parameter Gauss rule of the truth."""
    built = build(problem)
    joint = joint_distribution(problem)
    nodes, weights = tensor_gauss(joint, n_quad)
    theta = joint.to_physical(nodes)
    tip = true_trajectories(built, control_points, theta, built.grid).tip
    mean = np.tensordot(weights, tip, axes=(0, 0))
    variance = np.tensordot(weights, (tip - mean) ** 2, axes=(0, 0))
    return mean, np.sqrt(variance)


def convergence(
    problem: Problem,
    orders: range | list[int],
    n_quad: int = 40,
    control_points: np.ndarray | None = None,
) -> list[dict]:
    """One row per order: n_b, n_cp, relative max errors of the tip mean and std."""
    if control_points is None:
        control_points = initial_plan(build(problem))
    ref_mean, ref_std = reference_tip_statistics(problem, control_points, n_quad)
    scale = float(np.max(ref_std))
    rows = []
    for order in orders:
        p = at_order(problem, order)
        built = build(p)
        record = plan_record(built, control_points, "simulated", "convergence study")
        rows.append(
            {
                "order": order,
                "n_b": built.gpc.basis.n_b,
                "n_cp": built.gpc.fit.n_cp,
                "mean_error": float(np.max(np.abs(record.tip_mean - ref_mean)) / scale),
                "std_error": float(np.max(np.abs(record.tip_std - ref_std)) / scale),
                "max_loo_error": float(record.attrs["max_loo_error"]),
            }
        )
    return rows


@dataclass(frozen=True)
class _TrueOutputs:
    """The true dynamics at the quadrature nodes, shaped like the formulation's outputs."""

    states: np.ndarray
    tip: np.ndarray
    wall: np.ndarray
    obstacles: np.ndarray
    torque: np.ndarray | None = None

    @property
    def qd(self) -> np.ndarray:
        return self.states[..., self.states.shape[-1] // 2 :]


class _Weighted:
    """mean_std/coefficients of a quadrature rule, in the NLP's calling convention."""

    def __init__(self, weights: np.ndarray) -> None:
        self.weights = weights

    def coefficients(self, values: np.ndarray) -> np.ndarray:
        return values

    def mean_std(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = np.tensordot(self.weights, values, axes=(0, 0))
        variance = np.tensordot(self.weights, (values - mean) ** 2, axes=(0, 0))
        return mean, np.sqrt(variance)


def auto_order_rows(problem: Problem, n_quad: int = 40) -> tuple[list[dict], dict]:
    """`order: auto` on the problem, then every order tried held against exact quadrature
    of the true dynamics at the chosen plan: per order, the error estimate and the true
    error (largest over the quantities of `planning.order.QUANTITIES`, relative to each
    quantity's true spread). Returns the rows and the order-selection section."""
    built, outcome, selection = plan_auto_order(problem)
    control_points = outcome.result.control_points
    power = built.objective.power > 0
    joint = joint_distribution(problem)
    nodes, weights = tensor_gauss(joint, n_quad)
    truth = true_trajectories(built, control_points, joint.to_physical(nodes), built.grid)
    theta = joint.to_physical(nodes)
    clear = environment_of(built.model, built.environment, theta).clearances(Dual(truth.points))
    true_outputs = _TrueOutputs(
        truth.states, truth.tip, clear.wall.value, clear.obstacles.value, truth.torque
    )
    rule = _Weighted(weights)
    exact = quantity_statistics(rule, true_outputs, power, built.joint_limits)
    spread = spreads(rule, true_outputs, power, built.joint_limits)
    rows = []
    for trial in selection.trials:
        p = at_order(problem, trial.order)
        nlp = planning_problem(build(p))
        found = quantity_statistics(
            nlp, nlp.formulation.outputs(control_points), power, built.joint_limits
        )
        errors = relative_changes(found, exact, spread)
        rows.append(
            {
                "order": trial.order,
                "estimate": trial.estimate,
                "loo_error": trial.loo_error,
                "true_error": max(errors.values()),
                "worst_quantity": max(errors, key=errors.get),
            }
        )
    return rows, selection.as_section()


def auto_order_markdown(rows: list[dict], selection: dict, source: str, n_quad: int) -> str:
    lines = [
        "# `order: auto`: the chosen order against exact quadrature",
        "",
        f"Generated by `python -m motionuq.commands.convergence {source} --auto` "
        "(do not edit by hand).",
        "",
        f"Problem `{source}` with `uncertainty.order: auto`, `tolerance: "
        f"{selection['tolerance']:g}`: the orders tried, each one's error estimate (twice "
        "the largest change of an objective or constraint statistic to the next order, "
        "relative to its spread; `motionuq.planning.order`), its pooled LOO error, and the "
        "true error of the same statistics at the chosen plan, against the true dynamics "
        f"on a {n_quad}-point Gauss rule per uncertain parameter.",
        "",
        "| order | error estimate | max LOO | true error | worst quantity |",
        "|---:|---:|---:|---:|:---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['order']} | {row['estimate']:.2e} | {row['loo_error']:.2e} | "
            f"{row['true_error']:.2e} | {row['worst_quantity']} |"
        )
    lines += ["", f"Chosen order: {selection['chosen_order']}.", ""]
    return "\n".join(lines)


def markdown(rows: list[dict], source: str, n_quad: int) -> str:
    lines = [
        "# gPC convergence: tip statistics against exact quadrature",
        "",
        f"Generated by `python -m motionuq.commands.convergence {source}` (do not edit by hand).",
        "",
        f"Problem `{source}`, its default initial plan (what `motionuq simulate` propagates),",
        f"reference: the true dynamics on a {n_quad}-point Gauss rule per uncertain parameter.",
        "Errors: largest over the 101 grid times and both tip coordinates, relative to the",
        "largest reference tip std. LOO: largest leave-one-out error of the state fits.",
        "",
        "| order | n_b | n_cp | tip mean error | tip std error | max LOO |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['order']} | {r['n_b']} | {r['n_cp']} | {r['mean_error']:.2e} | "
            f"{r['std_error']:.2e} | {r['max_loo_error']:.2e} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", nargs="?", default=str(DEFAULT_FILE))
    parser.add_argument("--out", default="docs/gpc-convergence.md")
    parser.add_argument("--quadrature", type=int, default=40)
    parser.add_argument("--max-order", type=int, default=9)
    parser.add_argument(
        "--auto", type=float, metavar="TOLERANCE", default=None,
        help="instead: solve with order: auto at this tolerance and hold every order tried "
        "against quadrature (default output docs/gpc-auto-order.md)",
    )
    args = parser.parse_args()
    if args.auto is not None:
        problem = load_problem(
            args.file, overrides=("uncertainty.order=auto", f"uncertainty.tolerance={args.auto}")
        )
        rows, selection = auto_order_rows(problem, args.quadrature)
        text = auto_order_markdown(rows, selection, args.file, args.quadrature)
        out = "docs/gpc-auto-order.md" if args.out == "docs/gpc-convergence.md" else args.out
    else:
        problem = load_problem(args.file)
        rows = convergence(problem, range(1, args.max_order + 1), args.quadrature)
        text = markdown(rows, args.file, args.quadrature)
        out = args.out
    Path(out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
