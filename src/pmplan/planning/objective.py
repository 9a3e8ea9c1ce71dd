"""Objective terms of a Problem in the NLP's variables, and their normalization.

Integrals use the quadrature weights of the collocation points tau_1..tau_d; peaks are
epigraph variables (a block of the layout) bounding |f_i| / f_ref or |delta| / dref at
every point. Each term is divided by a reference (its value on the initial guess, or
f_ref / dref for the peaks) so that the weights of OBJECTIVE_TERMS compare.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from pmplan.planning.layout import Constraints
from pmplan.planning.problem import Problem

#: Smoothing of |f_i q_i_d| in the energy objective, relative to its scale.
ENERGY_SMOOTHING = 1e-3
#: Deformation objectives keep |compat_det| above this fraction of its start value.
COMPAT_MARGIN = 0.1


@dataclass
class TermContext:
    """What the terms are made of. pts: model outputs at the points (rows, n_pts) [SI];
    wq (N d,): quadrature weights [s] of the collocation points, whose columns among the
    points are qidx (N d,); T: duration [s]; peak, dpeak (1, n_pts): the epigraph
    variables (scaled) at every point (their stage's copy; the objective uses the first),
    or None; f_ref [N], dref [-]: their scales; p_scale: the largest position scale [m];
    compat0: compat_det at the start (deformation objectives only); U (n, N): the jerks
    [SI], hk (N,): the interval lengths [s], jerk_ref (n,): the jerk scale of jerk_l2."""

    pts: dict[str, ca.MX]
    wq: ca.MX
    qidx: list[int]
    T: ca.MX
    peak: ca.MX | None
    dpeak: ca.MX | None
    f_ref: float
    dref: float
    p_scale: float
    compat0: float = 1.0
    U: ca.MX | None = None
    hk: ca.MX | None = None
    jerk_ref: np.ndarray | None = None


def objective_terms(problem: Problem, cons: Constraints, c: TermContext) -> dict[str, ca.MX]:
    """The positive-weight terms of problem.objective [SI units of OBJECTIVE_TERMS];
    adds the epigraph blocks ("force_peak", "deformation_peak") and, for deformation
    objectives, "compat_margin" to cons."""
    obj = problem.objective
    Wf = ca.DM(problem.force_weights)
    fq = c.pts["f"][:, c.qidx]
    terms: dict[str, ca.MX] = {}
    if obj.get("force_l2", 0):
        terms["force_l2"] = ca.dot(c.wq, ca.sum1(Wf * fq**2).T)
    if obj.get("energy", 0):
        p = fq * c.pts["q_d"][:, c.qidx]
        eps = ENERGY_SMOOTHING * c.f_ref * c.p_scale
        terms["energy"] = ca.dot(c.wq, ca.sum1(ca.sqrt(p**2 + eps**2)).T)
    if c.peak is not None:
        f = c.pts["f"] / c.f_ref
        pk = ca.repmat(c.peak, f.shape[0], 1)
        cons.add("force_peak", ca.vertcat(pk - f, pk + f), 0.0, np.inf, "peak >= |f|")
        terms["force_peak"] = c.peak[0, 0] * c.f_ref
    if obj.get("time", 0):
        terms["time"] = c.T
    if obj.get("jerk_l2", 0) and c.U is not None and c.hk is not None and c.jerk_ref is not None:
        # exact for the piecewise-constant jerk: sum_k h_k |u_k / jerk_ref|^2
        terms["jerk_l2"] = ca.dot(c.hk, ca.sum1((ca.DM(1.0 / c.jerk_ref) * c.U) ** 2).T)
    if "delta" in c.pts:
        # Keep the compatibility conditions regular (see pmplan.analysis.reactions: the
        # paper's conditions are singular at some poses): |compat_det| >= margin x start.
        cd0 = c.compat0
        margin = COMPAT_MARGIN * abs(cd0)
        cons.add("compat_margin", np.sign(cd0) * c.pts["compat_det"], margin, np.inf)
        delta = c.pts["delta"]
        if obj.get("deformation_l2", 0):
            terms["deformation_l2"] = ca.dot(c.wq, ca.sum1(delta[:, c.qidx] ** 2).T)
        if c.dpeak is not None:
            dn = delta / c.dref
            dp = ca.repmat(c.dpeak, dn.shape[0], 1)
            cons.add("deformation_peak", ca.vertcat(dp - dn, dp + dn), 0.0, np.inf)
            terms["deformation_peak"] = c.dpeak[0, 0] * c.dref
    return terms


def normalized_objective(
    problem: Problem,
    terms: dict[str, ca.MX],
    values0: np.ndarray,
    fixed_refs: dict[str, float],
) -> tuple[ca.MX, dict[str, float]]:
    """(J, refs): J = sum_i weight_i term_i / ref_i; ref_i: fixed_refs[name] or the term's
    value on the initial guess (values0, in the order of terms), 1 if not positive."""
    refs: dict[str, float] = {}
    J: ca.MX = 0.0 * next(iter(terms.values())) if terms else ca.MX(0.0)  # SX or MX
    for i, name in enumerate(terms):
        ref = float(fixed_refs.get(name, values0[i]))
        ref = ref if np.isfinite(ref) and ref > 0 else 1.0
        refs[name] = ref
        J = J + problem.objective[name] * terms[name] / ref
    return J, refs
