"""The pseudo-time relaxation (``Mechanics.relax``) with pseudo-time steps solved to a relative
accuracy (``step_rtol``) against steps converged to the end tolerance, on the prestressed test
network of ``tests/test_pull.py`` (assembled, thermally bent, far from equilibrium).

Both follow the overdamped path ``C du/dt = -R_static(u)`` from the same state, so they must end
in the same static equilibrium: the end states agree to 1e-6 um (the network's thermal
displacements are ~1e-2 um; the end tolerance 1e-8 pN over a stiffness of >= 1e-3 pN/um allows
1e-5 um), the energies to 1e-9 relative, and both residuals pass the tolerance.
"""
import numpy as np
import pytest

from pipelines.equilibrate import load_network
from pipelines.mechanics import Mechanics
from tests.test_pull import build_network

TOL = 1e-8  # pN, the equilibrate stage's default


@pytest.fixture(scope="module")
def assembled(tmp_path_factory):
    d = tmp_path_factory.mktemp("relax")
    build_network(d / "assembled.h5")
    return d / "assembled.h5"


def relaxed(path, step_rtol):
    net, _, _ = load_network(path, "assemble")
    mech = Mechanics(net)
    start = mech.residual_norms()[0]
    stats = mech.relax(1.0, TOL, dt0=0.01, growth=4.0, h_newton=1.0e4, max_steps=400, step_max_iter=8,
                       step_rtol=step_rtol)
    return net.model, mech, stats, start


def test_relative_step_tolerance_reaches_the_same_equilibrium_with_fewer_iterations(assembled):
    m1, mech1, st1, r0 = relaxed(assembled, None)
    m2, mech2, st2, _ = relaxed(assembled, 0.1)
    assert r0 > 1e3 * TOL  # the start is far from equilibrium
    assert mech1.residual_norms()[0] <= TOL and mech2.residual_norms()[0] <= TOL
    b = m1.node_boundary
    assert np.abs(m2.node_r[b] - m1.node_r[b]).max() < 1e-6
    e1, e2 = mech1.elastic_energy(), mech2.elastic_energy()
    assert abs(e2 - e1) <= 1e-9 * abs(e1)
    assert st2["iterations"] < st1["iterations"]


def test_relative_step_tolerance_follows_the_same_pseudo_time_steps(assembled):
    """The relative tolerance changes how far each step is converged, not the step sequence."""
    _, _, st1, _ = relaxed(assembled, None)
    _, _, st2, _ = relaxed(assembled, 0.1)
    assert st2["steps"] == st1["steps"] and st2["pseudo_time"] == pytest.approx(st1["pseudo_time"])
