"""docs/gpc-convergence.md is what its command computes today.

`python -m motionuq.commands.convergence configs/paper/uncertain-effort.yaml` writes the
table from `convergence(problem, range(1, 10), 40)`; here the same rows are recomputed
(the whole study takes ~0.6 s) and every number compared with the committed file to the
3 significant digits it prints: within half a unit of the third digit, plus a rounding
allowance, so that a value printed at a digit's edge does not depend on its last bits.
"""

from __future__ import annotations

import re

from tests_support import PAPER, ROOT, rounding_tolerance

from motionuq.commands.convergence import convergence
from motionuq.spec import load_problem

DOC = ROOT / "docs" / "gpc-convergence.md"
ROW = re.compile(r"^\| (\d+) \| (\d+) \| (\d+) \| (\S+) \| (\S+) \| (\S+) \|$")


def _committed_rows() -> dict[int, tuple[str, ...]]:
    rows = {}
    for line in DOC.read_text().splitlines():
        match = ROW.match(line)
        if match:
            rows[int(match.group(1))] = match.groups()[1:]
    return rows


# rounding: the tip errors are max|statistic - reference| / scale, statistics of the tip
# (<= 2 m: two 1 m links) over scale = the largest reference tip std (0.72 m): their last
# bits move with the integrations' rounding, u x steps (duration / 200, 12 DOP853 stages)
# x the operands' size 2 m / 0.72 m. The LOO error's relative rounding is at most 6e-11 on
# these states (test_loo's `_agreement`): 1e-10 relative.
TIP_ERROR_ROUNDING = rounding_tolerance(2.0 / 0.72, 200 * 12)
LOO_RELATIVE_ROUNDING = 1e-10


def _printed_as(value: float, text: str, allowance: float) -> bool:
    """`value` rounds to `text` (a '%.2e' number): within half a unit of its last digit,
    plus the value's rounding `allowance`."""
    half_unit = 0.5 * 10.0 ** (int(text.split("e")[1]) - 2)
    return abs(value - float(text)) <= half_unit + allowance


def test_the_convergence_table_is_reproduced():
    committed = _committed_rows()
    assert sorted(committed) == list(range(1, 10))
    rows = convergence(load_problem(PAPER), range(1, 10), n_quad=40)
    for row in rows:
        n_b, n_cp, *numbers = committed[row["order"]]
        # exact: integer counts.
        assert (str(row["n_b"]), str(row["n_cp"])) == (n_b, n_cp), row
        allowances = {
            "mean_error": TIP_ERROR_ROUNDING,
            "std_error": TIP_ERROR_ROUNDING,
            "max_loo_error": LOO_RELATIVE_ROUNDING * row["max_loo_error"],
        }
        for (key, allowance), text in zip(allowances.items(), numbers, strict=True):
            assert _printed_as(row[key], text, allowance), (row["order"], key, row[key], text)
