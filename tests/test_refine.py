"""h-refinement of filaments (pipelines/network/refine.py) and the adaptive pull (pipelines/pull_refine.py)."""
import numpy as np
import pytest

from pipelines import checkpoint
from pipelines.equilibrate import equilibrate, load_network
from pipelines.mechanics import Mechanics
from pipelines.network.refine import crosslink_stations, element_rotation_angles, map_point, refined, \
    with_crosslink_nodes
from pipelines import pull as P
from pipelines import pull_continuation as PC
from pipelines import pull_refine as PR
from pipelines import pull_record as PRec
from pipelines import pull_setup as PS
from tests.h5_compare import assert_same_content
from tests.test_pull import build_network


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("refine")
    build_network(d / "assembled.h5")
    equilibrate(d, progress=False)
    return d


def test_reference_state_refines_exactly(run):
    """Refining a stress-free (reference) network gives a stress-free network."""
    net, _, _ = load_network(run / "assembled.h5", "assemble")
    net.model.set_state(net.model.reference)
    cl = net.crosslinks
    cl.elem, cl.xi, cl.Q, cl.shift, cl.L0 = cl.elem[:0], cl.xi[:0], cl.Q[:0], cl.shift[:0], cl.L0[:0]
    net2, _ = refined(net, [0, 3, 5])
    assert net2.model.elements.n == net.model.elements.n + 3 * 3
    res, _ = net2.model.evaluate(False)
    assert np.abs(res).max() < 1e-9


def test_refined_deformed_network_keeps_centreline_spots_and_links(run):
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    fil = [1, 2, 7]
    p1, g1 = net.spot_states()
    net2, emap = refined(net, fil)
    p2, g2 = net2.spot_states()
    np.testing.assert_allclose(p2, p1, atol=1e-12)  # the cubic centreline is reproduced exactly
    # the triad field only to interpolation accuracy: spot g1 vectors close, not equal
    assert 0 < np.abs(g2 - g1).max() < 0.05
    # every crosslink end sits at the same material point
    cl, c2 = net.crosslinks, net2.crosslinks
    for k in range(cl.n):
        for j in range(2):
            assert (c2.elem[k, j], c2.xi[k, j]) == map_point(emap, int(cl.elem[k, j]), float(cl.xi[k, j]))
    s1, s2 = net.crosslink_topology()["s"], net2.crosslink_topology()["s"]
    np.testing.assert_allclose(s2, s1, atol=1e-12)
    # re-equilibrated, the refined network's energy is within a few per cent of the original
    E1 = Mechanics(net).elastic_energy()
    mech = Mechanics(net2)
    mech.relax(1.0, 1e-8)
    assert mech.residual_norms()[0] <= 1e-8
    assert abs(mech.elastic_energy() - E1) < 0.05 * E1


def test_rotation_angles_of_a_rigid_rotation_are_zero(run):
    net, _, _ = load_network(run / "assembled.h5", "assemble")
    m = net.model
    m.set_state(m.reference)
    assert element_rotation_angles(m).max() < 1e-7


def test_adaptive_pull_refines_and_restarts(run, monkeypatch, tmp_path):
    """A pull whose first attempt fails restarts on a refined network and records it."""
    import shutil
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    calls = []
    real = PC.run_pull

    def flaky(setup, direction, out_path, realization=0, progress=True, refinement=None, warm=(), **resume):
        calls.append(setup.model.elements.n)
        if len(calls) == 1:
            setup.model.set_state(setup.reference_state)
            raise PC.PullError("synthetic failure")
        return real(setup, direction, out_path, realization, progress, refinement, warm, **resume)

    monkeypatch.setattr(PR, "run_pull", flaky)
    monkeypatch.setattr(PR, "element_rotation_angles", lambda m: np.where(np.arange(m.elements.n) == 4, 2.0, 0.1))
    (path,) = P.pull(tmp_path, ["+n1"], {"pull": {"levels": [0.5, 2.0]}}, progress=False)
    attrs, g = checkpoint.read(path, "pull")
    assert calls == [48, 51]  # filament of element 4 (3 elements) halved
    assert attrs["refinement_rounds"] == 1 and list(attrs["refined_filaments"]) == [1]
    L = g["levels"]
    F = np.asarray(attrs["force_direction"])[None] * L["force_pN"][:, None]
    # force balance to the residual: |S + F v| <= sqrt(n) ||R_free|| (finish_checks), n < 10 per node
    n = 10 * len(g["filaments"]["node_position"])
    err = np.linalg.norm(L["reaction_sum"] + F, axis=1)
    assert np.all(err <= np.sqrt(n) * L["residual_norm"] + 1e-12 * np.abs(F).max())
    assert len(g["filaments"]["element_nodes"]) == 51


