"""Equilibrate and pull (pipelines/equilibrate.py, pipelines/pull.py, pipelines/mechanics.py).

The network: 16 filaments of 3 um (3 HSR elements) in a 3 um periodic box, thermally bent for
0.05 s, then crosslinked where spots of different filaments are closer than 0.4 um (minimum image,
one link per spot): one connected cluster of ~110 crosslinks, born stress-free in the bent state, so
the equilibrated network is prestressed.  Built in seconds (no linker kinetics needed here).
"""
import shutil
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from beamfem.loads import PointLoad
from beamfem.static import StaticProblem
from cli.main import app
from pipelines import checkpoint
from pipelines.analysis.synthetic import crosslinked_network
from pipelines.equilibrate import equilibrate, load_network, scene_of
from pipelines.inspect import summarize
from pipelines.mechanics import Mechanics
from pipelines.network.state import Network
from pipelines.pull import pull
from pipelines.pull_continuation import run_pull
from pipelines.pull_setup import PullSetup
from pipelines.scene import parse_scene

DIRS = ("+t", "-t", "+n1", "-n1", "+n2", "-n2")


def build_network(path, n=16, box=3.0, seed=3, cutoff=0.4, bd_steps=5):
    cfg = {"seed": seed, "box": [box] * 3, "filaments": {"count": n, "length": 3.0, "elements": 3},
           "linkers": {"count": 0}, "assemble": {"time": 0.0}}
    net = crosslinked_network(cfg, 0, cutoff, bd_steps)
    net.save(path, "assemble", {"realization": 0})
    return net


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("net")
    build_network(d / "assembled.h5")
    equilibrate(d, progress=False)
    return d


@pytest.fixture(scope="module")
def pulls(run):
    """All six directions at three levels."""
    paths = pull(run, "all", {"pull": {"levels": [0.5, 5.0, 50.0]}}, progress=False)
    return {p.name[5:-3]: p for p in paths}


def levels(path):
    attrs, g = checkpoint.read(path, "pull")
    return attrs, g["levels"]


def setup_for(run, **pull_cfg):
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate", {"pull": pull_cfg})
    return PullSetup(net)


# --- equilibrate ---------------------------------------------------------------------------------

def test_equilibrate_reports_the_unregularized_static_residual(run):
    attrs, _ = checkpoint.read(run / "equilibrated.h5", "equilibrate")
    assert attrs["method"] == "static" and attrs["converged"]
    assert attrs["residual_norm"] <= attrs["tolerance"]
    assert attrs["assembled_elastic_energy_aJ"] > attrs["elastic_energy_aJ"] > 1e-3  # prestressed
    # independent check with beamfem's plain StaticProblem (no drag, no regularization)
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    sp = StaticProblem(net.model, [], np.zeros(net.model.ndof, bool), extra=[net.crosslinks])
    R, _ = sp.evaluate(tangent=False)
    assert np.linalg.norm(R) == pytest.approx(attrs["residual_norm"], rel=1e-6, abs=1e-13)
    # the assembled state was far from equilibrium
    net0, _, _ = load_network(run / "assembled.h5", "assemble")
    assert Mechanics(net0).residual_norms()[0] > 1e4 * attrs["residual_norm"]


def test_damped_relaxation_is_the_paper_protocol_and_stores_its_residual(run, tmp_path):
    shutil.copy(run / "assembled.h5", tmp_path / "assembled.h5")
    c = time.process_time()
    p = equilibrate(tmp_path, {"equilibrate": {"time": 0.05}}, method="damped", progress=False)
    cpu = time.process_time() - c
    attrs, _ = checkpoint.read(p, "equilibrate")
    assert attrs["method"] == "damped" and attrs["steps"] == 5
    # the stage's CPU time, loading included: within the call's
    assert 0 < attrs["cpu_time_total_s"] <= cpu
    assert attrs["relaxation_time_s"] == pytest.approx(0.05)
    assert attrs["time_s"] == pytest.approx(0.05 + 0.05)
    assert not attrs["converged"] and attrs["residual_norm"] > attrs["tolerance"]


