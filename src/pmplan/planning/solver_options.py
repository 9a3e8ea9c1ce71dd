"""Solver options: pmplan's defaults, the effective set, and a check at load time.

``check_solver_options("ipopt", {"tol": -1})`` asks the solver itself: it builds a
one-variable nlpsol with the options, which makes IPOPT validate every name, type and
range against its own option list (about 1 ms), and turns the refusal into a
``SolverOptionError`` naming the option, its value and what IPOPT accepts. The
solver's diagnostic text is captured, never printed. Non-finite numbers are refused
before the solver sees them (IPOPT accepts ``tol = nan`` and then fails).
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from typing import Any

import casadi as ca

__all__ = [
    "IPOPT_DEFAULTS",
    "SolverOptionError",
    "check_solver_options",
    "effective_ipopt_options",
]

#: pmplan's IPOPT options (the user's [ipopt] table overrides them). The initial guess
#: is feasible for the bounds and close to the optimum: start close to it, with a small
#: barrier (measured: 2-5x fewer iterations).
IPOPT_DEFAULTS: dict[str, Any] = {
    "sb": "yes",
    "tol": 1e-6,
    "max_iter": 1000,
    "bound_push": 1e-8,
    "bound_frac": 1e-8,
    "mu_init": 1e-3,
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
    return first or message.strip().splitlines()[-1][:200]


def _try_build(solver: str, options: dict[str, Any]) -> tuple[str, str] | None:
    """(captured output, exception text) if building a tiny nlpsol fails, else None."""
    x = ca.MX.sym("x")
    opts = {f"{solver}.{k}": v for k, v in options.items()}
    if solver == "ipopt":
        opts.setdefault("ipopt.print_level", 0)
        opts.setdefault("ipopt.sb", "yes")
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            ca.nlpsol("pmplan_option_check", solver, {"x": x, "f": x**2}, opts)
    except RuntimeError as exc:
        return buf.getvalue(), str(exc)
    return None


def check_solver_options(solver: str, options: dict[str, Any]) -> None:
    """SolverOptionError for the first option ``solver`` (an nlpsol plugin) refuses."""
    for key, value in options.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", key):
            raise SolverOptionError(str(key), value, "not an option name")
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise SolverOptionError(key, value, "expected a number or a string")
        if isinstance(value, float) and not math.isfinite(value):
            raise SolverOptionError(key, value, "expected a finite number")
    if _try_build(solver, options) is None:
        return
    for key, value in options.items():  # one at a time: name the option refused
        failed = _try_build(solver, {key: value})
        if failed is not None:
            raise SolverOptionError(key, value, _reason(*failed, key))
    text, message = _try_build(solver, options) or ("", "")
    raise SolverOptionError(", ".join(options), "(together)", _reason(text, message, "option"))