def test_adaptive_pull_gives_up_after_the_last_round(run, monkeypatch, tmp_path):
    import shutil
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")

    def failing(setup, *a, **k):
        raise PC.PullError("synthetic failure")

    monkeypatch.setattr(PR, "run_pull", failing)
    with pytest.raises(PC.PullError, match="after 0 refinement"):
        P.pull(tmp_path, ["+t"], {"pull": {"levels": [0.5], "refine_rounds": 0}}, progress=False)


def test_refinement_rerun_gives_the_refined_networks_equilibria(run, monkeypatch, tmp_path):
    """A pull that fails at its third level and reruns on the refined network (the levels reached
    offered as guesses) records the same equilibria as a pull on that refined network from zero
    force (both converged to tol_res = 1e-9 of the force, above the residual's round-off floor of
    ~1e-10 pN on this network: agreement to 1e-7 um allows for the conditioning of the
    displacement), with the force balance at every level."""
    import shutil
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    levels = [0.5, 2.0, 5.0, 10.0]
    net, _, _ = load_network(tmp_path / "equilibrated.h5", "equilibrate",
                             {"pull": {"levels": levels}, "numerics": {"pull": {"tol_res": 1e-9, "tol_inc": 1e-10}}})
    setup = PS.PullSetup(net)
    real_record, calls = PRec.Recorder.record, []

    def failing_third(self, F, iterations):  # the first attempt fails at the third level
        calls.append(F)
        if len(calls) == 3:
            raise PC.PullError("synthetic failure at the third level")
        return real_record(self, F, iterations)

    monkeypatch.setattr(PRec.Recorder, "record", failing_third)
    monkeypatch.setattr(PR, "element_rotation_angles", lambda m: np.where(np.arange(m.elements.n) == 4, 2.0, 0.1))
    warm_path = PR.run_adaptive(setup, "+n1", tmp_path / "warm.h5", progress=False)
    monkeypatch.setattr(PRec.Recorder, "record", real_record)
    attrs, g = checkpoint.read(warm_path, "pull")
    refined_filaments = list(attrs["refined_filaments"])
    assert attrs["refinement_rounds"] == 1 and 1 in refined_filaments
    cold_setup = PR.refined_setup(PS.PullSetup(net), refined_filaments)
    cold_path = PC.run_pull(cold_setup, "+n1", tmp_path / "cold.h5", progress=False)
    _, gc = checkpoint.read(cold_path, "pull")
    W, C = g["levels"], gc["levels"]
    np.testing.assert_array_equal(W["force_pN"], levels)
    np.testing.assert_allclose(W["load_point_displacement"], C["load_point_displacement"], atol=1e-7)
    np.testing.assert_allclose(W["node_displacement"], C["node_displacement"], atol=1e-7)
    F = np.asarray(attrs["force_direction"])[None] * W["force_pN"][:, None]
    # each level met the Newton test itself (not its round-off acceptance), and the imbalance, the
    # sum of the free residual's position components, is within the same bound
    assert np.all(W["residual_norm"] <= attrs["tol_res"] * W["force_pN"])
    assert np.all(np.linalg.norm(W["reaction_sum"] + F, axis=1) <= attrs["tol_res"] * W["force_pN"])


