"""docs/gpc-convergence.md is what its command computes today.

`python -m motionuq.commands.convergence configs/paper/uncertain-effort.yaml` writes the
table from `convergence(problem, range(1, 10), 40)`; here the same rows are recomputed
(the whole study takes ~0.6 s) and every number compared with the committed file to the
3 significant digits it prints.
"""

from __future__ import annotations

import re

from tests_support import PAPER, ROOT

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


def test_the_convergence_table_is_reproduced():
    committed = _committed_rows()
    assert sorted(committed) == list(range(1, 10))
    rows = convergence(load_problem(PAPER), range(1, 10), n_quad=40)
    for row in rows:
        printed = (
            str(row["n_b"]),
            str(row["n_cp"]),
            f"{row['mean_error']:.2e}",
            f"{row['std_error']:.2e}",
            f"{row['max_loo_error']:.2e}",
        )
        assert printed == committed[row["order"]], (row["order"], printed)
