"""Progress of a solve: a callback after every solver iteration, and a concise printer.

    from pmplan.planning.progress import ProgressPrinter
    result = pmplan.solve(problem, progress=ProgressPrinter(every=10))
    result = pmplan.solve(problem, progress=lambda info: history.append(info))

``pmplan.solve(problem, progress=fn)`` calls ``fn(IterationInfo)`` after each
iteration (iteration 0 is the initial point): IPOPT's and sqpmethod's through CasADi's
nlpsol ``iteration_callback`` (a ``casadi.Callback`` their iterations drive), the
condensed SQP's from its own loop; fatrop does not call it. The objective and the
violation are those of the NLP as the solver sees it (variables, constraints and
objective scaled by the transcription).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

import casadi as ca
import numpy as np

__all__ = ["IterationInfo", "ProgressCallback", "ProgressPrinter", "iteration_callback_options"]


@dataclass(frozen=True)
class IterationInfo:
    """One IPOPT iterate.

    iteration: IPOPT's iteration count (0: the initial point); objective: the scaled
    NLP's objective [-]; violation: the largest violation of a constraint bound
    (lbg <= g <= ubg) or a variable bound (lbx <= x <= ubx) of the scaled NLP [-];
    elapsed: wall time since the solver was created [s].
    """

    iteration: int
    objective: float
    violation: float
    elapsed: float


#: What ``pmplan.solve(progress=...)`` calls after every iteration.
ProgressCallback = Callable[[IterationInfo], None]


class ProgressPrinter:
    """A ProgressCallback printing one line every ``every`` iterations to ``stream``
    (default sys.stdout, looked up at each call):

        iter   40  objective  1.31377e+00  violation 2.3e-09  elapsed 0.84 s
    """

    def __init__(self, every: int = 10, stream: TextIO | None = None):
        if every < 1:
            raise ValueError(f"every: expected a positive number of iterations, got {every}")
        self.every = every
        self.stream = stream

    @staticmethod
    def format(info: IterationInfo) -> str:
        """The line for one iterate (no newline)."""
        return (
            f"iter {info.iteration:4d}  objective {info.objective: .5e}  "
            f"violation {info.violation:.1e}  elapsed {info.elapsed:.2f} s"
        )

    def __call__(self, info: IterationInfo) -> None:
        if info.iteration % self.every == 0:
            print(self.format(info), file=self.stream or sys.stdout, flush=True)


class _IterationCallback(ca.Callback):
    """nlpsol's iteration_callback: inputs are nlpsol's outputs (x, f, g, lam_x, lam_g,
    lam_p) at the current iterate; returns 0 (continue)."""

    def __init__(self, progress: ProgressCallback, bounds: dict[str, np.ndarray], n_p: int):
        ca.Callback.__init__(self)
        self.progress = progress
        self.lbx, self.ubx = bounds["lbx"], bounds["ubx"]
        self.lbg, self.ubg = bounds["lbg"], bounds["ubg"]
        self.sizes = {
            "x": self.lbx.size,
            "lam_x": self.lbx.size,
            "g": self.lbg.size,
            "lam_g": self.lbg.size,
            "f": 1,
            "lam_p": n_p,
        }
        self.iteration = 0
        self.t0 = time.perf_counter()
        self.construct("pmplan_progress", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        x = np.asarray(arg[0]).ravel()
        g = np.asarray(arg[2]).ravel()
        viol = 0.0
        for v, lo, hi in ((g, self.lbg, self.ubg), (x, self.lbx, self.ubx)):
            if v.size:
                viol = max(viol, float(np.max(np.maximum(lo - v, v - hi), initial=0.0)))
        info = IterationInfo(
            self.iteration, float(arg[1]), max(viol, 0.0), time.perf_counter() - self.t0
        )
        self.iteration += 1
        self.progress(info)
        return [ca.DM(0)]


def iteration_callback_options(
    progress: ProgressCallback,
    nlp: dict[str, Any],
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
) -> dict[str, Any]:
    """nlpsol options that call ``progress(IterationInfo)`` after every IPOPT iteration.

    nlp: the NLP dict given to nlpsol (for the size of its parameter p); lbx, ubx (n_x,)
    and lbg, ubg (n_g,): the bounds the solve uses (for the violation). Keep the
    returned dict alive while the solver runs (it holds the Callback).
    """
    p = nlp.get("p")
    n_p = 0 if p is None else int(p.numel())
    bounds = {
        k: np.asarray(v, dtype=float).ravel()
        for k, v in (("lbx", lbx), ("ubx", ubx), ("lbg", lbg), ("ubg", ubg))
    }
    return {"iteration_callback": _IterationCallback(progress, bounds, n_p)}
