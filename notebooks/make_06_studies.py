"""Build notebooks/06_studies.ipynb with nbformat, no outputs.

python notebooks/make_06_studies.py
"""

from pathlib import Path

from _build import write_notebook

CELLS = [
    (
        "md",
        """# 06 - Design studies: sweeps of robot parameters on Dask

A study file (`studies/README.md`) names a base robot, the robot-file keys to vary with
their ranges, how to sample them (grid, Latin hypercube or Sobol, seeded) and the figures
to compute per design. `pmplan sweep STUDY.toml --out DIR` runs it on dask.distributed;
here the same runner is called from Python on a fast variant of the shipped study
`studies/link_lengths.toml` (its minimum-time solve per design left out to keep the
notebook quick).""",
    ),
    (
        "code",
        """import tempfile
import warnings
from pathlib import Path

import numpy as np
import matplotlib.pyplot as plt

from pmplan.design import designs, load_study
from pmplan.design.outputs import pareto_front, table_columns_dict, write_outputs
from pmplan.design.runner import run_sweep
from pmplan.model.params import PhysicalConsistencyWarning
from pmplan.plotting import plot_pareto

%matplotlib inline
warnings.simplefilter("ignore", PhysicalConsistencyWarning)  # the paper's inertias

text = Path("../studies/link_lengths.toml").read_text()
text = text.replace('problems = ["../problems/paper_min_time.toml"]', "problems = []")
text = text.replace('"paper_min_time.duration_s"', '"traj_force_l2_N2s"')
work = Path(tempfile.mkdtemp())
(work / "study.toml").write_text(text)
study = load_study(work / "study.toml")
D = designs(study)
print(study.method, study.samples, "designs of", study.keys)
print("first designs [m]:\\n", np.round(D[:4], 5))""",
    ),
    (
        "md",
        """## The sweep

Two worker processes with one thread each (IPOPT and MUMPS are not thread-safe). Each
worker builds the model symbolic in l1..l4 once and then receives only parameter
vectors; rows stream to Parquet parts as designs finish.""",
    ),
    (
        "code",
        """report = run_sweep(study, work / "out", workers=2, progress=False)
summary = write_outputs(study, report)
t = table_columns_dict(report.table)
print(f"{report.ok} ok, {report.failed} failed, {report.tasks_wall_s:.1f} s of tasks "
      f"on {report.workers} workers")
for c in ("singularity_free_fraction", "w_T_mean", "static_f_max_N", "traj_force_l2_N2s"):
    print(f"{c:26s} {t[c].min():10.4g} .. {t[c].max():10.4g}")""",
    ),
    (
        "md",
        """## The Pareto front

Largest singularity-free share of the box, lowest static force envelope, lowest
∫fᵀf dt along (49). The non-dominated designs are also written as robot files
(`pareto/design_<id>.toml`) that `pmplan solve` takes.""",
    ),
    (
        "code",
        """front = pareto_front(study, report.table)
fig = plot_pareto(front.columns, front.values, front.ok, front.front, front.maximize,
                  title=study.name)
print("non-dominated designs:", summary["pareto"]["design_ids"])
print("robot files:", summary["pareto"]["robot_files"][:3], "...")""",
    ),
    (
        "md",
        """## Co-design (not built yet)

Making l1..l4 decision variables of the OCP needs the planner's point function to take
the parameter vector as an input (the model is already symbolic in it: the parametric
Functions used above), the parameters in the NLP's variable layout with their bounds,
and the verification re-run on the optimal robot. The transcription is being
restructured; the sweep above is the reference such a co-design run will be checked
against.""",
    ),
]


if __name__ == "__main__":
    write_notebook(CELLS, Path(__file__).with_name("06_studies.ipynb"))