def test_the_damped_steps_are_solved_to_their_own_tolerances(run, tmp_path):
    """``numerics.equilibrate.damped_tol`` and ``tol_inc`` decide when a damped time step's Newton
    solve stops: looser ones take fewer iterations, and the end states differ by about what each
    step's accepted error allows (the damped flow contracts, so step errors do not grow)."""
    its, r = {}, {}
    for tol in (1e-10, 1e-3):
        d = tmp_path / f"tol_{tol:g}"
        d.mkdir()
        shutil.copy(run / "assembled.h5", d / "assembled.h5")
        cfg = {"equilibrate": {"time": 0.05}, "numerics": {"equilibrate": {"damped_tol": tol, "tol_inc": tol}}}
        p = equilibrate(d, cfg, method="damped", progress=False)
        attrs, _ = checkpoint.read(p, "equilibrate")
        net, _, _ = load_network(p, "equilibrate")
        its[tol], r[tol] = attrs["iterations"], net.model.node_r[net.model.node_boundary]
    assert its[1e-3] < its[1e-10], its
    assert 0 < np.abs(r[1e-3] - r[1e-10]).max() < 1e-2


# --- pull: balances --------------------------------------------------------------------------------

def test_global_force_balance_every_level(pulls):
    for d in DIRS:
        attrs, L = levels(pulls[d])
        F, v = L["force_pN"], attrs["force_direction"]
        np.testing.assert_allclose(F, [0.5, 5.0, 50.0])
        err = np.abs(L["reaction_sum"] + F[:, None] * v).max(axis=1) / F
        # the imbalance is minus the sum of the free residual's position components, and Newton
        # stops at ||R|| <= tol_res F (the sum of n components may exceed the norm by sqrt(n) at
        # most; the residual's signs cancel, so it stays within the norm itself)
        assert err.max() <= attrs["tol_res"], (d, err)


def test_small_force_moves_the_load_point_along_the_force(pulls):
    for d in DIRS:
        attrs, L = levels(pulls[d])
        u = L["load_point_displacement"][0]
        assert u @ attrs["force_direction"] > 1e-3 * np.linalg.norm(u) > 0, d


def test_directions_are_an_orthonormal_frame_at_the_load_point(pulls, run):
    vs = {d: levels(pulls[d])[0]["force_direction"] for d in DIRS}
    for a in ("t", "n1", "n2"):
        np.testing.assert_allclose(vs["+" + a], -vs["-" + a], atol=1e-15)
    M = np.array([vs["+t"], vs["+n1"], vs["+n2"]])
    np.testing.assert_allclose(M @ M.T, np.eye(3), atol=1e-12)
    attrs, g = checkpoint.read(pulls["+t"], "pull")
    # the loaded filament is the one whose midpoint is nearest the box centre; load at its midpoint
    assert attrs["load_s"] == pytest.approx(1.5)
    np.testing.assert_allclose(g["reference"]["load_point"] @ vs["+t"], g["reference"]["load_point"] @ attrs["tangent"])


def test_pull_residual_is_the_unregularized_static_one(pulls, run):
    """Rebuild the final state from the file and evaluate beamfem's plain StaticProblem."""
    attrs, g = checkpoint.read(pulls["+n1"], "pull")
    scene = parse_scene(__import__("yaml").safe_load(attrs["config_yaml"]))
    net, _, _ = Network.load(pulls["+n1"], scene, "pull")
    setup = setup_for(run)
    load = PointLoad(int(attrs["load_element"]), float(attrs["load_xi"]), 50.0 * attrs["force_direction"], np.zeros(3))
    sp = StaticProblem(net.model, [load], setup.fixed, extra=[net.crosslinks])
    sp.factor = 1.0
    R, _ = sp.evaluate(tangent=False)
    R[setup.fixed] = 0.0
    assert np.linalg.norm(R) == pytest.approx(g["levels"]["residual_norm"][-1], rel=1e-5, abs=1e-13)
    assert np.linalg.norm(R) <= attrs["tol_res"] * 50.0  # Newton's own acceptance at 50 pN
    reac = sp.reactions()[setup.pinned_r].reshape(-1, 3).sum(axis=0)
    np.testing.assert_allclose(reac, g["levels"]["reaction_sum"][-1], rtol=1e-9, atol=1e-12)


