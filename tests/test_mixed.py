"""Mixed-integration-point Newton (beamfem.mixed): tangents, extrapolated stresses, BD steps."""
import numpy as np
import pytest

from beamfem.elements import _hsr_kernels as kern
from beamfem.elements import linker
from beamfem.mixed import MixedStall, MixedStresses
from beamfem.model import BeamModel, Stiffness
from pipelines.analysis.synthetic import TINY, crosslinked_network
from pipelines.assemble import brownian_problem, stage_rng

ACTIN = Stiffness.from_material(1e9, 1e9 / 2.6, 1.9e-7, 2.85e-11, 2.85e-11, 5.7e-11)


def two_crosslinked_filaments(seed=0, kick=0.03):
    """Two crooked 2 um filaments 0.1 um apart, two crosslinks, then a random finite kick."""
    m = BeamModel.from_polylines([np.array([[0, 0, 0], [1, 0.05, 0], [2, 0, 0.1]], float),
                                  np.array([[0, 0.1, 0], [1, 0.12, 0.05], [2, 0.1, 0.0]], float)], 3, ACTIN)
    cl = linker.Crosslinks(m, linker.default_stiffness())
    cl.add((0, 0.3), (3, 0.2))
    cl.add((2, -0.5), (5, -0.4))
    m.apply_increment(np.random.default_rng(seed).normal(size=m.ndof) * kick)
    return m, cl


def test_mixed_tangents_at_the_strains_own_stresses_are_the_ordinary_tangents():
    m, cl = two_crosslinked_filaments()
    r0, k0 = m.evaluate(True)
    r1, k1 = m.evaluate(True, m.stresses(m.strains()))
    assert np.array_equal(r0, r1)  # the residual never uses the given stresses
    assert np.abs(k1 - k0).max() <= 1e-13 * np.abs(k0).max()
    (v0, _), (b0, _) = cl.evaluate(True)  # the general group: the spots are inside elements
    (v1, _), (b1, _) = cl.evaluate(True, cl.stresses(cl.strains()))
    assert np.array_equal(v0, v1)
    assert np.abs(b1 - b0).max() <= 1e-13 * np.abs(b0).max()


def test_mixed_tangents_depend_on_the_given_stresses():
    m, cl = two_crosslinked_filaments()
    sF, sM = m.stresses(m.strains())
    _, k0 = m.evaluate(True, (sF, sM))
    _, k1 = m.evaluate(True, (sF + 1.0, sM))
    assert np.abs(k1 - k0).max() > 1e-3  # 1 pN more axial/shear force changes the geometric part
    lF, lM = cl.stresses(cl.strains())
    _, (b0, _) = cl.evaluate(True, (lF, lM))
    _, (b1, _) = cl.evaluate(True, (lF, lM + 0.1))
    assert np.abs(b1 - b0).max() > 1e-3


