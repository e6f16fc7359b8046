# %% [markdown]
# # The paper problem through the Python API
#
# A notebook-style script (cells `# %%`: VS Code, Spyder and jupytext open it as a
# notebook): the paper's uncertain-effort design solved, certified on the true dynamics
# and plotted with `import motionuq as mq` alone, no CLI.
#
#     python docs/api_notebook.py [OUT_DIR] [SAMPLES]
#
# OUT_DIR (default `results/api-notebook`) receives the result file and the figures;
# SAMPLES is the number of random systems certify draws (default 2,000, the CLI's; the
# test suite runs this script with 200, `tests/test_docs_api.py`). The solve is the full
# paper problem (gPC order 5, 12 control points, 101 grid times): a few seconds.

# %%
import sys
from pathlib import Path

import motionuq as mq

try:
    ROOT = Path(__file__).resolve().parents[1]
except NameError:  # a notebook kernel has no __file__: run it from docs/
    ROOT = Path.cwd().parent
OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "api-notebook"
SAMPLES = int(sys.argv[2]) if len(sys.argv) > 2 else 2000

problem = mq.load_problem(ROOT / "configs" / "paper" / "uncertain-effort.yaml")
print(f"{problem.name}: {problem.n_joints} joints, uncertain "
      f"{', '.join(problem.uncertainty.paths)}, gPC order {problem.uncertainty.order}")

# %% [markdown]
# ## Solve
# Minimum expected effort under sigma constraints (mean - 1 std clear of the obstacle and
# the wall), warm-started from the deterministic optimum as in the paper.

# %%
result = mq.solve(problem)
terms = result.objective
tip_std = result.statistics.terminal_error_std
print(f"status {result.status}: effort {terms.effort:.2f} N^2 m^2, terminal variance "
      f"{terms.terminal_variance:.5f} m^2, terminal tip-error std {tip_std} m, "
      f"max violation {result.max_violation:.3g}")

# %% [markdown]
# ## Certify on the true dynamics
# Random systems over the whole support of the payload mass, each integrated on a grid
# ten times finer than the plan's: the share that breaks a constraint, with its 95 %
# Clopper-Pearson interval. A sigma design is expected to be broken by a share of them.

# %%
certification = mq.certify(result, samples=SAMPLES)
low, high = certification.share_violating_random_low, certification.share_violating_random_high
print(f"{certification.random_systems} random systems: share breaking a constraint "
      f"{certification.share_violating_random:.4f} (95 % interval [{low:.4f}, {high:.4f}]), "
      f"worst by {certification.worst_violation:.4g} m")

# %% [markdown]
# ## Plot and save
# The figures `motionuq solve` draws (joint angles, tip with its band, the workspace with
# the std ellipses, the torques) and the result file (`motionuq show` reads it).

# %%
figures = result.plot(OUT)
path = result.save(OUT / f"{result.name}.h5")
for written in [*figures, path]:
    print(f"wrote {written}")