def test_energy_balance_work_equals_stored_energy(run):
    """W = int F.du along the load path (trapezoid) equals the increase of elastic energy; the
    mismatch is the O(dF^2) trapezoid error (it drops ~4x when the steps are halved)."""
    errs, works = [], []
    for n in (20, 40):
        setup = setup_for(run, levels=np.linspace(4.0 / n, 4.0, n).tolist())
        p = run_pull(setup, "+n1", run / f"energy_{n}.h5", progress=False)
        attrs, L = levels(p)
        F = np.concatenate([[0.0], L["force_pN"]])
        u = np.concatenate([np.zeros((1, 3)), L["load_point_displacement"]]) @ attrs["force_direction"]
        W = np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(u))
        dE = L["elastic_energy"][-1]
        errs.append(abs(W - dE) / dE)
        works.append(W)
    assert errs[1] < 1e-3, errs
    assert 3.0 < errs[0] / errs[1] < 5.0, errs  # second order in the step
    richardson = (4 * works[1] - works[0]) / 3
    assert abs(richardson - dE) / dE < 2e-5, (richardson, dE)


def test_maxwell_betti_reciprocity(run):
    """u_j . b under F a at point i equals u_i . a under F b at point j (linear regime)."""
    base = setup_for(run)
    m = base.model
    free_nodes = set(np.nonzero(m.node_boundary)[0]) - set(base.pinned.tolist())
    points = []  # two free boundary nodes (s = 1 or 2 um) on different filaments of the cluster
    for f in [base.filament] + [f for f in np.nonzero(base.in_cluster)[0] if f != base.filament]:
        for s in (1.0, 2.0):
            e, xi = m.locate(int(f), s)
            node = int(m.elements.nodes[e, 1 if xi > 0 else 0])
            if node in free_nodes:
                points.append((int(f), s, node))
                break
        if len(points) == 2:
            break
    (fi, si, node_i), (fj, sj, node_j) = points
    F = 1e-3

    def linear_response(f, s, direction, node):
        """Central difference (u(+F) - u(-F))/2 at `node`: cancels the quadratic term; and the unit force."""
        out = []
        for sign in "+-":
            p = run_pull(setup_for(run, levels=[F], filament=f, s=s), sign + direction, run / "mb.h5", progress=False)
            attrs, L = levels(p)
            out.append((L["node_displacement"][0, node], attrs["force_direction"]))
        return 0.5 * (out[0][0] - out[1][0]), out[0][1]

    du_i, a = linear_response(fi, si, "n1", node_j)  # force F a at i, displacement at j
    du_j, b = linear_response(fj, sj, "n2", node_i)  # force F b at j, displacement at i
    u_j, u_i = du_i @ b, du_j @ a
    assert abs(u_i) > 1e-8
    assert u_j == pytest.approx(u_i, rel=1e-5)


