"""Build notebooks/01_model.ipynb with nbformat, no outputs: `python notebooks/make_01_model.py`."""

from pathlib import Path

from _build import write_notebook

CELLS = [
    (
        "md",
        """# 01 - The model of the 2PUR-PSR

The closed-form model of `pmplan` (conventions of `MODEL.md`): the mechanism at a pose,
its parasitic motion over the workspace, and the actuator forces along the paper's
trajectory (49), with the independent Lagrange formulation beside the NOC closed form.""",
    ),
    (
        "code",
        """import warnings

import numpy as np
import matplotlib.pyplot as plt

from pmplan import Robot
from pmplan.model.params import PhysicalConsistencyWarning
from pmplan.plotting import plot_forces, plot_mechanism, plot_parasitic
from pmplan.model.lagrange import lagrange_inverse_dynamics
from pmplan.motion.trajectory import paper_trajectory

# show figures inline (the tests run with MPLBACKEND=Agg)
%matplotlib inline

with warnings.catch_warnings():
    warnings.simplefilter("ignore", PhysicalConsistencyWarning)  # the paper's inertias
    robot = Robot.preset("paper")
physical = Robot.preset("physical")
robot""",
    ),
    ("md", "## The mechanism\n\nTwo poses: the workspace centre and the start of (49)."),
    (
        "code",
        """fig = plt.figure(figsize=(11, 5))
for k, eta in enumerate([robot.params.workspace.centre, paper_trajectory(2).eta[0]]):
    pose = robot.inverse_kinematics(eta)
    plot_mechanism(pose, ax=fig.add_subplot(1, 2, k + 1, projection="3d"))
    print(f"eta = {eta}: q = {1e3 * pose.q} mm, P_m = {1e3 * pose.position} mm")""",
    ),
    (
        "md",
        """## Parasitic motion

x = z tan(theta) and y = tan(phi) ((q3 - x) sin(theta) - z cos(theta)) over the
(theta, phi) square at three heights z (black: the zero contour).""",
    ),
    (
        "code",
        """ws = robot.params.workspace
theta = np.linspace(*ws.theta, 41)
phi = np.linspace(*ws.phi, 41)
z_levels = np.array([0.020, 0.050, 0.080])
Z, TH, PH = np.meshgrid(z_levels, theta, phi, indexing="ij")
P = np.asarray(robot.fn.ik(np.stack([Z.ravel(), TH.ravel(), PH.ravel()]))[1])
x, y = P[0].reshape(Z.shape), P[1].reshape(Z.shape)
plot_parasitic(theta, phi, z_levels, x, y)
print(f"|x| <= {1e3 * np.abs(x).max():.2f} mm, |y| <= {1e3 * np.abs(y).max():.2f} mm")""",
    ),
    (
        "md",
        """## Forces along the paper's trajectory (49)

The NOC closed form (`robot.actuation_forces`) and the independent Lagrange formulation
(`pmplan.model.lagrange`), for the paper preset and the physically consistent preset.
The paper reports peaks of about 250 / 190 / 60 N (see `docs/model.md` for the comparison).""",
    ),
    (
        "code",
        """tr = paper_trajectory(501)
f = robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
lag = lagrange_inverse_dynamics(robot.params)
f_lag = np.asarray(lag(tr.eta.T, tr.eta_d.T, tr.eta_dd.T)).T
f_phys = physical.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
q = np.asarray(robot.fn.ik(tr.eta.T)[0]).T
plot_forces(tr.t, f, q, title="paper preset, trajectory (49)", extra={"physical": f_phys})
print("peak |f| paper preset    [N]:", np.round(np.abs(f).max(axis=0), 1))
print("peak |f| physical preset [N]:", np.round(np.abs(f_phys).max(axis=0), 1))
print("static part at t = 0     [N]:", np.round(robot.static_forces(tr.eta[0]), 1))
print(f"max |NOC - Lagrange| = {np.abs(f - f_lag).max():.2e} N")""",
    ),
]


if __name__ == "__main__":
    write_notebook(CELLS, Path(__file__).with_name("01_model.ipynb"))