def test_mapped_coarse_solution_is_tried_when_the_direct_step_fails(run, monkeypatch):
    """``_reach_level`` with a guess: the direct continuation step comes first; when it fails, the
    coarse equilibrium mapped onto the refined elements (``mapped_states``) is solved from, without
    step cuts, and converges to the refined network's equilibrium.  (Not in fewer iterations in
    general: here the refined filaments' solution is 0.03 um and 0.28 rad away from the coarse
    one, the discretization error that refinement removes; the guess pays where it carries the
    pull past a limit point the coarse pull had to relax through.)"""
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    coarse = PS.PullSetup(net)
    mech = coarse.mechanics()
    _, f = coarse.unit_force_vector("+n1")
    PC._reach_level(coarse, mech, f, 0.0, 5.0, "")
    states = [coarse.model.state()]
    fine = PR.refined_setup(coarse, [1, 2])
    (guess,) = PR.mapped_states(coarse, fine, [1, 2], states)
    mf = fine.mechanics()
    _, ff = fine.unit_force_vector("+n1")
    its_cold = PC._reach_level(fine, mf, ff, 0.0, 5.0, "")
    r_cold = fine.model.node_r.copy()
    fine.model.set_state(fine.reference_state)
    real, calls = mf.newton_static, []

    def direct_step_fails(*a, **k):
        calls.append(1)
        if len(calls) == 1:
            raise PC.NewtonFailure("synthetic failure of the direct step")
        return real(*a, **k)

    monkeypatch.setattr(mf, "newton_static", direct_step_fails)
    its_warm = PC._reach_level(fine, mf, ff, 0.0, 5.0, "", guess)
    assert len(calls) == 2  # the failed direct step, then the guess (no cuts)
    assert 0 < its_warm <= fine.p["max_iter"] and its_cold > 0
    np.testing.assert_allclose(fine.model.node_r, r_cold, atol=1e-7)


@pytest.mark.parametrize("relax_after_cuts, at", [(1, 0.5), (6, 0.25)])
def test_folded_iterates_end_a_level_in_the_fold_error(run, monkeypatch, relax_after_cuts, at):
    """Newton iterates that fold an element (``FOLD_LIMIT`` lowered so that any bending folds, one
    iteration per solve so that every trial fails): the level ends in the fold error, naming the
    trial force, instead of the relaxation; at the last cut (``relax_after_cuts`` 1: 1.0 and 0.5
    of the level fail) or, with cuts left, after ``FOLD_CUTS`` = 3 failures (1.0, 0.5, 0.25)."""
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate",
                             {"numerics": {"pull": {"max_iter": 1, "relax_after_cuts": relax_after_cuts}}})
    setup = PS.PullSetup(net)
    mech = setup.mechanics()
    mech.watch_rotations = True
    _, f = setup.unit_force_vector("+n1")
    monkeypatch.setattr(PC, "FOLD_LIMIT", 1e-6)
    relaxed = []

    def relax(*a, **k):
        relaxed.append(a)
        raise PC.NewtonFailure("stand-in relaxation")
    monkeypatch.setattr(mech, "relax", relax)
    with pytest.raises(PC.PullError, match=rf"force level 1 pN: no equilibrium at {at:g} pN: Newton iterates fold"):
        PC._reach_level(setup, mech, f, 0.0, 1.0, "")
    assert relaxed == []
    monkeypatch.setattr(PC, "FOLD_LIMIT", 2.8)  # no fold: the relaxation is the last resort
    mech.worst_rotation = np.zeros(0)
    setup.model.set_state(setup.reference_state)
    last = 1.0 / 2 ** min(relax_after_cuts, setup.p["max_cuts"])
    with pytest.raises(PC.PullError, match=rf"no equilibrium at {last:g} pN \(Newton: .*; relaxation: stand-in relaxation\)"):
        PC._reach_level(setup, mech, f, 0.0, 1.0, "")
    assert len(relaxed) == 1 and relaxed[0][0] == last


