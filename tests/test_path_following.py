"""Load-point displacement control (``beamfem.path_following``): the bordered Newton solve and the
path through a limit point of the load, on systems with closed-form equilibria, and the pull's
levels reached through it against the same levels under load control."""
import numpy as np
import pytest
import scipy.sparse as sp

from beamfem import path_following as PF
from beamfem.linsolve import make_solver
from beamfem.newton import NewtonFailure, NewtonSettings, System, newton

# N(x) = x^3 - 3 x^2 + 2.5 x: a local maximum 0.6361 pN at x = 1 - 1/sqrt(6) (the limit point of the
# load), a local minimum 0.3639 pN at x = 1 + 1/sqrt(6); a second DOF y, a linear spring loaded
# with the same force through the coupling below
X_MAX, X_MIN = 1 - 1 / np.sqrt(6), 1 + 1 / np.sqrt(6)


def N(x):
    return x ** 3 - 3 * x ** 2 + 2.5 * x


def _system():
    """R(u) = (N(x) - F, 4 y - F) with f = (1, 1): the load point's displacement g = x + y."""
    u = np.zeros(2)
    load = {"F": 0.0}

    def evaluate(tangent):
        F = load["F"]
        R = np.array([N(u[0]) - F, 4.0 * u[1] - F])
        K = sp.csr_matrix(np.diag([3 * u[0] ** 2 - 6 * u[0] + 2.5, 4.0])) if tangent else None
        return R, K

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)
    system = System(evaluate, apply, u.copy, lambda s: u.__setitem__(slice(None), s), (none, none, none),
                    make_solver("dense"), 1.0)
    control = PF.LoadPointControl(np.array([1.0, 1.0]), lambda: float(u.sum()), lambda F: load.update(F=F), 0.0)
    system.border = control
    return u, system, control


def _x_at(F, lo, hi):
    """The root of N(x) = F in [lo, hi] (bisection, N monotone there)."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (N(mid) - F) * (N(lo) - F) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("d", [0.3, 1.0, 1.3, 2.4])
def test_a_displacement_controlled_solve_finds_the_force_of_the_prescribed_displacement(d):
    """At a prescribed g = x + y = d the equilibrium is N(x) = F = 4 y: F from d alone, also on the
    falling branch between the limit points (d = 1.0, 1.3), where load control has no unique
    solution and the tangent's first entry is negative."""
    u, system, control = _system()
    control.target = d
    newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12, max_iter=40))
    x, y = u
    F = control.load_factor
    assert abs(x + y - d) <= 1e-12
    np.testing.assert_allclose([N(x), 4 * y], [F, F], rtol=0, atol=1e-11)


def test_to_force_passes_the_limit_point_and_lands_on_the_far_branch():
    """From the unloaded state to F = 0.9 pN, above the limit point 0.636 pN: load control cannot
    get there by continuation (no equilibrium near the near branch); displacement control goes over
    the maximum, down to the minimum and up again, and lands within the landing tolerance; a dead
    load then gives the unique equilibrium at 0.9 pN, the one the dead-load jump from the limit
    point reaches."""
    u, system, control = _system()
    steps = PF.PathSteps(first=0.1, max_steps=60)

    def solve(c):
        return newton(system, NewtonSettings(tol_res=1e-10, tol_inc=1e-10, max_iter=30))
    out = PF.to_force(solve, control, 0.9, steps, system.state, system.set_state)
    assert abs(out.force - 0.9) <= steps.land_rtol * 0.9
    assert u[0] > X_MIN  # past the minimum: on the far branch
    system.border = None
    control.set_load_factor(0.9)
    newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12))
    np.testing.assert_allclose(u, [_x_at(0.9, X_MIN, 3.0), 0.9 / 4], rtol=0, atol=1e-10)


