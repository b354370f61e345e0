"""The compiled dense Newton path (``beamfem._dense_newton``) against the Python path.

Both paths solve the same equations with the same tests in the same order, so positions,
tangents and rotations must agree (to 1e-10 here; 1e-16 in practice) and the Newton iteration
counts too, up to one per load step where round-off (the compiled path's banded LU vs scipy's
getrf) decides a convergence test at the residual's round-off floor (seen on the cantilever at
n = 4, PL^2/EI = 10: 49 vs 48 in all).
Also: which problems take the compiled path (small, HSR only, point loads, Dirichlet supports,
no extra force terms, a dense-LU solver) and that `netforce beam` uses it.
"""
import json
from pathlib import Path

import numpy as np
import pytest
from beamfem import static
from beamfem.elements.linker import Crosslinks, default_stiffness
from beamfem.linsolve import make_solver
from beamfem.loads import PointLoad, support_mask
from beamfem.model import BeamModel, Stiffness
from beamfem.newton import NewtonSettings
from beamfem.static import StaticProblem, compiled_path_reason, solve_static
from pipelines.beam_problem import build_problem
from pipelines.config import load_yaml

ROOT = Path(__file__).resolve().parents[1]
SECTION = Stiffness.from_material(1e8, 1e8 / 2.6, 1.0, 1e-8, 1e-8, 2e-8)


def _from_config(name):
    cfg = load_yaml(ROOT / "configs" / "beam" / name)
    model, loads, supports, steps, _, settings, _ = build_problem(cfg)
    return model, loads, support_mask(model, supports), steps, settings


def _solve_both(make, steps):
    """(Python-path model, its step records, compiled-path model, its records) from ``make()``."""
    out = []
    for compiled in (False, True):
        model, loads, fixed, settings = make()
        p = StaticProblem(model, loads, fixed, solver=make_solver(), settings=settings)
        assert compiled_path_reason(p) is None
        out += [model, solve_static(p, steps, compiled=compiled), p]
    return out


def _assert_same(make, steps, tol=1e-10):
    m0, r0, p0, m1, r1, p1 = _solve_both(make, steps)
    i0, i1 = (np.array([r["iterations"] for r in rec]) for rec in (r0, r1))
    assert np.abs(i1 - i0).max() <= 1 and abs(i1.sum() - i0.sum()) <= 2, (i0, i1)
    assert [r["substeps"] for r in r1] == [r["substeps"] for r in r0]
    b = m0.node_boundary
    scale = 1.0 + np.abs(m0.node_r[b]).max()
    assert np.abs(m1.node_r[b] - m0.node_r[b]).max() <= tol * scale
    assert np.abs(m1.node_t[b] - m0.node_t[b]).max() <= tol
    # q and -q are the same rotation, but both paths produce the same sign
    assert np.abs(m1.node_q - m0.node_q).max() <= tol
    assert p1.factor == p0.factor and abs(p0.factor - 1.0) < 1e-12
    # reactions: the residual's round-off floor is ~eps * EA (the force terms cancel), so a state
    # differing in the last bit moves them by that much
    floor = 10 * np.finfo(float).eps * m0.elements.cf.max()
    np.testing.assert_allclose(p1.reactions(), p0.reactions(), rtol=0,
                               atol=1e-9 * np.abs(p0.reactions()).max() + floor)
    return m0, r0


def test_elastica_cantilever_matches_python_path():
    def make():
        m, loads, fixed, steps, settings = _from_config("elastica_cantilever.yaml")
        return m, loads, fixed, settings
    m, rec = _assert_same(make, 10)
    tip = m.node_r[m.elements.nodes[-1, 1]]
    np.testing.assert_allclose(tip[:2], [0.445004, 0.810609], atol=1e-4)  # the config's exact tip
    assert sum(r["iterations"] for r in rec) > 10  # really nonlinear


def test_circle_rollup_matches_python_path():
    def make():
        m, loads, fixed, steps, settings = _from_config("circle_rollup.yaml")
        return m, loads, fixed, settings
    m, _ = _assert_same(make, 10)
    tip = m.node_r[m.elements.nodes[-1, 1]]
    assert np.linalg.norm(tip) < 1e-3  # rolled up into a full circle: the tip is back at the clamp