def test_disconnected_parts_are_carried_over(run, tmp_path):
    """Filaments not connected to the loaded one keep their equilibrated state exactly."""
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    # a filament without crosslinks, far from the cluster's links: drop all links of filament 0
    topo = net.crosslink_topology()["filament"]
    keep = ~np.any(topo == 0, axis=1)
    cl = net.crosslinks
    cl.elem, cl.xi, cl.Q, cl.shift, cl.L0 = (a[keep] for a in (cl.elem, cl.xi, cl.Q, cl.shift, cl.L0))
    net.save(tmp_path / "equilibrated.h5", "equilibrate", {"realization": 0, "max_residual": 0.0})
    p = pull(tmp_path, ["+t"], {"pull": {"levels": [5.0]}}, progress=False)[0]
    attrs, g = checkpoint.read(p, "pull")
    assert 0 not in g["pull"]["cluster_filaments"]
    n0 = np.unique(net.model.elements.nodes[net.model.filaments[0].elements])
    disp = g["levels"]["node_displacement"][0, n0]
    assert np.all(np.nan_to_num(disp) == 0.0)
    assert np.abs(np.nan_to_num(g["levels"]["node_displacement"][0])).max() > 1e-4


@pytest.mark.parametrize("mode,res_key,inc_key", [("static", "tol_res", "tol_inc"),
                                                   ("dynamic", "ramp_tol_res", "ramp_tol_inc")])
def test_the_increment_tolerance_is_the_pulls_own_key(run, mode, res_key, inc_key):
    """``numerics.pull.tol_inc`` decides when a static level's Newton solve stops once its residual
    passes, ``ramp_tol_inc`` the same for a ramp step: a looser one takes fewer iterations and lands
    within it of the tight one's state (each accepted state is within its tolerance of the
    solution, by the estimated increment)."""
    its, uf = {}, {}
    for tol_inc in (1e-12, 1e-3):
        over = {"pull": {"levels": [0.5, 5.0], "mode": mode, "ramp_time": 0.02, "dt": 0.01},
                "numerics": {"pull": {res_key: 1e-4, inc_key: tol_inc}}}
        net, _, _ = load_network(run / "equilibrated.h5", "equilibrate", over)
        setup = PullSetup(net)
        if mode == "static":
            assert setup.mechanics().tol_inc == tol_inc
        attrs, L = levels(run_pull(setup, "+n1", run / f"tol_inc_{mode}_{tol_inc:g}.h5", progress=False))
        assert attrs[res_key] == 1e-4 and (mode == "static" or attrs[inc_key] == tol_inc)
        its[tol_inc], uf[tol_inc] = L["iterations"].sum(), L["load_point_displacement"] @ attrs["force_direction"]
    assert its[1e-3] < its[1e-12], its
    np.testing.assert_allclose(uf[1e-3], uf[1e-12], rtol=0, atol=2e-3)


def test_the_ramp_steps_do_not_use_the_static_levels_tolerances(run):
    """The ramp's steps are solved to ``ramp_tol_res`` / ``ramp_tol_inc`` alone: the static levels'
    ``tol_res`` / ``tol_inc`` leave a ramp unchanged to the last bit."""
    out = {}
    for tol in (1e-12, 1e-3):
        over = {"pull": {"levels": [0.5, 1.0], "mode": "dynamic", "ramp_time": 0.02, "dt": 0.01},
                "numerics": {"pull": {"tol_res": tol, "tol_inc": tol}}}
        net, _, _ = load_network(run / "equilibrated.h5", "equilibrate", over)
        attrs, L = levels(run_pull(PullSetup(net), "+t", run / f"ramp_static_tol_{tol:g}.h5", progress=False))
        out[tol] = (L["iterations"], L["load_point_displacement"])
    np.testing.assert_array_equal(out[1e-3][0], out[1e-12][0])
    np.testing.assert_array_equal(out[1e-3][1], out[1e-12][1])


def test_dynamic_ramp_option(run):
    setup = setup_for(run, mode="dynamic", levels=[0.5, 1.0], ramp_time=0.02, dt=0.01)
    p = run_pull(setup, "+t", run / "dyn.h5", progress=False)
    attrs, L = levels(p)
    assert attrs["mode"] == "dynamic"
    np.testing.assert_allclose(L["force_pN"], [0.5, 1.0])
    u = L["load_point_displacement"] @ attrs["force_direction"]
    assert 0 < u[0] < u[1]
    # the viscous lag: less displacement than the static solution at the same force
    ps = run_pull(setup_for(run, levels=[0.5, 1.0]), "+t", run / "stat.h5", progress=False)
    us = levels(ps)[1]["load_point_displacement"] @ attrs["force_direction"]
    assert u[1] < us[1]