def test_to_force_restores_the_start_when_no_step_converges():
    """A solve that always fails: the step is cut to its minimum, then NewtonFailure with the state
    and the force of the start."""
    u, system, control = _system()
    u[:] = [0.1, N(0.1) / 4]
    control.set_load_factor(N(0.1))

    def solve(c):
        system.apply_increment(np.array([5.0, 5.0]))  # a failed attempt leaves its iterate behind
        raise NewtonFailure("stand-in")
    with pytest.raises(NewtonFailure, match="displacement control: no step"):
        PF.to_force(solve, control, 0.5, PF.PathSteps(first=0.1, min_step=0.01), system.state, system.set_state)
    np.testing.assert_allclose(u, [0.1, N(0.1) / 4])
    assert control.load_factor == N(0.1)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from pipelines.equilibrate import equilibrate
    from tests.test_pull import build_network
    d = tmp_path_factory.mktemp("path")
    build_network(d / "assembled.h5")
    equilibrate(d, progress=False)
    return d


@pytest.mark.parametrize("direction", ["+n1", "-t"])
def test_a_level_reached_by_displacement_control_is_the_load_controlled_equilibrium(run, monkeypatch, direction):
    """A pull level whose load step fails (a synthetic failure of the first solve) is reached by
    displacement control (``path_following: true``): the level's force exactly, the static residual
    within the pull's tolerance, and the equilibrium that load control reaches directly, node by
    node within 1e-7 um (both solved to tol_res 1e-6 of 5 pN; the state error is ~1e-8 um).  With
    ``path_following: false`` the same failure goes to the cut instead."""
    from pipelines import pull_continuation as PC
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    setup = PS.PullSetup(net)
    mech = setup.mechanics()
    v, f = setup.unit_force_vector(direction)
    PC._reach_level(setup, mech, f, 0.0, 5.0, "")
    r_direct = setup.model.node_r.copy()
    for follow in (True, False):
        setup.model.set_state(setup.reference_state)
        setup.p = {**setup.p, "path_following": follow}
        real, calls = mech.newton_static, []

        def first_fails(*a, **k):
            calls.append(k.get("border"))
            if len(calls) == 1:
                raise PC.NewtonFailure("synthetic failure of the load step")
            return real(*a, **k)
        monkeypatch.setattr(mech, "newton_static", first_fails)
        PC._reach_level(setup, mech, f, 0.0, 5.0, "")
        monkeypatch.undo()
        bordered = [c for c in calls if c is not None]
        if follow:
            assert len(bordered) >= 1 and calls[-1] is None  # waypoints, then the dead-load solve at 5 pN
        else:
            assert bordered == []
        np.testing.assert_array_equal(mech.external, 5.0 * f)
        rn, _ = mech.residual_norms()
        assert rn <= setup.p["tol_res"] * 5.0
        b = setup.model.node_boundary
        np.testing.assert_allclose(setup.model.node_r[b], r_direct[b], rtol=0, atol=1e-7)


def test_stop_at_limit_ends_the_path_where_the_force_falls():
    """With ``stop_at_limit`` the path towards 0.9 pN ends with ``LimitPoint`` once a step passes
    the maximum 0.636 pN (the force falls between two waypoints), the start restored; below the
    maximum (0.5 pN) it lands as without."""
    u, system, control = _system()

    def solve(c):
        return newton(system, NewtonSettings(tol_res=1e-10, tol_inc=1e-10, max_iter=30))
    steps = PF.PathSteps(first=0.1, stop_at_limit=True)
    with pytest.raises(PF.LimitPoint, match="the force falls from 0.6"):
        PF.to_force(solve, control, 0.9, steps, system.state, system.set_state)
    np.testing.assert_array_equal(u, [0.0, 0.0])
    assert control.load_factor == 0.0
    out = PF.to_force(solve, control, 0.5, steps, system.state, system.set_state)
    assert abs(out.force - 0.5) <= steps.land_rtol * 0.5 and u[0] < X_MAX