def test_prerefine_halves_every_element_before_the_pull(run, tmp_path):
    import shutil
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    (path,) = P.pull(tmp_path, ["+t"], {"pull": {"levels": [0.5, 2.0], "prerefine": 1}}, progress=False)
    attrs, g = checkpoint.read(path, "pull")
    assert attrs["prerefine"] == 1 and attrs["refinement_rounds"] == 0
    assert len(g["filaments"]["element_nodes"]) == 2 * 48
    L = g["levels"]
    F = np.asarray(attrs["force_direction"])[None] * L["force_pN"][:, None]
    # the pull's own acceptance: the imbalance is the free residual's position sum (test_pull)
    assert np.all(np.linalg.norm(L["reaction_sum"] + F, axis=1) <= attrs["tol_res"] * L["force_pN"])



@pytest.mark.parametrize("refine_at,refine", [("start", 1), ("end", 1), ("end", 2)])
def test_equilibrate_refine_gives_a_refined_equilibrium_that_pulls(run, tmp_path, refine_at, refine):
    """``equilibrate.refine: n`` (refined before or after the coarse relaxation): 2^n times the
    elements, spots and crosslinks kept, a static residual below the tolerance (recomputed here),
    and a pull from it with force balance."""
    import shutil
    shutil.copy(run / "assembled.h5", tmp_path / "assembled.h5")
    out = equilibrate(tmp_path, {"equilibrate": {"refine": refine, "refine_at": refine_at}}, progress=False)
    attrs, g = checkpoint.read(out, "equilibrate")
    _, g0 = checkpoint.read(run / "equilibrated.h5", "equilibrate")
    assert attrs["refine"] == refine and attrs["refine_at"] == refine_at
    assert attrs["iterations_attempted"] >= attrs["iterations"] > 0
    assert attrs["converged"] and attrs["residual_norm"] <= attrs["tolerance"]
    net, _, _ = load_network(out, "equilibrate")
    assert Mechanics(net).residual_norms()[0] <= attrs["tolerance"]
    assert len(g["filaments"]["element_nodes"]) == 2 ** refine * len(g0["filaments"]["element_nodes"])
    assert g["crosslinks"]["reference_length"].shape == g0["crosslinks"]["reference_length"].shape
    (path,) = P.pull(tmp_path, ["-n2"], {"pull": {"levels": [0.5, 5.0]}}, progress=False)
    pa, pg = checkpoint.read(path, "pull")
    L = pg["levels"]
    F = np.asarray(pa["force_direction"])[None] * L["force_pN"][:, None]
    assert np.all(np.linalg.norm(L["reaction_sum"] + F, axis=1) <= pa["tol_res"] * L["force_pN"])
    assert len(pg["filaments"]["element_nodes"]) == len(g["filaments"]["element_nodes"])


def crosslink_points(net):
    """Positions (n, 2, 3) of the crosslinks' attachment points."""
    from beamfem import post
    m, cl = net.model, net.crosslinks
    return np.array([[post.point_values(m, int(cl.elem[k, j]), float(cl.xi[k, j]))["position"] for j in range(2)]
                     for k in range(cl.n)])