SWEEPS = [(0, False), (2, False), (3, True)]  # (rt_sweeps, rt_fresh_first)


@pytest.mark.parametrize("sweeps", SWEEPS)
def test_propped_cantilever_pinned_support_interior_force_and_moment(sweeps):
    """Clamp at s = 0, pin at s = 1; force and moment inside an element (moment load stiffness)."""
    def make():
        m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]])], 4, SECTION)
        loads = [PointLoad.at(m, 0, 0.4, force=[0, 30.0, 5.0], moment=[0.5, 0.0, 2.0])]
        assert abs(abs(loads[0].xi) - 1) > 0.1  # really inside an element
        fixed = support_mask(m, [(0, 0.0, "clamped"), (0, 1.0, "pinned")])
        return m, loads, fixed, static.NewtonSettings(rt_sweeps=sweeps[0], rt_fresh_first=sweeps[1])
    _assert_same(make, 4)


@pytest.mark.parametrize("sweeps", SWEEPS)
def test_interior_moment_cantilever_three_dimensional(sweeps):
    """Free end, force at the tip and an interior moment with a torsional part: a 3D deformation."""
    def make():
        m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0.2, 0]])], 3, SECTION)
        L = m.filaments[0].length
        loads = [PointLoad.at(m, 0, 0.55 * L, moment=[1.0, 0.5, 3.0]),
                 PointLoad.at(m, 0, L, force=[0.0, 0.0, 2.0])]
        return m, loads, support_mask(m, [(0, 0.0, "clamped")]), static.NewtonSettings(rt_sweeps=sweeps[0], rt_fresh_first=sweeps[1])
    m, _ = _assert_same(make, 5)
    assert abs(m.node_r[m.elements.nodes[-1, 1], 2]) > 0.1


@pytest.mark.parametrize("compiled", [False, True])
def test_sweeps_cut_iterations_not_the_answer(compiled):
    """The beam pipeline's sweeps (3, fresh first) vs plain Newton on the elastica, PL^2/EI = 10."""
    m, loads, fixed, steps, settings = _from_config("elastica_cantilever.yaml")
    assert (settings.rt_sweeps, settings.rt_fresh_first) == (3, True)
    tips, its = [], []
    for sweeps in (0, 3):
        m, loads, fixed, steps, settings = _from_config("elastica_cantilever.yaml")
        settings.rt_sweeps = sweeps
        p = StaticProblem(m, loads, fixed, solver=make_solver(), settings=settings)
        its.append(sum(r["iterations"] for r in solve_static(p, steps, compiled=compiled)))
        tips.append(m.node_r[m.elements.nodes[-1, 1]].copy())
    assert its[1] < 0.6 * its[0]  # measured 51 vs 105 with 8 elements
    assert np.abs(tips[1] - tips[0]).max() < 1e-8  # both converged to tol_res 1e-8 (error 3e-5)


def _cantilever(n=2, solver=None):
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]])], n, SECTION)
    return StaticProblem(m, [PointLoad.at(m, 0, 1.0, force=[0, 1.0, 0])],
                         support_mask(m, [(0, 0.0, "clamped")]), solver=solver or make_solver())


def test_selection_falls_back_for_crosslinks_large_and_other_solvers():
    assert compiled_path_reason(_cantilever()) is None
    # crosslinked: two filaments and a linker beam as an extra force term
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.array([[0.0, 0.1, 0], [1.0, 0.1, 0]])],
                                 2, SECTION)
    xl = Crosslinks(m, default_stiffness())
    xl.add((0, 0.0), (2, 0.0))
    p = StaticProblem(m, [PointLoad.at(m, 0, 1.0, force=[0, 1e-3, 0])],
                      support_mask(m, [(0, 0.0, "clamped"), (1, 0.0, "clamped")]), solver=make_solver(), extra=[xl])
    assert "extra" in compiled_path_reason(p)
    with pytest.raises(ValueError, match="not applicable"):
        solve_static(p, 1, compiled=True)
    big = _cantilever(70)
    assert big.model.ndof >= 600 and "DOFs" in compiled_path_reason(big)
    assert "dense" in compiled_path_reason(_cantilever(solver=make_solver("superlu")))
    estimating = _cantilever()
    estimating.settings.estimate_increment = True
    assert "estimate_increment" in compiled_path_reason(estimating)


