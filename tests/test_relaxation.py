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


# --- the energy-descent step (``relax(descent=True)``) ---------------------------------------------

def relaxed_descent(path, on_step=None):
    net, _, _ = load_network(path, "assemble")
    mech = Mechanics(net)
    stats = mech.relax(1.0, TOL, dt0=0.01, h_newton=1.0e4, max_steps=400, descent=True, on_step=on_step)
    return net.model, mech, stats


def test_descent_reaches_the_implicit_equilibrium(assembled):
    """Descent steps are the implicit Euler steps linearized: the same overdamped path from the same
    state, so the same equilibrium (to the tolerances of the module docstring, once the network's
    rigid translation is taken out: this network is free, and its rigid modes have no restoring
    force, only the drag of the path)."""
    m1, mech1, st1, _ = relaxed(assembled, 0.1)
    m2, mech2, st2 = relaxed_descent(assembled)
    assert mech2.residual_norms()[0] <= TOL
    b = m1.node_boundary
    d = m2.node_r[b] - m1.node_r[b]
    assert np.abs(d - d.mean(axis=0)).max() < 1e-6
    assert abs(mech2.elastic_energy() - mech1.elastic_energy()) <= 1e-9 * mech1.elastic_energy()


def test_descent_never_raises_the_energy(assembled):
    """Without a load the potential is the elastic energy: it falls at every kept step (up to the
    round-off that the rule allows, with a falling residual)."""
    energies, residuals = [], []
    mech_box = []

    def on_step(k, dt, rn):
        energies.append(mech_box[0].kept_elastic_energy())
        residuals.append(rn)
    net, _, _ = load_network(assembled, "assemble")
    mech = Mechanics(net)
    mech_box.append(mech)
    e0 = mech.elastic_energy()
    mech.relax(1.0, TOL, dt0=0.01, h_newton=1.0e4, max_steps=400, descent=True, on_step=on_step)
    e = np.array([e0] + energies)
    rises = np.diff(e)
    assert len(energies) > 5 and e[-1] < e0
    allowed = 1e-12 * np.abs(e[:-1])
    assert np.all(rises <= allowed), rises.max()


def test_descent_under_a_dead_load_reaches_the_implicit_equilibrium(tmp_path):
    """With a dead load the kept steps lower U - f.x (the work term's sign and DOFs matter): from
    the unloaded equilibrium both relaxations reach the same loaded one."""
    from tests.test_pull import setup_for
    from pipelines.equilibrate import equilibrate
    build_network(tmp_path / "assembled.h5")
    equilibrate(tmp_path, progress=False)
    ends = []
    for descent in (False, True):
        setup = setup_for(tmp_path)
        mech = setup.mechanics()
        _, f = setup.unit_force_vector("+n1")
        mech.external = 5.0 * f
        mech.relax(5.0, TOL, dt0=0.01, h_newton=1.0e4, max_steps=400, descent=descent)
        assert mech.residual_norms()[0] <= 5.0 * TOL
        ends.append((setup.model.node_r[setup.model.node_boundary].copy(), mech.elastic_energy()))
    assert np.abs(ends[1][0] - ends[0][0]).max() < 1e-6
    assert ends[0][1] > 0 and abs(ends[1][1] - ends[0][1]) <= 1e-9 * ends[0][1]