def test_crosslink_nodes_put_a_node_at_every_attachment_and_keep_the_state(run, tmp_path):
    """``with_crosslink_nodes``: every crosslink end farther than the gap from an old node gets a
    node (its xi = +-1), the others stay inside their element; the centreline (spots) and the
    attachment points are unchanged, the triads at the attachments too; the old nodes stay; the
    discretization survives a save and load, and a halving of it halves every element."""
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    gap = 0.02
    net2 = with_crosslink_nodes(net, gap)
    m, m2 = net.model, net2.model
    topo = net.crosslink_topology()
    for f, (fo, fn) in enumerate(zip(m.filaments, m2.filaments)):
        old_b = np.append(fo.s_start, fo.length)
        new_b = np.append(fn.s_start, fn.length)
        assert np.abs(old_b[:, None] - new_b[None]).min(axis=1).max() <= 1e-12  # the old boundaries are kept
        for s in topo["s"][topo["filament"] == f]:
            assert np.abs(new_b - s).min() <= max(gap, 1e-12)
    on_node = np.abs(np.abs(net2.crosslinks.xi) - 1.0) <= 1e-9
    assert on_node.mean() > 0.5
    np.testing.assert_allclose(crosslink_points(net2), crosslink_points(net), atol=1e-12)
    p1, g1 = net.spot_states()
    p2, g2 = net2.spot_states()
    np.testing.assert_allclose(p2, p1, atol=1e-12)
    assert m2.elements.n == m.elements.n + int(sum(len(b) - 1 - len(f.elements) for b, f in
                                                  zip(crosslink_stations(net, gap), m.filaments) if b is not None))
    net2.save(tmp_path / "x.h5", "equilibrate", {"realization": 0})
    net3, _, _ = load_network(tmp_path / "x.h5", "equilibrate")
    np.testing.assert_allclose(net3.model.elements.l, m2.elements.l, rtol=1e-12)
    for a, b in zip(net3.model.state(), m2.state()):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(Mechanics(net3).static_residual(), Mechanics(net2).static_residual(), atol=1e-12)
    net4, _ = refined(net2, range(len(m2.filaments)))
    np.testing.assert_allclose(net4.model.elements.l, np.repeat(m2.elements.l, 2) / 2, rtol=1e-12)
    np.testing.assert_allclose(crosslink_points(net4), crosslink_points(net), atol=1e-12)


def test_equilibrate_with_crosslink_nodes_pulls_and_analyses(run, tmp_path):
    """``equilibrate.crosslink_nodes``: an equilibrium below the tolerance on the new elements,
    a pull with force balance on them, and the analysis' assembly measure maps every solved
    element into one assembly element (their lengths sum to the assembly's)."""
    import shutil
    from pipelines.analysis.loading import read_pull
    shutil.copy(run / "assembled.h5", tmp_path / "assembled.h5")
    out = equilibrate(tmp_path, {"equilibrate": {"refine": 1, "crosslink_nodes": True}}, progress=False)
    attrs, g = checkpoint.read(out, "equilibrate")
    _, g0 = checkpoint.read(run / "equilibrated.h5", "equilibrate")
    assert attrs["crosslink_nodes"] and attrs["converged"]
    assert len(g["filaments"]["element_nodes"]) > 2 * len(g0["filaments"]["element_nodes"])
    net, _, _ = load_network(out, "equilibrate")
    assert Mechanics(net).residual_norms()[0] <= attrs["tolerance"]
    (path,) = P.pull(tmp_path, ["+n1"], {"pull": {"levels": [0.5, 5.0]}}, progress=False)
    pa, pg = checkpoint.read(path, "pull")
    L = pg["levels"]
    F = np.asarray(pa["force_direction"])[None] * L["force_pN"][:, None]
    # the imbalance is the sum of the free residual's position components: within tol_res F
    assert np.all(np.linalg.norm(L["reaction_sum"] + F, axis=1) <= pa["tol_res"] * L["force_pN"])
    pull_ = read_pull(path, tmp_path.name, "assembly")
    S = pull_.summing_matrix()
    assert np.all(S.sum(axis=0) == 1)
    np.testing.assert_allclose(pull_.measure_length(), np.asarray(g0["filaments"]["element_length"]), rtol=1e-9)


def test_equilibrate_refine_at_end_needs_the_static_method(run, tmp_path):
    import shutil
    from pipelines.config import ConfigError
    shutil.copy(run / "assembled.h5", tmp_path / "assembled.h5")
    with pytest.raises(ConfigError, match="refine_at"):
        equilibrate(tmp_path, {"equilibrate": {"refine": 1, "refine_at": "end", "method": "damped"}}, progress=False)
    with pytest.raises(ConfigError, match="equilibrate.refine_at"):
        equilibrate(tmp_path, {"equilibrate": {"refine": 1, "refine_at": "later"}}, progress=False)
    assert not (tmp_path / "equilibrated.h5").exists()