def test_a_problem_that_is_not_a_plain_beam_problem_takes_the_python_path(monkeypatch):
    """The selection reads the problem's declaration ``plain_beam``: a subclass with its own
    residual declares False and is solved by ``newton.newton`` (its evaluate is called)."""
    class Scaled(StaticProblem):
        plain_beam = False
        calls = 0

        def evaluate(self, tangent=True):
            Scaled.calls += 1
            return super().evaluate(tangent)
    p = _cantilever()
    q = Scaled(p.model, p.loads, p.fixed, solver=make_solver())
    assert "not a plain beam problem" in compiled_path_reason(q)
    with pytest.raises(ValueError, match="not applicable"):
        solve_static(q, 1, compiled=True)
    solve_static(q, 2)
    assert Scaled.calls > 0


def test_auto_uses_compiled_path_and_falls_back(monkeypatch):
    """auto: an eligible problem never enters the Python Newton; an ineligible one does."""
    calls = []
    orig = static._python_step
    monkeypatch.setattr(static, "_python_step", lambda *a, **k: calls.append(1) or orig(*a, **k))
    solve_static(_cantilever(), 3)
    assert calls == []
    solve_static(_cantilever(solver=make_solver("superlu")), 3)
    assert len(calls) == 3


def test_failed_dense_check_redoes_step_in_python(monkeypatch):
    """A dense solve that fails its backward-error check hands the step to the Python path."""
    p_ref = _cantilever(2)
    ref = solve_static(p_ref, 3, compiled=False)
    p = _cantilever(2)
    from beamfem import _dense_newton as dn
    orig = dn.DenseArrays.step
    seen = []

    def step(self, model, lam, target, nominal, max_cuts):
        if lam > 0.3:  # from the second step on: pretend the check failed
            self.settings = self.settings._replace(check_tol=-1.0)
        seen.append(lam)
        return orig(self, model, lam, target, nominal, max_cuts)
    monkeypatch.setattr(dn.DenseArrays, "step", step)
    out = solve_static(p, 3, on_step=lambda *a: None)  # on_step: one compiled call per step
    assert len(seen) == 2  # step 2 fell back, step 3 never tried the compiled path
    assert [r["iterations"] for r in out][1:] == [r["iterations"] for r in ref][1:]
    np.testing.assert_allclose(p.model.node_r[p.model.node_boundary], p_ref.model.node_r[p_ref.model.node_boundary],
                               atol=1e-12)


def test_all_steps_in_one_call_match_per_step_calls_and_fall_back(monkeypatch):
    """Without on_step all steps run in one ``steps_dense`` call: same records and state as one
    ``step_dense`` call per step; a failed check in that call hands the rest to Python."""
    ps = [_cantilever(3) for _ in range(3)]
    a = solve_static(ps[0], 4)
    b = solve_static(ps[1], 4, on_step=lambda *x: None)
    assert a == b
    np.testing.assert_array_equal(ps[0].model.node_r, ps[1].model.node_r)
    np.testing.assert_array_equal(ps[0].model.node_q, ps[1].model.node_q)
    from beamfem import _dense_newton as dn
    orig = dn.DenseArrays.steps
    seen = []

    def steps(self, model, n, max_cuts):
        self.settings = self.settings._replace(check_tol=-1.0)  # every dense solve fails its check
        seen.append(n)
        return orig(self, model, n, max_cuts)
    monkeypatch.setattr(dn.DenseArrays, "steps", steps)
    c = solve_static(ps[2], 4)
    assert seen == [4]
    ref = solve_static(_cantilever(3), 4, compiled=False)
    assert c == ref


def test_convergence_error_message_from_compiled_path():
    p = _cantilever(2)
    p.settings = static.NewtonSettings(max_iter=1)
    with pytest.raises(static.ConvergenceError, match="did not converge after 2 step cuts: no convergence in 1"):
        solve_static(p, 1, max_cuts=2)


