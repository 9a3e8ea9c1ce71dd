"""Solver options: pmplan's defaults, the effective set, and a check at load time.

``check_solver_options("ipopt", {"tol": -1})`` asks the solver itself: it builds a
one-variable nlpsol with the options, which makes IPOPT validate every name, type and
range against its own option list (about 1 ms), and turns the refusal into a
``SolverOptionError`` naming the option, its value and what IPOPT accepts. The
solver's diagnostic text is captured, never printed. Non-finite numbers are refused
before the solver sees them (IPOPT accepts ``tol = nan`` and then fails).

Two refusals only show when the solver runs, so the check also solves the one-variable
problem: IPOPT accepts ``linear_solver = "ma27"`` when it is built but returns
Invalid_Option at the solve when the HSL library is not installed; fatrop checks its
option names and types only at the solve (of a one-stage problem here). With
``solver = "fatrop"`` the [ipopt] table must hold fatrop's options: an IPOPT-only one
(``linear_solver``, ``hessian_approximation``) is an error, not silently dropped, and
the options fatrop shares with IPOPT (FATROP_SHARED) are held to IPOPT's ranges.
With ``solver = "sqp"`` the table holds CasADi sqpmethod's options (``SQP_RANGES`` for
the numbers sqpmethod takes without a check; ``qpsol`` one of ``sqp.SQP_QP_SOLVERS``).
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from typing import Any

import casadi as ca

__all__ = [
    "FATROP_DEFAULTS",
    "FATROP_SHARED",
    "IPOPT_DEFAULTS",
    "SolverOptionError",
    "check_solver_options",
    "effective_ipopt_options",
]

#: pmplan's IPOPT options (the user's [ipopt] table overrides them). The initial guess
#: is feasible for the bounds and close to the optimum: start close to it, with a small
#: barrier (measured: 2-5x fewer iterations). MUMPS with the AMD ordering and the
#: adaptive barrier update: 3-15x less time in IPOPT's linear algebra per iteration and
#: 1.2-6x fewer iterations than MUMPS's automatic ordering and the monotone update on
#: the shipped problems at 50 intervals (benchmarks/bench_planner.py, section options).
IPOPT_DEFAULTS: dict[str, Any] = {
    "sb": "yes",
    "tol": 1e-6,
    "max_iter": 1000,
    "bound_push": 1e-8,
    "bound_frac": 1e-8,
    "mu_init": 1e-3,
    "mu_strategy": "adaptive",
    "mumps_pivot_order": 0,
}


#: IPOPT options that fatrop takes under the same name and meaning (checked against
#: IPOPT's ranges too); pmplan's IPOPT_DEFAULTS among them apply to fatrop.
FATROP_SHARED = ("tol", "max_iter", "mu_init", "bound_push", "bound_frac",
                 "acceptable_tol", "warm_start_init_point")  # fmt: skip


#: pmplan's own fatrop options (after the shared IPOPT defaults; the user's [ipopt] table
#: overrides them). fatrop eliminates each stage's equalities (here the collocation
#: equalities and the fixed boundary states) by an LU factorization whose pivots below
#: linsol_lu_fact_tol (fatrop's default 1e-5) count as zero: with it, every step at 50
#: intervals was regularized by ~1e2 and none of the shipped problems converged in 1,000
#: iterations; at 1e-9 every one converges, in 19-108 iterations at 20 and 50 intervals
#: (1e-7 and 1e-12 alike; benchmarks/bench_fatrop.py).
FATROP_DEFAULTS: dict[str, Any] = {"linsol_lu_fact_tol": 1e-9}


#: sqpmethod's numeric options and the ranges pmplan holds them to (sqpmethod itself
#: takes e.g. tol_pr = -1 or max_iter = -5 and then stops at once): (lower, integer).
SQP_RANGES: dict[str, tuple[float, bool]] = {
    "max_iter": (1, True), "min_iter": (0, True), "max_iter_ls": (0, True),
    "lbfgs_memory": (1, True), "merit_memory": (1, True), "max_iter_eig": (1, False),
    "tol_pr": (0.0, False), "tol_du": (0.0, False), "min_step_size": (0.0, False),
    "convexify_margin": (0.0, False), "beta": (0.0, False), "c1": (0.0, False),
}  # fmt: skip
#: sqpmethod's string options with a fixed set of settings (it takes others silently).
SQP_CHOICES: dict[str, tuple[str, ...]] = {
    "hessian_approximation": ("exact", "limited-memory"),
    "convexify_strategy": ("regularize", "eigen-reflect", "eigen-clip"),
    "convexify": ("block-reflect", "sqpmethod"),  # pmplan's (planning.sqp)
}


class SolverOptionError(ValueError):
    """A solver option the solver refuses: key (the option's name), value, reason."""

    def __init__(self, key: str, value: object, reason: str):
        self.key, self.value, self.reason = key, value, reason
        super().__init__(f"{key} = {value!r}: {reason}")


def effective_ipopt_options(user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
    """The IPOPT options a solve uses: pmplan's defaults, the print level, the user's."""
    return {**IPOPT_DEFAULTS, "print_level": 5 if verbose else 0, **user}


def _reason(text: str, message: str, name: str) -> str:
    """One line from the solver's diagnostic and CasADi's exception text."""
    if "No such IPOPT option" in message:
        return "not an IPOPT option"
    if "Fatrop option not supported" in message or "FatropInterface::init" in message:
        return 'not a fatrop option (solver = "fatrop" takes fatrop\'s options only)'
    if "Invalid_Option at the solve" in message:
        return (
            "not available in this IPOPT (refused when it runs: e.g. a linear solver "
            "whose library is not installed; mumps is)"
        )
    if "Unknown option" in message or "not a valid option" in message.lower():
        return 'not an sqpmethod option (solver = "sqp" takes sqpmethod\'s options only)'
    if "type mismatch" in message or "is_int()" in message or "is_double()" in message:
        return "the wrong type for this option"
    lines = text.splitlines()
    valid = [ln.strip().split(" (")[0] for ln in lines if ln.startswith("\t")]
    if valid:
        return f"not a valid setting (valid: {', '.join(valid)})"
    for ln in lines:
        if re.search(r"<|<=|inf", ln) and "(" in ln:
            bounds = re.sub(r"\s*\([^)]*\)\s*", f" {name} ", ln.strip(), count=1)
            return f"out of range (valid: {bounds})"
    first = next((ln.strip() for ln in lines if ln.strip()), "")
    last = message.strip().splitlines()[-1] if message.strip() else ""
    return first or re.sub(r"^\.\.\./casadi/\S+:\d+:\s*", "", last)[:200]


def _tiny_nlp(solver: str) -> tuple[dict[str, ca.MX], dict[str, Any], dict[str, Any]]:
    """A tiny NLP for ``solver`` (for fatrop one stage, x1 = x0 + u0), its options and
    the arguments of a call."""
    x0, u0, x1 = ca.MX.sym("x0"), ca.MX.sym("u0"), ca.MX.sym("x1")
    if solver == "fatrop":
        nlp = {"x": ca.vertcat(x0, u0, x1), "f": x1**2 + u0**2, "g": x1 - x0 - u0}
        opts = {"structure_detection": "manual", "N": 1, "nx": [1, 1], "nu": [1, 0],
                "ng": [0, 0]}  # fmt: skip
        args = {"x0": 0.0, "lbx": [1.0, -10.0, -10.0], "ubx": [1.0, 10.0, 10.0],
                "lbg": 0.0, "ubg": 0.0}  # fmt: skip
        return nlp, opts, args
    return {"x": x0, "f": x0**2}, {}, {"x0": 1.0}


def _try_build(solver: str, options: dict[str, Any]) -> tuple[str, str] | None:
    """(captured output, exception text) if building a tiny nlpsol with the options, or
    solving it, fails (module docstring); else None."""
    nlp, opts, args = _tiny_nlp(solver)
    opts = {**opts, "print_time": False}
    inner: dict[str, Any] = dict(options)
    inner.setdefault("print_level", 0)
    if solver == "ipopt":
        inner.setdefault("sb", "yes")
    if solver == "sqpmethod":
        from pmplan.planning.sqp import nlpsol_options

        opts.update(nlpsol_options(options, False))
        opts["error_on_fail"] = True  # here a failure is what is looked for
    elif solver == "fatrop":
        opts["fatrop"] = inner
    else:
        opts.update({f"{solver}.{k}": v for k, v in inner.items()})
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            fn = ca.nlpsol("pmplan_option_check", solver, nlp, opts)
            if options:
                fn(**args)
    except RuntimeError as exc:
        return buf.getvalue(), str(exc)
    if solver == "sqpmethod":
        return None
    if options and fn.stats().get("return_status") == "Invalid_Option":
        return buf.getvalue(), "Invalid_Option at the solve"
    return None


def _check_sqp(options: dict[str, Any]) -> None:
    """SolverOptionError for an sqpmethod number out of SQP_RANGES or a QP solver that
    cannot take the NLP."""
    from pmplan.planning.sqp import SQP_QP_SOLVERS

    if "convexify_strategy" in options and options.get("convexify") != "sqpmethod":
        value = options["convexify_strategy"]
        why = 'needs convexify = "sqpmethod" (pmplan\'s block-reflect otherwise)'
        raise SolverOptionError("convexify_strategy", value, why)
    for key, value in options.items():
        if key == "qpsol" and value not in SQP_QP_SOLVERS:
            why = " (it needs the QP in stage order, which sqpmethod does not give it)"
            raise SolverOptionError(key, value, f"expected one of {', '.join(SQP_QP_SOLVERS)}"
                                    + (why if value == "hpipm" else ""))  # fmt: skip
        if key in SQP_CHOICES and value not in SQP_CHOICES[key]:
            valid = ", ".join(SQP_CHOICES[key])
            raise SolverOptionError(key, value, f"not a valid setting (valid: {valid})")
        if key in SQP_RANGES:
            lo, integer = SQP_RANGES[key]
            if integer and not isinstance(value, int):
                raise SolverOptionError(key, value, "expected an integer")
            inside = isinstance(value, int | float) and (value >= lo if integer else value > lo)
            if not inside:
                bound = f">= {lo}" if integer else f"> {lo:g}"
                raise SolverOptionError(key, value, f"out of range (valid: {key} {bound})")


def check_solver_options(solver: str, options: dict[str, Any]) -> None:
    """SolverOptionError for the first option ``solver`` (an nlpsol plugin) refuses
    (for fatrop also the first shared option outside IPOPT's range)."""
    for key, value in options.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", key):
            raise SolverOptionError(str(key), value, "not an option name")
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise SolverOptionError(key, value, "expected a number or a string")
        if isinstance(value, float) and not math.isfinite(value):
            raise SolverOptionError(key, value, "expected a finite number")
    if solver == "sqp":
        _check_sqp(options)
        solver = "sqpmethod"
    if solver == "fatrop":
        shared = {k: v for k, v in options.items() if k in FATROP_SHARED}
        if shared:
            check_solver_options("ipopt", shared)
    if _try_build(solver, options) is None:
        return
    for key, value in options.items():  # one at a time: name the option refused
        failed = _try_build(solver, {key: value})
        if failed is not None:
            raise SolverOptionError(key, value, _reason(*failed, key))
    text, message = _try_build(solver, options) or ("", "")
    raise SolverOptionError(", ".join(options), "(together)", _reason(text, message, "option"))
