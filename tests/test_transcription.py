"""The transcription's hand-assembled derivatives against CasADi's own, and the
compiled Functions against the originals."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from pmplan.model.params import PhysicalConsistencyWarning
from pmplan.planning.compiled import compiled
from pmplan.planning.problem_file import load_problem
from pmplan.planning.transcription import build

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: relative agreement of two exact derivative computations
RTOL = 1e-9

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


@pytest.mark.parametrize("name", ["paper_min_force", "paper_min_time", "paper_path_time_optimal"])
def test_jac_g_and_hess_lag_equal_casadis_derivatives(monkeypatch, name):
    # Without compiling, the lifted model is an SX Function CasADi can differentiate twice.
    monkeypatch.setenv("PMPLAN_NO_COMPILE", "1")
    problem = load_problem(PROBLEMS / f"{name}.toml")
    problem = dataclasses.replace(
        problem, transcription=dataclasses.replace(problem.transcription, intervals=4)
    )
    nlp = build(problem)
    w, f, g = nlp.nlp["x"], nlp.nlp["f"], nlp.nlp["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    ref_hess = ca.Function(
        "ref", [w, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), w)[0])]
    )
    ref_jac = ca.Function("refj", [w], [ca.jacobian(g, w)])
    rng = np.random.default_rng(7)
    x = nlp.x0 * (1 + 1e-3 * rng.normal(size=nlp.x0.size))
    lf, lg = 0.7, rng.normal(size=g.numel())
    p = np.zeros(0)
    H = ca.DM(nlp.derivatives["hess_lag"](x, p, lf, lg)).full()
    H_ref = ca.DM(ref_hess(x, lf, lg)).full()
    scale = np.max(np.abs(H_ref))
    np.testing.assert_allclose(H, H_ref, atol=RTOL * scale, err_msg=f"{name}: hess_lag differs")
    J = ca.DM(nlp.derivatives["jac_g"](x, p)[1]).full()
    J_ref = ca.DM(ref_jac(x)).full()
    np.testing.assert_allclose(
        J, J_ref, atol=RTOL * np.max(np.abs(J_ref)), err_msg=f"{name}: jac_g"
    )


def test_compiled_functions_equal_the_originals(tmp_path, monkeypatch):
    monkeypatch.setenv("PMPLAN_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    fn = ca.Function(
        "pm_test_fn", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(x[2]) / (1 + x[0] ** 2))]
    )
    (fc,) = compiled([fn], tag="pm_test")
    pts = np.random.default_rng(3).normal(size=(3, 5))
    np.testing.assert_allclose(np.asarray(fc(pts)), np.asarray(fn(pts)), rtol=1e-14)
    # first derivatives come along ("jac_<name>" in the library)
    xm = ca.MX.sym("x", 3)
    Jc = ca.Function("Jc", [xm], [ca.jacobian(fc(xm), xm)])
    Jo = ca.Function("Jo", [x], [ca.jacobian(fn(x), x)])
    np.testing.assert_allclose(np.asarray(Jc(pts[:, 0])), np.asarray(Jo(pts[:, 0])), rtol=1e-12)
    assert list(tmp_path.glob("pm_test_*.so")), "no library in the cache directory"