def test_netforce_beam_cli_elastica(tmp_path):
    from typer.testing import CliRunner

    from cli.main import app
    out = tmp_path / "out.json"
    res = CliRunner().invoke(app, ["beam", str(ROOT / "configs/beam/elastica_cantilever.yaml"), "--json", str(out)])
    assert res.exit_code == 0, res.output
    steps = json.loads(out.read_text())["steps"]
    assert len(steps) == 10
    tip = steps[-1]["probes"][0]["position"]
    np.testing.assert_allclose(tip[:2], [0.445004, 0.810609], atol=1e-4)


@pytest.mark.parametrize("n, w", [(1, 0), (7, 2), (45, 20), (69, 20), (120, 9)])
def test_band_solve_matches_gesv_with_pivoting(n, w):
    """band_solve (row-extent-tracking banded LU, partial pivoting) against LAPACK gesv on random
    banded matrices whose small diagonal forces row swaps, and ``_use_band`` keeps every
    single-filament HSR tangent (w = 20) on the banded LU."""
    from beamfem import _dense_newton as dn
    rng = np.random.default_rng(n)
    i, j = np.indices((n, n))
    K = rng.standard_normal((n, n)) * (np.abs(i - j) <= w) * (rng.random((n, n)) < 0.7)
    K[i == j] = 1e-3 * rng.standard_normal(n)
    b = rng.standard_normal(n)
    x = dn.band_solve(K, b, w)
    np.testing.assert_allclose(x, np.linalg.solve(K, b), rtol=1e-8, atol=1e-10 * np.abs(x).max())
    assert dn._use_band(n, 20) and dn._use_band(597, 20) and not dn._use_band(100, 40)
    assert np.all(np.isnan(dn.band_solve(np.zeros((3, 3)), np.ones(3), 1)))  # singular: NaNs


def test_dense_sweep_dofs_and_lazy_default_solver():
    """DenseArrays' vectorized sweep DOFs equal ``StaticProblem.sweep_dofs``; the default solver
    (None) is built only when asked for and takes the compiled path like make_solver("auto")."""
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]])], 4, SECTION)
    p = StaticProblem(m, [PointLoad.at(m, 0, 1.0, force=[0, 1.0, 0])],
                      support_mask(m, [(0, 0.0, "clamped"), (0, 0.5, "pinned")]))
    assert p.given_solver is None and compiled_path_reason(p) is None
    dense = static._compiled_arrays(p, "auto")
    np.testing.assert_array_equal(dense.sel, p.sweep_dofs())
    assert dense.settings.check_tol == make_solver().check_tol
    solve_static(p, 2)
    assert p.given_solver is None  # the compiled path never needed it
    assert p.solver.chain == make_solver().chain and p.given_solver is p.solver


@pytest.mark.parametrize("n", [4, 16])
@pytest.mark.parametrize("load", ["rollup", "elastica10"])
def test_ten_equal_load_steps_need_no_cuts_with_the_beam_defaults(n, load):
    """Issue 2's target: Newton converges in each of 10 equal load steps (no internal halving) for
    the full-circle roll-up and the PL^2/EI = 10 elastica, with ``netforce beam``'s defaults."""
    from pipelines.beam_problem import RT_FRESH_FIRST, RT_SWEEPS
    stiff = Stiffness.from_material(E=1e8, G=1e8 / 2.6, A=1.0, I2=1e-8, I3=1e-8, Ip=2e-8)
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]])], n, stiff)
    ld = {"moment": [0, 0, 2 * np.pi]} if load == "rollup" else {"force": [0, 10.0, 0]}
    p = StaticProblem(m, [PointLoad.at(m, 0, 1.0, **ld)], support_mask(m, [(0, 0.0, "clamped")]),
                      settings=NewtonSettings(rt_sweeps=RT_SWEEPS, rt_fresh_first=RT_FRESH_FIRST))
    res = solve_static(p, 10)
    assert [r["substeps"] for r in res] == [1] * 10
