"""Generated C of the model: a standalone library for a controller (no Python at run time).

    lib = generate(robot, "build/paper_c")      # sources, header, Makefile, reference data
    build(lib)                                   # make (system cc, -O3): libpmplan_model.a

The library evaluates, for one state (eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd
[m/s^2, rad/s^2]): the inverse kinematics q(eta) [m] with the platform position P [m],
rotation R and det J_q; the actuator velocities q_d = J_q eta_d [m/s] and accelerations
q_dd = J_q eta_dd + J_q_d eta_d [m/s^2]; the inverse dynamics f [N]; the joint reactions
(wrenches (6, 9) [N; N m], deflection [m], twist [rad], compat_det [-]). The C is CasADi's
code generation of the robot's own Functions (``robot.fn``, ``reaction_functions``), so it
computes the same expression graph as the Python model; ``pmplan_model.h`` documents the
signatures and units. ``reference.txt`` holds seeded states with the Python model's
outputs, and ``make check`` compiles ``pmplan_check.c`` and compares (1e-12 relative).
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from pmplan.analysis.reactions import COMPATIBILITY, reaction_functions
from pmplan.errors import ConfigError
from pmplan.model.robot import Robot

__all__ = [
    "CHECK_TOL_REL",
    "CodegenLibrary",
    "GROUPS",
    "build",
    "codegen_functions",
    "generate",
    "reference_rows",
    "run_check",
    "write_reference",
]

#: The C outputs equal the Python model's to this relative error (infinity norm per group).
CHECK_TOL_REL = 1e-12
#: Output groups of one state, in the order of reference.txt: name -> length.
GROUPS: dict[str, int] = {
    "q": 3,
    "P": 3,
    "R": 9,
    "det_Jq": 1,
    "q_d": 3,
    "q_dd": 3,
    "f": 3,
    "W": 54,
    "deflection": 2,
    "twist": 2,
    "compat_det": 1,
}
_SRC = Path(__file__).with_name("c")


@dataclass(frozen=True)
class CodegenLibrary:
    """A generated library: its directory and what it was generated from.

    out: the directory; robot: the robot file; compatibility: of the joint reactions;
    n_instructions: CasADi's algorithm size of each generated Function.
    """

    out: Path
    robot: str
    compatibility: str
    n_instructions: dict[str, int]


def codegen_functions(robot: Robot, compatibility: str = "paper") -> list[ca.Function]:
    """The four Functions that are generated, named pmplan_cg_<name> (SX, one state).

    kinematics: eta -> q, P, R (3, 3), det_Jq; rates: (eta, eta_d, eta_dd) -> q_d, q_dd;
    inverse_dynamics: (eta, eta_d, eta_dd) -> f; reactions: (eta, eta_d, eta_dd) -> W (6, 9),
    deflection (2,), twist (2,), compat_det.
    """
    fn = robot.fn
    eta, eta_d, eta_dd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    ik = fn.ik(eta=eta)
    maps = fn.maps(eta=eta, eta_d=eta_d)
    q_d = maps["J_q"] @ eta_d
    q_dd = maps["J_q"] @ eta_dd + maps["J_q_d"] @ eta_d
    rx = reaction_functions(robot, compatibility).reactions(eta=eta, eta_d=eta_d, eta_dd=eta_dd)
    EDA = ["eta", "eta_d", "eta_dd"]
    return [
        ca.Function(
            "pmplan_cg_kinematics",
            [eta],
            ca.cse([ik["q"], ik["P"], ik["R"], ik["det_Jq"]]),
            ["eta"],
            ["q", "P", "R", "det_Jq"],
        ),
        ca.Function(
            "pmplan_cg_rates", [eta, eta_d, eta_dd], ca.cse([q_d, q_dd]), EDA, ["q_d", "q_dd"]
        ),
        ca.Function(
            "pmplan_cg_inverse_dynamics",
            [eta, eta_d, eta_dd],
            ca.cse([fn.inverse_dynamics(eta, eta_d, eta_dd)]),
            EDA,
            ["f"],
        ),
        ca.Function(
            "pmplan_cg_reactions",
            [eta, eta_d, eta_dd],
            ca.cse([rx["W"], rx["deflection"], rx["twist"], rx["compat_det"]]),
            EDA,
            ["W", "deflection", "twist", "compat_det"],
        ),
    ]


def reference_rows(
    robot: Robot,
    eta: np.ndarray,
    eta_d: np.ndarray,
    eta_dd: np.ndarray,
    compatibility: str = "paper",
) -> np.ndarray:
    """(n, 9 + 84): the inputs eta, eta_d, eta_dd, then the Python model's outputs in the
    order of GROUPS (matrices column-major, as in the C), for (n, 3) states.

    The outputs come from the model's Functions (robot.fn, reaction_functions), the same
    ones ``pmplan.joint_reactions`` and ``Robot.actuation_forces`` evaluate.
    """
    e, ed, edd = (np.atleast_2d(np.asarray(a, float)) for a in (eta, eta_d, eta_dd))
    n = e.shape[0]
    fn = robot.fn
    q, P, R, _, _, det = (np.asarray(v) for v in fn.ik(e.T))
    maps = fn.maps(e.T, ed.T)
    J, J_d = (np.asarray(maps[i]).reshape(3, n, 3).transpose(1, 0, 2) for i in (1, 6))
    q_d = np.einsum("nij,nj->ni", J, ed)
    q_dd = np.einsum("nij,nj->ni", J, edd) + np.einsum("nij,nj->ni", J_d, ed)
    f = np.asarray(fn.inverse_dynamics(e.T, ed.T, edd.T)).T
    rx = reaction_functions(robot, compatibility).reactions(eta=e.T, eta_d=ed.T, eta_dd=edd.T)
    W, dfl, tw, cdet = (np.asarray(rx[k]) for k in ("W", "deflection", "twist", "compat_det"))
    # (3, 3n) / (6, 9n) horizontally stacked blocks -> per state column-major vectors
    R_cm = R.reshape(3, n, 3).transpose(1, 2, 0).reshape(n, 9)
    W_cm = W.reshape(6, n, 9).transpose(1, 2, 0).reshape(n, 54)
    cols = [e, ed, edd, q.T, P.T, R_cm, det.reshape(n, 1), q_d, q_dd, f, W_cm]
    cols += [dfl.T, tw.T, cdet.reshape(n, 1)]
    return np.hstack(cols)


def write_reference(path: Path, rows: np.ndarray, label: str) -> None:
    """reference.txt: a comment, the number of states, then one row per state (%.17g)."""
    layout = " ".join(f"{k}({v})" for k, v in GROUPS.items())
    lines = [
        f"# pmplan reference states ({label}): eta(3) eta_d(3) eta_dd(3) then {layout}",
        f"{rows.shape[0]} {rows.shape[1]}",
    ]
    lines += [" ".join(f"{v:.17g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def generate(
    robot: Robot,
    out: str | Path,
    compatibility: str = "paper",
    n_reference: int = 100,
    seed: int = 0,
) -> CodegenLibrary:
    """Write the library's sources into ``out`` (which must exist): the CasADi-generated
    pmplan_model_gen.c/.h, the public pmplan_model.h and pmplan_model.c, pmplan_check.c,
    pmplan_bench.c, a Makefile, README.md and reference.txt (n_reference seeded states
    in the robot's workspace box, rates of the paper trajectory's size, seed ``seed``).
    """
    if compatibility not in COMPATIBILITY:
        raise ConfigError("--compatibility", "compatibility", compatibility, "unknown")
    out = Path(out)
    fns = codegen_functions(robot, compatibility)
    cg = ca.CodeGenerator("pmplan_model_gen.c", {"with_header": True})
    for f in fns:
        cg.add(f)
    cg.generate(str(out) + "/")
    sizes = {f.name(): (f.sz_w(), f.sz_iw(), f.sz_arg(), f.sz_res()) for f in fns}
    defines = [
        f"#define {name.upper()}_SZ_{kind} {value}"
        for name, szs in sizes.items()
        for kind, value in zip(("W", "IW", "ARG", "RES"), szs, strict=True)
    ]
    (out / "pmplan_sizes.h").write_text(
        "/* Work sizes of the generated functions (written by pmplan codegen). */\n"
        "#ifndef PMPLAN_SIZES_H\n#define PMPLAN_SIZES_H\n" + "\n".join(defines) + "\n#endif\n"
    )
    for name in ("pmplan_model.h", "pmplan_model.c", "pmplan_check.c", "pmplan_bench.c"):
        (out / name).write_text((_SRC / name).read_text())
    (out / "Makefile").write_text((_SRC / "Makefile").read_text())
    readme = (_SRC / "README.md").read_text()
    (out / "README.md").write_text(
        readme.format(robot=robot.params.source, compatibility=compatibility)
    )
    eta, eta_d, eta_dd = _seeded_states(robot, n_reference, seed)
    write_reference(
        out / "reference.txt",
        reference_rows(robot, eta, eta_d, eta_dd, compatibility),
        f"robot {robot.params.name}, seed {seed}",
    )
    return CodegenLibrary(
        out=out,
        robot=str(robot.params.source),
        compatibility=compatibility,
        n_instructions={f.name(): f.n_instructions() for f in fns},
    )


#: Rates of the paper trajectory's size for the reference states [m/s, rad/s], [m/s^2, rad/s^2].
_SCALE_D = np.array([0.2, 1.3, 1.3])
_SCALE_DD = np.array([1.5, 10.0, 10.0])


def _seeded_states(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eta, eta_d, eta_dd) (n, 3) each: regular poses uniform in the workspace box
    (det J_q away from zero: rcond >= 1e-3), normal rates of (49)'s size."""
    rng = np.random.default_rng(seed)
    ws = robot.params.workspace
    l3 = robot.params.geometry.l3
    cand = rng.uniform(ws.lower, ws.upper, size=(20 * n, 3))
    root_args = np.asarray(robot.fn.ik(cand.T)[3]).T
    J = np.asarray(robot.fn.maps(cand.T, np.zeros((3, len(cand))))[1])
    J = J.reshape(3, -1, 3).transpose(1, 0, 2) * np.array([1.0, 1.0 / l3, 1.0 / l3])
    ok = np.all(root_args > 0, axis=1) & np.all(np.isfinite(J), axis=(1, 2))
    rcond = np.zeros(len(cand))
    rcond[ok] = 1.0 / np.linalg.cond(J[ok])
    eta = cand[rcond >= 1e-3][:n]
    m = len(eta)
    return eta, rng.normal(size=(m, 3)) * _SCALE_D, rng.normal(size=(m, 3)) * _SCALE_DD


def build(out: str | Path, target: str = "all") -> str:
    """Run ``make -C out target`` with the system compiler; its output (CalledProcessError
    if it fails)."""
    res = subprocess.run(
        ["make", "-s", "-C", str(out), target], check=True, capture_output=True, text=True
    )
    return res.stdout


def run_check(out: str | Path, reference: str | Path | None = None) -> dict[str, float]:
    """Build and run the C check program on reference.txt (or ``reference``): the largest
    relative error of each output group (the program fails above CHECK_TOL_REL)."""
    out = Path(out)
    build(out, "pmplan_check")
    ref = str(reference) if reference is not None else str(out / "reference.txt")
    res = subprocess.run(
        [str(out / "pmplan_check"), ref, repr(CHECK_TOL_REL)], capture_output=True, text=True
    )
    errors = {}
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "group":
            errors[parts[1]] = float(parts[2])
    if res.returncode != 0:
        raise RuntimeError(f"pmplan_check failed ({res.returncode}): {res.stdout}{res.stderr}")
    return errors