# --- files, CLI, inspect ---------------------------------------------------------------------------

def test_output_layout(pulls):
    with h5py.File(pulls["+t"], "r") as f:
        assert f.attrs["stage"] == "pull" and f.attrs["direction"] == "+t" and f.attrs["mode"] == "static"
        for k in ("load_filament", "load_s", "force_direction"):
            assert k in f.attrs
        nl, nn, ne = 3, f["filaments/node_position"].shape[0], f["filaments/element_nodes"].shape[0]
        ncl = f["crosslinks/reference_length"].shape[0]
        L = f["levels"]
        shapes = {"force_pN": (nl,), "load_point_displacement": (nl, 3), "iterations": (nl,), "iterations_attempted": (nl,),
                  "reaction_sum": (nl, 3), "elastic_energy": (nl,), "node_displacement": (nl, nn, 3),
                  "element_axial_force": (nl, ne), "element_energy": (nl, ne, 4), "crosslink_force": (nl, ncl, 3)}
        for k, s in shapes.items():
            assert L[k].shape == s, k
            assert "units" in L[k].attrs
        assert np.all(np.isnan(L["node_displacement"][0][~f["filaments/node_is_boundary"][()]]))
        R = f["reference"]
        for k, s in {"element_axial_force": (ne,), "element_energy": (ne, 4), "element_centre": (ne, 3),
                     "node_position": (nn, 3), "load_point": (3,)}.items():
            assert R[k].shape == s, k
        for g in ("box", "filaments", "crosslinks"):
            assert g in f


def test_inspect_json_keys(run, pulls):
    s = summarize(run / "equilibrated.h5")
    for k in ("stage", "n_filaments", "n_elements", "n_crosslinks", "linkers", "time_s", "box_um",
              "mean_segment_length_um", "max_residual"):
        assert k in s, k
    assert s["stage"] == "equilibrate" and s["n_filaments"] == 16 and s["n_elements"] == 48
    assert set(s["linkers"]) == {"free", "single", "double"}
    a = summarize(run / "assembled.h5")
    assert a["stage"] == "assemble" and a["max_residual"] > s["max_residual"]
    r = CliRunner().invoke(app, ["inspect", str(pulls["-n2"]), "--json"])
    assert r.exit_code == 0, r.output
    p = __import__("json").loads(r.output)
    for k in ("stage", "direction", "forces_pN", "load_point_displacement_um", "reaction_sum_pN",
              "elastic_energy_aJ", "iterations"):
        assert k in p, k
    assert p["stage"] == "pull" and p["direction"] == "-n2" and p["forces_pN"] == [0.5, 5.0, 50.0]
    assert len(p["reaction_sum_pN"][0]) == 3