def test_levels_near_counts_the_radii_that_reach_each_filament(run):
    """``levels_near`` against a direct loop over the filaments' boundary nodes (minimum image)."""
    from pipelines.network.refine import levels_near
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    m, box = net.model, net.scene.box
    point = m.node_r[np.nonzero(m.node_boundary)[0][5]] + np.array([0.1, -0.2, 0.3])
    radii = [1.6, 0.9, 0.4]
    levels = levels_near(net, point, radii)
    for f, fil in enumerate(m.filaments):
        nodes = np.unique(m.elements.nodes[fil.elements, :2])
        d = min(np.linalg.norm((m.node_r[n] - point) - box * np.round((m.node_r[n] - point) / box)) for n in nodes)
        assert levels[f] == sum(d < r for r in radii)
    assert levels.max() == 3 and levels.min() < levels.max()  # the check sees more than one level


def test_refine_near_halves_only_the_filaments_near_the_load(run, tmp_path):
    """``pull.refine_near``: filaments within each radius halved once more, the rest as they were;
    the refined network is in equilibrium at zero force (tiny first level), forces balance."""
    import shutil
    from pipelines.network.refine import levels_near
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    radii = [1.5, 0.75]
    (path,) = P.pull(tmp_path, ["+t"], {"pull": {"levels": [0.5, 2.0], "refine_near": radii}}, progress=False)
    attrs, g = checkpoint.read(path, "pull")
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    expected = levels_near(net, PS.PullSetup(net).load_point0, radii)
    n0 = np.asarray(net.n_elements)
    np.testing.assert_array_equal(g["filaments"]["elements_per_filament"], n0 * 2 ** expected)
    assert 0 < (expected > 0).sum() < len(expected)
    np.testing.assert_allclose(attrs["refine_near_um"], radii)
    L = g["levels"]
    F = np.asarray(attrs["force_direction"])[None] * L["force_pN"][:, None]
    # the pull's own acceptance: the imbalance is the free residual's position sum (test_pull)
    assert np.all(np.linalg.norm(L["reaction_sum"] + F, axis=1) <= attrs["tol_res"] * L["force_pN"])
    # the refined network is kept for the network's later pulls; loaded, it gives the same pull
    cache = PR.local_setup_path(tmp_path)
    assert checkpoint.is_complete(cache, PR.LOCAL_STAGE)
    other = tmp_path / "again"
    other.mkdir()
    for f in ("equilibrated.h5", cache.name):
        shutil.copy(tmp_path / f, other / f)
    stamp = (other / cache.name).stat().st_mtime_ns
    (again,) = P.pull(other, ["+t"], {"pull": {"levels": [0.5, 2.0], "refine_near": radii}}, progress=False)
    assert (other / cache.name).stat().st_mtime_ns == stamp  # loaded, not recomputed
    assert_same_content(path, again)
    # other radii: another key, recomputed
    P.pull(other, ["+t"], {"pull": {"levels": [0.5], "refine_near": [1.0]}}, progress=False, force=True)
    assert checkpoint.read(other / cache.name, PR.LOCAL_STAGE)[0]["key"] != checkpoint.read(cache, PR.LOCAL_STAGE)[0]["key"]


def test_row_quaternion_products_compose_rotations():
    """``quat_mul_rows`` (``mapped_states``' rotation composition): row i is ``quat_mul(p[i], q[i])``
    bit for bit, and R(p q) = R(p) R(q)."""
    from beamfem import _rotations as rot
    rng = np.random.default_rng(4)
    p, q = rng.normal(size=(2, 50, 4))
    p /= np.linalg.norm(p, axis=1)[:, None]
    q /= np.linalg.norm(q, axis=1)[:, None]
    pq = rot.quat_mul_rows(p, q)
    for i in range(50):
        np.testing.assert_array_equal(pq[i], rot.quat_mul(p[i], q[i]))
        np.testing.assert_allclose(rot.rotmat_from_quat(pq[i]),
                                   rot.rotmat_from_quat(p[i]) @ rot.rotmat_from_quat(q[i]), rtol=0, atol=1e-14)
