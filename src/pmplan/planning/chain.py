"""The chain state of the NLP and the motion it stands for.

At every point the transcription's state is a chain x = (p, p_d, p_dd) (3n,): p = eta
(n = 3) without a path, or the path parameter s [-] (n = 1) with one. ``chain_to_eta``
maps it to the platform's motion; the planner's constraints, the dense verification and
a saved result (``pmplan.control.solution``) all evaluate the motion through it.
"""

from __future__ import annotations

import casadi as ca

from pmplan.planning.problem import Problem

__all__ = ["chain_to_eta"]


def chain_to_eta(problem: Problem, n: int) -> ca.Function:
    """The Function ``to_eta``: x (3n,) -> eta (3,) [m, rad, rad], eta_d (3,) [m/s, rad/s],
    eta_dd (3,) [m/s^2, rad/s^2].

    Without a path (n = 3): the identity, x = (eta, eta_d, eta_dd). With
    ``problem.path`` (n = 1, x = (s, s_d, s_dd)): eta = path(s), eta_d = eta_s s_d,
    eta_dd = eta_s s_dd + eta_ss s_d^2 (eta_s, eta_ss: the path's first and second
    derivatives in s, by CasADi's AD of ``path.eta_sx``).
    """
    x = ca.SX.sym("x", 3 * n)
    if problem.path is None:
        return ca.Function(
            "to_eta", [x], [x[0:3], x[3:6], x[6:9]], ["x"], ["eta", "eta_d", "eta_dd"]
        )
    s, s_d, s_dd = x[0], x[1], x[2]
    eta = problem.path.eta_sx(s)
    eta_s = ca.jacobian(eta, s)
    eta_ss = ca.jacobian(eta_s, s)
    return ca.Function(
        "to_eta",
        [x],
        [eta, eta_s * s_d, eta_s * s_dd + eta_ss * s_d**2],
        ["x"],
        ["eta", "eta_d", "eta_dd"],
    )