def test_bad_input_exit_2_names_the_key(run, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("pull: {levels: [1.0, -2.0]}\n")
    r = CliRunner().invoke(app, ["pull", str(run), "--config", str(bad), "-q"])
    assert r.exit_code == 2 and "pull.levels[1]" in r.output
    r = CliRunner().invoke(app, ["pull", str(run), "--direction", "+x", "-q"])
    assert r.exit_code == 2 and "'+x'" in r.output
    for key, value in (("relax_step_max_iter", "0"), ("redo_ordinary", "sometimes"), ("reuse_factors", "1")):
        bad.write_text(f"pull: {{{key}: {value}}}\n")
        r = CliRunner().invoke(app, ["pull", str(run), "--config", str(bad), "-q", "-d", "+t", "--force"])
        assert r.exit_code == 2 and f"pull.{key}" in r.output and value in r.output, r.output
    bad.write_text("pull: {shell: 5.0}\n")  # the whole box is shell: the loaded cluster is held...
    r = CliRunner().invoke(app, ["pull", str(run), "--config", str(bad), "-q", "-d", "+t", "--force"])
    assert r.exit_code == 2 and "pull.shell" in r.output
    r = CliRunner().invoke(app, ["equilibrate", str(tmp_path), "-q"])
    assert r.exit_code == 2 and "assembled.h5" in r.output
    r = CliRunner().invoke(app, ["equilibrate", str(run), "--method", "slow", "-q", "--force"])
    assert r.exit_code == 2 and "equilibrate.method" in r.output


def test_a_finished_pull_of_the_other_protocol_is_not_skipped_silently(run, pulls, tmp_path):
    """A static pull_+t.h5 must not pass for the dynamic pull asked for: exit 2 naming pull.mode,
    the file untouched; with --force it is replaced by a dynamic one."""
    for name in ("equilibrated.h5", "pull_+t.h5"):
        shutil.copy(run / name, tmp_path / name)
    before = (tmp_path / "pull_+t.h5").read_bytes()
    dyn = tmp_path / "dyn.yaml"
    dyn.write_text("pull: {mode: dynamic, levels: [0.5, 1.0], ramp_time: 0.02, dt: 0.01}\n")
    r = CliRunner().invoke(app, ["pull", str(tmp_path), "-d", "+t", "--config", str(dyn), "-q"])
    assert r.exit_code == 2 and "pull.mode" in r.output and "'static'" in r.output, r.output
    assert (tmp_path / "pull_+t.h5").read_bytes() == before
    r = CliRunner().invoke(app, ["pull", str(tmp_path), "-d", "+t", "--config", str(dyn), "-q", "--force"])
    assert r.exit_code == 0, r.output
    assert levels(tmp_path / "pull_+t.h5")[0]["mode"] == "dynamic"


def test_failed_pull_does_not_corrupt_an_existing_checkpoint(run, pulls, tmp_path):
    for name in ("equilibrated.h5", "pull_+t.h5"):
        shutil.copy(run / name, tmp_path / name)
    before = (tmp_path / "pull_+t.h5").read_bytes()
    bad = tmp_path / "fail.yaml"
    bad.write_text("pull: {levels: [50.0], max_iter: 1, relax_step_max_iter: 1, max_cuts: 0, dt: 1.0e-9, relax_steps: 1}\n")
    r = CliRunner().invoke(app, ["pull", str(tmp_path), "-d", "+t", "--config", str(bad), "--force", "-q"])
    assert r.exit_code == 1, r.output
    assert (tmp_path / "pull_+t.h5").read_bytes() == before
    assert checkpoint.is_complete(tmp_path / "pull_+t.h5", "pull")


def test_vectorized_axial_force_matches_beamfem_post(pulls):
    from beamfem import post
    from pipelines.pull_record import element_axial_forces
    attrs, _ = checkpoint.read(pulls["+n2"], "pull")
    net, _, _ = Network.load(pulls["+n2"], parse_scene(__import__("yaml").safe_load(attrs["config_yaml"])), "pull")
    ref = post.element_centre_axial_force(net.model)
    assert np.abs(ref).max() > 1.0
    np.testing.assert_allclose(element_axial_forces(net.model), ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_failed_newton_solves_are_counted_as_attempted(run, tmp_path):
    """A level reached only after step cuts records the iterations of the failed solves too."""
    import shutil
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    (path,) = pull(tmp_path, ["-n1"], {"pull": {"levels": [0.5, 60.0], "max_iter": 5}}, progress=False)
    _, L = levels(path)
    assert np.all(L["iterations_attempted"] >= L["iterations"])
    assert L["iterations_attempted"][1] > L["iterations"][1]  # 0.5 -> 60 pN in one step needs cuts


def test_a_load_point_on_a_pinned_node_is_refused(run):
    """A load point on a pinned node cannot move: refused, even if the element's other node is free."""
    from pipelines.config import ConfigError
    from pipelines.pull_setup import shell_nodes
    net, _, _ = load_network(run / "equilibrated.h5", "equilibrate")
    shell = set(shell_nodes(net, net.scene.pull).tolist())
    m = net.model
    found = [(f, k) for f, fil in enumerate(m.filaments) for k, e in enumerate(fil.elements)
             if int(m.elements.nodes[e, 1]) in shell and int(m.elements.nodes[e, 0]) not in shell]
    assert found, "the test network has no element ending in the shell"
    f, k = found[0]
    fil = m.filaments[f]
    s_node = fil.length * (k + 1) / len(fil.elements)  # a point on a node belongs to the left element
    with pytest.raises(ConfigError, match="is node .* which is pinned"):
        setup_for(run, filament=f, s=s_node)


def test_experiment_at_another_load_point(run, pulls, tmp_path):
    """``DIR@AT`` pulls at arc length AT of the loaded filament: the same numbers as a pull with
    ``pull.s: AT``; the experiments at the configured point, run in the same call, are unchanged."""
    shutil.copy(run / "equilibrated.h5", tmp_path / "equilibrated.h5")
    cfg = {"pull": {"levels": [0.5, 5.0, 50.0]}}
    a, b = pull(tmp_path, ["-n1@1.0", "+t"], cfg, progress=False)
    assert a.name == "pull_-n1@1.0.h5" and b.name == "pull_+t.h5"
    attrs, La = levels(a)
    assert attrs["direction"] == "-n1" and attrs["experiment"] == "-n1@1.0" and attrs["load_s"] == 1.0
    for k, v in level_data(pulls["+t"]).items():
        np.testing.assert_array_equal(level_data(b)[k], v, err_msg=k)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(run / "equilibrated.h5", alone / "equilibrated.h5")
    (c,) = pull(alone, ["-n1"], {"pull": {**cfg["pull"], "s": 1.0}}, progress=False)
    assert checkpoint.read(c, "pull")[0]["load_s"] == 1.0
    for k, v in level_data(c).items():
        np.testing.assert_array_equal(level_data(a)[k], v, err_msg=k)
    assert summarize(a)["experiment"] == "-n1@1.0" and summarize(a)["direction"] == "-n1"


@pytest.mark.parametrize("token", ["+t@middle", "+x@end", "+t@-1", "-t@nan"])
def test_bad_experiment_names_the_key(run, token):
    from pipelines.config import ConfigError
    with pytest.raises(ConfigError, match=r"pull\.directions\[1\]"):
        load_network(run / "equilibrated.h5", "equilibrate", {"pull": {"directions": ["+t", token]}})
    r = CliRunner().invoke(app, ["pull", str(run), "--direction", token, "-q"])
    assert r.exit_code == 2 and token in r.output, r.output


def level_data(path):
    with h5py.File(path, "r") as f:
        return {k: f["levels"][k][()] for k in f["levels"] if k != "wall_time_s"}


def test_protocol_of_an_override_replaces_the_stored_method_and_mode(run):
    """The stored scene (quasi-static) equilibrates statically and pulls statically; an override's
    ``protocol: paper`` makes both the paper's (damped, dynamic with every ramp step recorded),
    and its own sections still win over the protocol."""
    stored = scene_of(run / "equilibrated.h5")
    assert (stored.equilibrate["method"], stored.pull["mode"]) == ("static", "static")
    paper = scene_of(run / "equilibrated.h5", {"protocol": "paper"})
    assert (paper.equilibrate["method"], paper.pull["mode"]) == ("damped", "dynamic")
    assert len(paper.pull["levels"]) == round(paper.pull["ramp_time"] / paper.pull["dt"])
    mixed = scene_of(run / "equilibrated.h5", {"protocol": "paper", "pull": {"mode": "static"}})
    assert (mixed.equilibrate["method"], mixed.pull["mode"]) == ("damped", "static")
