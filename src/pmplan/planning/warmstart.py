"""Warm starts: the initial guess of a solve from a previous solution.

A warm start is a previous ``Result`` (in memory), a result directory written by
``pmplan solve`` (its trajectory.csv, and summary.json for the robot), or a trajectory
CSV (columns t, z, theta, phi and, if present, their _d, _dd). When the previous NLP
has the same layout (same transcription, same blocks: a ``Result`` of the same kind of
problem, e.g. after a small change of a boundary pose), its primal and dual solution
are used as they are and IPOPT starts from both (``warm_start_init_point``).
Otherwise the trajectory is sampled at the new mesh (its time axis stretched to the
new duration) and the dependent blocks are recomputed: a primal warm start.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pmplan.errors import ConfigError
from pmplan.io.csvfile import read_trajectory
from pmplan.motion.trajectory import Trajectory
from pmplan.planning import guess as gs
from pmplan.planning.chain import CHAIN, eta_size
from pmplan.planning.problem import Problem
from pmplan.planning.solver import RawSolution

if TYPE_CHECKING:
    from pmplan.planning.transcription import CollocationNLP


@dataclass(frozen=True)
class WarmStart:
    """A guess for a solve. trajectory: on a grid (t [s], eta, eta_d, eta_dd); source:
    where it came from (a file, or "<Result name>"); robot: the robot file it was
    planned for (None: unknown, e.g. a bare CSV); raw: the previous NLP's solution
    (primal and dual), when known."""

    trajectory: Trajectory
    source: str
    robot: str | None = None
    raw: RawSolution | None = None


def from_result(result: Any) -> WarmStart:
    """A WarmStart from a pmplan.planning.result.Result (duck-typed: no import cycle):
    its trajectory, its robot file, its raw solution (None for a loaded Result)."""
    robot = result.robot_file or None
    return WarmStart(result.trajectory, f"<result {result.name}>", robot, result.raw)


def from_path(
    path: str | Path, key: str = "initial_guess", eta_names: tuple[str, ...] | None = None
) -> WarmStart:
    """A WarmStart from a result directory (trajectory.csv, summary.json) or a CSV file.
    key: the option that named the file (for error messages); eta_names: the columns of
    eta (the mechanism's; default z, theta, phi)."""
    names = {} if eta_names is None else {"eta_names": tuple(eta_names)}
    p = Path(path)
    if p.is_dir():
        csv = p / "trajectory.csv"
        if not csv.is_file():
            raise ConfigError(p, key, str(path), "a result directory must hold trajectory.csv")
        robot = None
        summary = p / "summary.json"
        if summary.is_file():
            try:
                robot = json.loads(summary.read_text()).get("robot_file")
            except (OSError, ValueError) as exc:
                raise ConfigError(summary, key, str(path), f"unreadable summary: {exc}") from None
        return WarmStart(read_trajectory(csv, **names), str(csv), robot)
    if not p.is_file():
        raise ConfigError(p, key, str(path), "no such result directory or trajectory file")
    return WarmStart(read_trajectory(p, **names), str(p))


def check_compatible(ws: WarmStart, problem: Problem, key: str = "initial_guess") -> None:
    """ConfigError naming the warm start's file if it cannot start ``problem``: another
    robot, a trajectory that is not a motion of (z, theta, phi), or a path problem
    without the previous NLP's own solution."""
    mine = str(Path(problem.robot.params.source).resolve())
    if ws.robot is not None and str(Path(ws.robot).resolve()) != mine:
        raise ConfigError(
            ws.source, key, ws.robot, f"planned for another robot (the problem's: {mine})"
        )
    tr = ws.trajectory
    mech = problem.robot.mechanism
    if tr.eta.ndim != 2 or tr.eta.shape[1] != mech.n or tr.t.size < 2:
        names = ", ".join(mech.eta_names)
        raise ConfigError(ws.source, key, tr.eta.shape, f"expected a motion of ({names})")
    if problem.path is not None and ws.raw is None:
        raise ConfigError(
            ws.source,
            key,
            "path",
            "a path problem warm-starts from a Result of the same problem only",
        )


def start_point(
    nlp: CollocationNLP, ws: WarmStart
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(x0, lam_x0, lam_g0) for nlp.solve. With the previous NLP's solution of the same
    layout: its primal (if the duration agrees; else the trajectory sampled at the mesh)
    and its multipliers; without: the sampled trajectory alone. Either way the chain is
    replaced by the piecewise-constant-jerk motion between the new boundary states whose
    jerks are nearest to the guess's, within the jerk limit (``guess.chain_motion``: the
    dynamics hold exactly), and the dependent blocks are recomputed."""
    raw = ws.raw
    same = raw is not None and raw.signature == nlp.signature() and raw.w.size == nlp.n_variables
    if nlp.problem.path is not None:
        if not same or raw is None:
            why = "a path problem warm-starts from a Result of the same transcription only"
            raise ConfigError(ws.source, "initial_guess", "path", why)
        return raw.w, raw.lam_x, raw.lam_g
    x0 = sampled_guess(nlp, ws.trajectory)
    if same and raw is not None and _duration(nlp, raw.w) == _duration(nlp, x0):
        x0 = raw.w.copy()
    move_to_boundaries(nlp, x0)
    if same and raw is not None:
        return x0, raw.lam_x, raw.lam_g
    return x0, None, None


def _duration(nlp: CollocationNLP, w: np.ndarray) -> float:
    """The duration [s] of the decision vector w."""
    return float(np.asarray(nlp.unpack(w)[0]).ravel()[0])


def move_to_boundaries(nlp: CollocationNLP, x0: np.ndarray) -> None:
    """Replace x0's chain (in place) by the motion between the new boundary states whose
    jerks are nearest to x0's within the jerk limit, integrated exactly
    (``guess.chain_motion``: the dynamics hold); recompute Y, peak, dpeak."""
    problem, lay, sc = nlp.problem, nlp.layout, nlp.scales
    N = problem.transcription.intervals
    U = lay.get(x0, "U") * sc.u[:, None]
    x_start, x_final = gs.boundary_states(problem)
    u_max = gs.jerk_limit(problem, eta_size(problem))
    X, U = gs.chain_motion(x_start, x_final, _duration(nlp, x0), N, nlp.tau, u_max, u_ref=U)
    lo, hi = gs.state_bounds(problem)
    X = np.clip(X, lo[:, None, None], hi[:, None, None])
    lay.put(x0, "X", gs.states_to_block(X) / sc.x[:, None])
    lay.put(x0, "X_end", (x_final / sc.x)[:, None])
    lay.put(x0, "U", U / sc.u[:, None])
    gs.complete_guess(lay, x0, nlp.grid, nlp.chain, sc)
    np.clip(x0, nlp.lbx, nlp.ubx, out=x0)


def sampled_guess(nlp: CollocationNLP, tr: Trajectory) -> np.ndarray:
    """x0 (n_variables,): tr sampled at the mesh points, its time axis stretched to the
    problem's duration (a free one: tr's, within the bounds); jerks from the sampled
    accelerations; the dependent blocks recomputed."""
    problem, lay, sc = nlp.problem, nlp.layout, nlp.scales
    N = problem.transcription.intervals
    hz = problem.horizon
    T_old = float(tr.t[-1] - tr.t[0])
    n = problem.robot.mechanism.n
    T = float(np.clip(T_old, hz.lower, hz.upper)) if hz.free else float(hz.duration or T_old)
    c = T_old / T  # new time -> old time
    x0 = lay.vector()
    if "H" in lay:
        lay.put(x0, "H", T / sc.T_ref)
    if "design" in lay:  # the design parameters start where the built guess does
        lay.put(x0, "design", lay.get(nlp.x0, "design"))

    def sample(times: np.ndarray) -> np.ndarray:
        """The chain state (CHAIN n, len(times)) at new times [s]."""
        t_old = tr.t[0] + np.clip(times * c, 0.0, T_old)
        cols = [np.interp(t_old, tr.t, tr.eta[:, i]) for i in range(n)]
        cols += [c * np.interp(t_old, tr.t, tr.eta_d[:, i]) for i in range(n)]
        cols += [c**2 * np.interp(t_old, tr.t, tr.eta_dd[:, i]) for i in range(n)]
        return np.vstack(cols)

    h = T / N
    times = (np.arange(N)[:, None] + nlp.tau[None, :]) * h  # (N, d+1)
    X = sample(times.ravel()).reshape(CHAIN * n, N, -1)
    x_start, x_final = gs.boundary_states(problem)
    X[:, 0, 0] = x_start
    lo, hi = gs.state_bounds(problem)
    X = np.clip(X, lo[:, None, None], hi[:, None, None])
    lay.put(x0, "X", gs.states_to_block(X) / sc.x[:, None])
    lay.put(x0, "X_end", (x_final / sc.x)[:, None])
    acc = sample(np.arange(N + 1) * h)[2 * n : CHAIN * n]
    u_max = gs.jerk_limit(problem, n)
    U = np.clip(np.diff(acc, axis=1) / h, -u_max[:, None], u_max[:, None])
    lay.put(x0, "U", U / sc.u[:, None])
    gs.complete_guess(lay, x0, nlp.grid, nlp.chain, sc)
    return np.clip(x0, nlp.lbx, nlp.ubx)