def test_extrapolated_stresses_are_first_order_in_the_increment():
    """sigma_lin(du) = C (eps(u) + B du - eps_0) differs from C (eps(u + du) - eps_0) by O(|du|^2):
    halving du divides the difference by ~4 (a wrong B du would leave an O(|du|) difference)."""
    m, cl = two_crosslinked_filaments()
    mix = MixedStresses(m, [m, cl])
    du = np.random.default_rng(5).normal(size=m.ndof)
    errs = []
    for a in (1e-3, 5e-4, 2.5e-4):
        mix.update(a * du)
        base = m.state()
        m.apply_increment(a * du)
        exact = [m.stresses(m.strains()), cl.stresses(cl.strains())]
        m.set_state(base)
        errs.append(max(np.abs(x - y).max() for lin, ex in zip(mix.values, exact) for x, y in zip(lin, ex)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(3.0 < r < 5.0 for r in ratios), (errs, ratios)


def test_mixed_stresses_reset_and_zero_increment():
    m, cl = two_crosslinked_filaments()
    mix = MixedStresses(m, [m, cl])
    mix.update(np.zeros(m.ndof))
    assert mix.of(0) is None
    mix.update(np.full(m.ndof, 1e-4))
    assert mix.of(1) is not None
    mix.reset()
    assert mix.of(1) is None


def test_a_stall_is_a_run_of_patience_residuals_without_a_new_lowest_after_the_start():
    m, cl = two_crosslinked_filaments()
    mix = MixedStresses(m, [m, cl], patience=3)
    for rn in (1.0, 50.0, 40.0, 45.0, 41.0, 1e-3):  # start, then 40 is the lowest; 45, 41: 2 worse
        mix.watch(rn)
    mix.reset()
    with pytest.raises(MixedStall):
        for rn in (1.0, 50.0, 40.0, 45.0, 41.0, 40.0):  # 40 again is not lower: third worse
            mix.watch(rn)


@pytest.fixture(scope="module")
def crosslinked():
    net = crosslinked_network(TINY, bd_steps=2)
    assert net.crosslinks.n > 100
    return net


def bd_steps(net, mixed, n=3, stall=None, restarts=None):
    bp = brownian_problem(net)
    bp.settings.mixed = mixed
    # the tolerance the comparisons below are stated for (tighter than the assembly's default
    # tol_res 1e-6 with its estimated increment, whose states agree only to ~tol_inc = 1e-6 um)
    bp.settings.newton.tol_res, bp.settings.newton.estimate_increment = 1e-8, False
    if stall is not None:
        stall_after(bp.mixed, stall)
    saved = net.model.state()
    its = 0
    try:
        for k in range(n):
            its += bp.advance(0.01, bp.noise.draw(stage_rng(11, 0, "assemble", k)))["iterations"]
        if restarts is not None:
            restarts.append(bp.mixed_restarts)
        return its, net.model.state()
    finally:
        net.model.set_state(saved)


def test_mixed_newton_takes_the_bd_steps_to_the_same_state_in_fewer_iterations(crosslinked):
    """Three thermal steps of a crosslinked 3 um network (~140 crosslinks), both Newton variants
    to the same tolerance: the same state to round-off of the converged solves (the residual
    target 1e-8 ||F_noise|| over the drag stiffness is ~1e-9 um; 1e-8 um allowed), and the mixed
    variant needs fewer iterations (measured 0.7x on a paper-density sub-box)."""
    its_o, s_o = bd_steps(crosslinked, False)
    its_m, s_m = bd_steps(crosslinked, True)
    b = crosslinked.model.node_boundary  # (middle nodes carry no position or tangent)
    assert np.abs(s_o[0][b] - s_m[0][b]).max() < 1e-8
    assert np.abs(s_o[1][b] - s_m[1][b]).max() < 1e-8
    assert np.abs(np.abs((s_o[2] * s_m[2]).sum(axis=1)) - 1.0).max() < 1e-12  # same triads
    print(f"iterations: ordinary {its_o}, mixed {its_m}")
    assert its_m < 0.9 * its_o, (its_m, its_o)


@pytest.fixture(scope="module")
def loaded(crosslinked):
    """(setup, equilibrium state, unit force vector) of a +t pull on the crosslinked network."""
    from pipelines.pull_setup import PullSetup
    setup = PullSetup(crosslinked)
    mech = setup.mechanics()
    mech.mixed = False
    mech.solve_static(1.0, 1e-10)
    _, f = setup.unit_force_vector("+t")
    return setup, crosslinked.model.state(), f


def stall_after(mix, n):
    """Make ``mix.watch`` raise MixedStall at its n-th call of every solve (after n - 1 updates)."""
    orig = mix.watch

    def watch(rn):
        orig(rn)
        if mix._seen >= n:
            raise MixedStall("forced")
    mix.watch = watch


def static_solve(loaded, mixed, stall=None, F=5.0):
    setup, eq, f = loaded
    m = setup.model
    m.set_state(eq)
    mech = setup.mechanics()
    mech.mixed = mixed
    if stall is not None:
        stall_after(mech.stresses, stall)
    mech.external = F * f
    try:
        its = mech.newton_static(1.0e4, F, 1e-10)
        return its, m.state(), mech.counters, mech.residual_norms()[0]
    finally:
        m.set_state(eq)


def test_mixed_static_newton_reaches_the_same_equilibrium_in_fewer_iterations(loaded):
    """A 5 pN point force on an equilibrated crosslinked network, one regularized Newton solve:
    the same equilibrium (the residual target 1e-10 x 5 pN over the network's softest loaded
    stiffness, ~1e-3 pN/um, allows ~1e-6 um; measured ~1e-12) in fewer iterations."""
    its_o, s_o, _, r_o = static_solve(loaded, False)
    its_m, s_m, c, r_m = static_solve(loaded, True)
    b = loaded[0].model.node_boundary
    assert max(r_o, r_m) <= 5e-10
    assert np.abs(s_o[0][b] - s_m[0][b]).max() < 1e-7
    assert c.get("mixed_restarts", 0) == 0
    print(f"iterations: ordinary {its_o}, mixed {its_m}")
    assert its_m < its_o


def test_a_stalled_mixed_solve_is_redone_ordinary_from_its_start(loaded):
    """A stall forced after two mixed updates: the ordinary restart must start from the solve's
    start state and reach the same equilibrium, and the two stalled iterations are counted."""
    its_o, s_o, c_o, _ = static_solve(loaded, False)
    _, s_r, c, r = static_solve(loaded, True, stall=3)
    b = loaded[0].model.node_boundary
    assert c.get("mixed_restarts", 0) == 1
    assert c["iterations"] == c_o["iterations"] + 2
    assert r <= 5e-10
    assert np.abs(s_o[0][b] - s_r[0][b]).max() < 1e-7


def test_a_stalled_mixed_bd_step_is_redone_ordinary_and_its_iterations_count(crosslinked):
    its_o, s_o = bd_steps(crosslinked, False)
    restarts = []
    its_r, s_r = bd_steps(crosslinked, True, stall=2, restarts=restarts)
    b = crosslinked.model.node_boundary
    assert restarts == [3]  # every step stalls after one update
    assert np.abs(s_o[0][b] - s_r[0][b]).max() < 1e-8
    assert its_r == its_o + 3  # the stalled attempts' iterations are added


# 0.1 s of a paper-density 3 um box: 23 filaments, 1311 unknowns (the refine-mode PARDISO path)
SMALL_ASSEMBLY = """
seed: 7
box: [3.0, 3.0, 3.0]
filaments: {count: 23, length: 4.0, elements: 4}
linkers: {count: 270, free_binding: sphere}
assemble: {time: 0.1, dt: 0.01, checkpoint_every: 5}
"""


def test_the_newton_key_selects_the_variant_of_an_assembly(tmp_path):
    """``assemble.newton``: the same network (0.1 s of a paper-density 3 um box) in fewer Newton
    iterations with the mixed variant."""
    from pipelines import checkpoint
    from pipelines.assemble import assemble
    from pipelines.config import loads_yaml
    runs = {}
    for variant in ("ordinary", "mixed"):
        cfg = loads_yaml(SMALL_ASSEMBLY)
        # tol_res 1e-8 ||F_noise||: both variants' states within ~1e-9 um of the exact step (at the
        # default 1e-6, within the estimated increment's tol_inc = 1e-6 um only)
        cfg["assemble"].update(newton=variant, tol_res=1e-8)
        out = assemble(cfg, tmp_path / variant, 0, progress=False)
        runs[variant] = checkpoint.read(out, "assemble")
    (ao, go), (am, gm) = runs["ordinary"], runs["mixed"]
    assert np.array_equal(go["linkers"]["state"], gm["linkers"]["state"])
    assert np.nanmax(np.abs(go["filaments"]["node_position"] - gm["filaments"]["node_position"])) < 1e-8
    print(f"iterations: ordinary {int(ao['newton_iterations'])}, mixed {int(am['newton_iterations'])}")
    assert int(am["newton_iterations"]) < int(ao["newton_iterations"])


def test_reusing_factors_in_an_assembly_gives_the_same_network_with_fewer_factorizations(tmp_path, monkeypatch):
    """``assemble.reuse_factors``: a converging iterate's tangent solved with the last factors,
    refined against it (0.1 s of a paper-density 3 um box, 1311 unknowns: the refine-mode PARDISO
    path).  The same binding decisions and positions to the Newton tolerance, fewer fresh
    factorizations."""
    from beamfem import linsolve
    from pipelines import checkpoint
    from pipelines.assemble import assemble
    from pipelines.config import loads_yaml
    fresh = {"n": 0}
    orig = linsolve.CheckedSolver.factorize

    def counted(self, A, reuse=False):
        n0 = self.reuses
        try:
            return orig(self, A, reuse=reuse)
        finally:
            fresh["n"] += self.reuses == n0
    monkeypatch.setattr(linsolve.CheckedSolver, "factorize", counted)
    runs = {}
    for reuse in (False, True):
        cfg = loads_yaml(SMALL_ASSEMBLY)
        cfg["assemble"]["reuse_factors"] = reuse
        fresh["n"] = 0
        out = assemble(cfg, tmp_path / str(reuse), 0, progress=False)
        runs[reuse] = checkpoint.read(out, "assemble"), fresh["n"]
    ((ao, go), fo), ((ar, gr), fr) = runs[False], runs[True]
    assert np.array_equal(go["linkers"]["state"], gr["linkers"]["state"])
    assert np.nanmax(np.abs(go["filaments"]["node_position"] - gr["filaments"]["node_position"])) < 1e-8
    print(f"fresh factorizations: {fo} without reuse, {fr} with ({int(ao['newton_iterations'])} / "
          f"{int(ar['newton_iterations'])} Newton iterations)")
    assert fr < fo


def test_a_failed_mixed_solve_is_redone_ordinary_unless_told_not_to():
    """``newton.newton(mixed=True)``: a mixed attempt that stalls is redone with ordinary Newton
    from the saved state (``redo_ordinary=True``, the default); with False the stall is the solve's
    failure (a NewtonFailure, the state restored) and no ordinary attempt runs.  The problem:
    R(u) = u^3 + u - 2 (root u = 1), K = 3 u^2 + 1; the mixed attempt's watch stalls at once."""
    import scipy.sparse as sp

    from beamfem.linsolve import make_solver
    from beamfem.newton import NewtonFailure, NewtonSettings, System, newton
    u, calls = np.zeros(1), []

    class Stalling:  # a MixedStresses whose watch stalls at the first update's residual
        def reset(self):
            self.seen = 0

        def watch(self, rn):
            calls.append("watch")
            self.seen += 1
            if self.seen > 1:
                raise MixedStall("no progress")

        def update(self, du):
            calls.append("update")

    def evaluate(tangent):
        R = u ** 3 + u - 2.0
        return R, (sp.csr_matrix(np.diag(3 * u ** 2 + 1.0)) if tangent else None)

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)
    system = System(evaluate, apply, lambda: u.copy(), lambda s: u.__setitem__(slice(None), s),
                    (none, none, none), make_solver("dense"), 2.0, stresses=Stalling())
    counters = {}
    its = newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12), counters, mixed=True)
    assert calls == ["watch", "update", "watch"] and counters["mixed_restarts"] == 1
    assert abs(u[0] - 1.0) < 1e-12 and counters["iterations"] == its + 1  # the stalled update counts
    u[:] = 0.0
    calls.clear()
    with pytest.raises(NewtonFailure, match="mixed"):
        newton(system, NewtonSettings(), {}, mixed=True, redo_ordinary=False)
    assert calls == ["watch", "update", "watch"] and u[0] == 0.0  # restored to the start state

