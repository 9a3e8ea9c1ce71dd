"""pmplan: model, optimal control and retiming of lower-mobility parallel manipulators
with parasitic motion: the paper's over-constrained 2PUR-PSR, the 3-PRS, and any
mechanism declared to ``pmplan.mechanisms``.

    import pmplan
    robot = pmplan.Robot.preset("paper")          # or "prs", or a robot file
    result = pmplan.solve(pmplan.load_problem("problems/paper_min_force.toml"))
    timed = pmplan.retime(robot, path, pmplan.RetimeLimits(f_max=300.0))

The packages, bottom up (imports run one way, checked by ``lint-imports``):
``motion`` and ``io`` (motions in eta, file formats), ``mechanisms`` (each mechanism's
declaration, in its own folder), ``model`` (the NOC model of a declared mechanism),
``analysis``;
then ``planning``, ``retiming``, ``crosscheck`` side by side; then ``plotting`` and
``cli``. toppra and exudyn are imported only when a retiming or a cross-check
first runs; matplotlib only by ``pmplan.plotting``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from pmplan.analysis import (
    Deformation,
    DmeMap,
    deformation,
    dme_indices,
    dme_map,
    joint_reactions,
)
from pmplan.control.mpc import MPC, MPCOptions
from pmplan.control.solution import load_result
from pmplan.errors import (
    ConfigError,
    PmplanError,
    PoseError,
    SingularPoseError,
    SolveError,
    UnreachablePoseError,
    VerificationError,
)
from pmplan.io import read_trajectory, write_csv
from pmplan.model import (
    PRESETS,
    KinematicMaps,
    Pose,
    Robot,
    RobotParams,
)
from pmplan.motion import GeometricPath, Trajectory, paper_trajectory, quintic
from pmplan.planning import (
    BoundaryState,
    Horizon,
    Limits,
    Problem,
    Replanner,
    Result,
    TranscriptionOptions,
    Verification,
    VerifyOptions,
    load_problem,
    solve,
)
from pmplan.retiming import RetimeLimits, RetimeResult, retime

try:
    __version__ = version("pmplan")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "PRESETS",
    "BoundaryState",
    "ConfigError",
    "Deformation",
    "DmeMap",
    "GeometricPath",
    "Horizon",
    "KinematicMaps",
    "Limits",
    "MPC",
    "MPCOptions",
    "PmplanError",
    "Pose",
    "PoseError",
    "Problem",
    "Result",
    "RetimeLimits",
    "Replanner",
    "RetimeResult",
    "Robot",
    "RobotParams",
    "SingularPoseError",
    "SolveError",
    "Trajectory",
    "TranscriptionOptions",
    "UnreachablePoseError",
    "Verification",
    "VerificationError",
    "VerifyOptions",
    "__version__",
    "deformation",
    "dme_indices",
    "dme_map",
    "joint_reactions",
    "load_problem",
    "load_result",
    "paper_trajectory",
    "quintic",
    "read_trajectory",
    "retime",
    "solve",
    "write_csv",
]
