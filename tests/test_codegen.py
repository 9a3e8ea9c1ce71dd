"""The generated C library against the Python model: compiled with the system cc and run.

The C check program (pmplan_check.c, written by pmplan codegen) evaluates every function
of pmplan_model.h on seeded states and compares with the Python model's outputs
(robot.fn, the reaction Functions) written by the test; it fails above CHECK_TOL_REL.
"""

from __future__ import annotations

import numpy as np
import pytest
from states import load_robot, random_states

from pmplan.cli.app import main
from pmplan.control.codegen import (
    CHECK_TOL_REL,
    GROUPS,
    build,
    generate,
    reference_rows,
    run_check,
    write_reference,
)

#: Seeded states checked per preset (besides the 100 of reference.txt).
N_STATES = 200
#: A perturbation of the reference the check must detect (relative).
PERTURBATION = 1e-9


@pytest.fixture(scope="module", params=[("paper", "paper"), ("physical", "energy")])
def library(request, tmp_path_factory):
    preset, compat = request.param
    robot = load_robot(preset)
    out = tmp_path_factory.mktemp(f"c_{preset}")
    generate(robot, out, compat)
    build(out)
    return robot, out, compat


def test_c_equals_python_model(library, tmp_path):
    robot, out, compat = library
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=7)
    ref = tmp_path / "states.txt"
    write_reference(ref, reference_rows(robot, eta, eta_d, eta_dd, compat), "test")
    errors = run_check(out, ref)
    assert set(errors) == set(GROUPS), f"the check program reported {sorted(errors)}"
    worst = max(errors, key=lambda k: errors[k])
    assert errors[worst] <= CHECK_TOL_REL, f"C vs Python: {worst} differs by {errors[worst]:.3g}"


def test_reference_rows_are_the_model(library):
    """The reference outputs are the model's public results (forces, q_d, reactions)."""
    import pmplan

    robot, _, compat = library
    eta, eta_d, eta_dd = random_states(robot, 5, seed=3)
    rows = reference_rows(robot, eta, eta_d, eta_dd, compat)
    off = {k: 9 + sum(list(GROUPS.values())[:i]) for i, k in enumerate(GROUPS)}
    f = rows[:, off["f"] : off["f"] + 3]
    np.testing.assert_allclose(f, robot.actuation_forces(eta, eta_d, eta_dd), rtol=1e-14)
    q_d = rows[:, off["q_d"] : off["q_d"] + 3]
    np.testing.assert_allclose(q_d, robot.actuator_velocities(eta, eta_d), rtol=1e-13)
    W = rows[:, off["W"] : off["W"] + 54].reshape(-1, 9, 6)  # column-major: joint j at [:, j]
    P1 = pmplan.joint_reactions(robot, eta, eta_d, eta_dd, compat)["P1"]
    np.testing.assert_allclose(W[:, 0, :], P1, rtol=1e-13, atol=1e-12)
    # q_dd: finite differences of q_d along the motion eta + t eta_d + t^2/2 eta_dd
    h = 1e-6
    qd = [
        robot.actuator_velocities(eta + s * eta_d + 0.5 * s**2 * eta_dd, eta_d + s * eta_dd)
        for s in (h, -h)
    ]
    q_dd = rows[:, off["q_dd"] : off["q_dd"] + 3]
    np.testing.assert_allclose(q_dd, (qd[0] - qd[1]) / (2 * h), rtol=1e-6, atol=1e-6)


def test_check_detects_a_difference(library, tmp_path):
    robot, out, compat = library
    eta, eta_d, eta_dd = random_states(robot, 3, seed=11)
    rows = reference_rows(robot, eta, eta_d, eta_dd, compat)
    rows[1, 9 + 22] *= 1.0 + PERTURBATION  # f1 of the second state
    ref = tmp_path / "bad.txt"
    write_reference(ref, rows, "perturbed")
    with pytest.raises(RuntimeError, match="FAILED"):
        run_check(out, ref)


def test_cli_codegen(tmp_path, capsys):
    out = tmp_path / "lib"
    assert main(["codegen", "--robot", "paper", "--out", str(out)]) == 0
    for name in ("pmplan_model.h", "Makefile", "libpmplan_model.a", "reference.txt"):
        assert (out / name).exists(), f"pmplan codegen did not write {name}"
    assert "built and checked" in capsys.readouterr().out
    assert main(["codegen", "--robot", "paper", "--out", str(out)]) == 2, (
        "overwrote without --force"
    )
    assert main(["codegen", "--robot", "no_such.toml", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists(), "a failed codegen left output behind"
