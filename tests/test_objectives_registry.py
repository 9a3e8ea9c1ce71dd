"""The registries of objective terms and solver backends (pmplan.planning.objective,
pmplan.planning.backends): each term's declared needs against what its integrand reads,
and the backends' choice, refusals and provenance records."""

from __future__ import annotations

import dataclasses
import re

import casadi as ca
import numpy as np
import pytest

from pmplan.errors import ConfigError
from pmplan.planning.backends import (
    BACKENDS,
    FatropBackend,
    IpoptBackend,
    backend_names,
    get_backend,
)
from pmplan.planning.layout import Constraints
from pmplan.planning.objective import OBJECTIVE_TERMS, TERMS, TermContext
from pmplan.planning.problem_file import load_problem
from pmplan.planning.solver_options import FATROP_DEFAULTS, IPOPT_DEFAULTS

#: Points of the toy context below.
N_PTS = 4


def _context(with_delta: bool) -> TermContext:
    """A context of symbols: m = 3 forces and speeds, a 2-row delta when asked."""
    pts = {"f": ca.MX.sym("f", 3, N_PTS), "q_d": ca.MX.sym("q_d", 3, N_PTS)}
    if with_delta:
        pts["delta"] = ca.MX.sym("delta", 2, N_PTS)
        pts["compat_det"] = ca.MX.sym("cd", 1, N_PTS)
    epigraphs = {"peak": ca.MX.sym("pk", 1, N_PTS), "dpeak": ca.MX.sym("dpk", 1, N_PTS)}
    return TermContext(pts, ca.MX.sym("wq", N_PTS), list(range(N_PTS)), ca.MX.sym("T"),
                       epigraphs, 10.0, 1.0, 0.1, 1.0, ca.MX.sym("U", 3, 2),
                       ca.MX.sym("hk", 2), np.ones(3))  # fmt: skip


def test_a_term_needs_the_deformation_exactly_when_its_integrand_reads_it() -> None:
    problem = load_problem("problems/paper_min_force.toml")
    assert set(TERMS) == set(OBJECTIVE_TERMS), "every documented term has a class"
    for key, term in TERMS.items():
        reads_delta = False
        try:
            term.expression(problem, Constraints(), _context(with_delta=False))
        except KeyError as exc:
            reads_delta = "delta" in str(exc)
        assert reads_delta == term.needs_deformation, (
            f"{key}: needs_deformation = {term.needs_deformation}, but its integrand "
            f"{'reads' if reads_delta else 'does not read'} delta"
        )
        value = term.expression(problem, Constraints(), _context(with_delta=True))
        assert value is not None and value.numel() == 1, f"{key}: not a scalar term"


def test_the_solver_is_picked_from_the_registry_and_refused_by_name() -> None:
    problem = load_problem("problems/paper_min_force.toml")
    assert isinstance(get_backend("ipopt"), IpoptBackend)
    assert isinstance(get_backend("fatrop"), FatropBackend)
    tr = dataclasses.replace(problem.transcription, solver="snopt")
    known = re.escape(backend_names())  # every registered name, e.g. "ipopt", ... or "sqp"
    with pytest.raises(ConfigError, match=rf"transcription\.solver.*snopt.*{known}"):
        dataclasses.replace(problem, transcription=tr)


def test_the_backends_provenance_records_their_effective_options() -> None:
    user = {"max_iter": 7}
    ipopt = BACKENDS["ipopt"].record(user)
    assert ipopt["name"] == "ipopt"
    assert ipopt["options"] == {**IPOPT_DEFAULTS, "print_level": 0, "max_iter": 7}
    fatrop = BACKENDS["fatrop"].record(user)
    assert fatrop == {"name": "fatrop", "options": {**FATROP_DEFAULTS, "max_iter": 7}}
