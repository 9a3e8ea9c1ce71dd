"""fatrop's run: the NLP in the stage order of ``pmplan.planning.stages``, its options
(pmplan's IPOPT defaults where fatrop has them, FATROP_DEFAULTS, the user's), results
back in the NLP's order."""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from pmplan.planning.solver import SolverOutput
from pmplan.planning.solver_options import FATROP_DEFAULTS, FATROP_SHARED, IPOPT_DEFAULTS

__all__ = ["run_fatrop"]


def run_fatrop(
    nlp: dict[str, ca.MX],
    order: Any,
    user: dict[str, Any],
    verbose: bool,
    bounds: dict[str, np.ndarray],
    x0: np.ndarray,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
) -> SolverOutput:
    """Solve ``nlp`` with fatrop in the stage order ``order`` (pmplan.planning.stages),
    pmplan's IPOPT defaults where fatrop has the option and its fatrop defaults
    (FATROP_DEFAULTS), then the user's options (fatrop's own, checked at load); results
    in the original order."""
    from pmplan.planning.stages import staged_nlp

    fopts: dict[str, Any] = {k: v for k, v in IPOPT_DEFAULTS.items() if k in FATROP_SHARED}
    fopts.update(FATROP_DEFAULTS)
    fopts.update(user)  # fatrop's own options, checked at load (solver_options)
    fopts["print_level"] = 5 if verbose else 0
    warm = lam_x0 is not None and lam_g0 is not None
    if warm:
        fopts.update(warm_start_init_point=True, mu_init=1e-6)
    opts = {"structure_detection": "manual", "N": order.N, "nx": order.nx, "nu": order.nu,
            "ng": order.ng, "fatrop": fopts, "print_time": False}  # fmt: skip
    solver = ca.nlpsol("pmplan_ocp_fatrop", "fatrop", staged_nlp(nlp, order), opts)
    p, gp = order.perm, order.gperm
    args: dict[str, Any] = dict(x0=x0[p], lbx=bounds["lbx"][p], ubx=bounds["ubx"][p],
                                lbg=bounds["lbg"][gp], ubg=bounds["ubg"][gp])  # fmt: skip
    if warm and lam_x0 is not None and lam_g0 is not None:
        args.update(lam_x0=lam_x0[p], lam_g0=lam_g0[gp])
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        sol = solver(**args)
    except RuntimeError as exc:  # fatrop raises where IPOPT returns a status
        return SolverOutput.raised(x0, gp.size, f"fatrop error: {str(exc)[-200:]}", t0)
    elapsed = time.perf_counter() - t0
    stats = dict(solver.stats())
    stats["t_proc_solve"] = time.process_time() - c0
    fat = stats.get("fatrop", {})
    if isinstance(fat, dict):
        stats["t_proc_fatrop_linear_algebra"] = float(fat.get("compute_sd_time", np.nan))
        flag = fat.get("return_flag", "?")
        ok = bool(stats.get("success", False))
        stats["return_status"] = "Solve_Succeeded" if ok else f"fatrop return flag {flag}"
    x, lx, lg = (np.zeros(p.size), np.zeros(p.size), np.zeros(gp.size))
    x[p] = np.asarray(sol["x"]).ravel()
    lx[p] = np.asarray(sol["lam_x"]).ravel()
    lg[gp] = np.asarray(sol["lam_g"]).ravel()
    return SolverOutput(x, lx, lg, float(sol["f"]), stats, elapsed)
