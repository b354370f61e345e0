"""netforce analyze / render (pipelines/analysis): figures render, and every summary.json number is
recomputed here independently from the raw HDF5 data (h5py, numpy, scipy) and must match.

Campaigns: two realizations of a small geometrically crosslinked network (``synthetic.TINY``, four
directions) and one realization of the miniature elongated scene (central filament pulled at its
end); built with the real campaign code (equilibrate, pull).
"""
import copy
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.stats
from typer.testing import CliRunner

from cli.main import app
from pipelines.analysis import chains, continuum, decay, render
from pipelines.analysis.summary import analyze
from pipelines.analysis.synthetic import TINY, TINY_ELONGATED, synthetic_campaign
from pipelines.config import ConfigError

DIRS = ["+t", "-t", "+n1", "+n2"]


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    d = tmp_path_factory.mktemp("campaign")
    cfg = copy.deepcopy(TINY)
    cfg["pull"]["directions"] = DIRS
    synthetic_campaign(cfg, d, realizations=2)
    return d


@pytest.fixture(scope="module")
def summary(camp):
    return analyze(camp)


@pytest.fixture(scope="module")
def elong(tmp_path_factory):
    d = tmp_path_factory.mktemp("elongated")
    synthetic_campaign(TINY_ELONGATED, d, realizations=1)
    return d, analyze(d, render=False)


def pull_files(d):
    return sorted(Path(d).glob("r*/pull_*.h5"))


def raw(path):
    with h5py.File(path, "r") as f:
        return {"attrs": dict(f.attrs), **{f"{g}/{k}": f[g][k][()] for g in f if isinstance(f[g], h5py.Group)
                                           for k in f[g]}}


def assembly_elements(r, n0=TINY["filaments"]["elements"]):
    """Assembly element id of every solved element of raw pull ``r``, by the arc length of its
    midpoint along its filament (a pull's refinement rounds split the elements of some filaments)."""
    ef, l = r["filaments/element_filament"], r["filaments/element_length"]
    ident = np.empty(len(ef), np.int64)
    for fi in np.unique(ef):
        els = np.nonzero(ef == fi)[0]
        s_mid = np.cumsum(l[els]) - 0.5 * l[els]
        ident[els] = fi * n0 + np.floor(s_mid / (l[els].sum() / n0)).astype(int)
    return ident


def on_assembly(r, values):
    """Length-weighted means of per-element ``values`` over the assembly elements."""
    ident, l = assembly_elements(r), r["filaments/element_length"]
    return np.bincount(ident, weights=values * l) / np.bincount(ident, weights=l)


# --- figures --------------------------------------------------------------------------------

FIGS = ["fig2a_force_displacement", "fig2be_spring_constants", "fig4_continuum", "fig5_axial_force",
        "fig6de_chain_fraction", "network_statistics"]


def test_every_figure_renders(camp, summary):
    for name in FIGS:
        for ext in ("png", "pdf"):
            p = camp / "figures" / f"{name}.{ext}"
            assert p.is_file() and p.stat().st_size > 1000, p
    vtp = list((camp / "figures" / "3d").glob("*.vtp"))
    assert len(vtp) >= 8
    if summary["render_offscreen"]:
        pngs = list((camp / "figures" / "3d").glob("*.png"))
        assert len(pngs) == 3 and all(p.stat().st_size > 5000 for p in pngs)
    for f in summary["figures"]:
        assert (camp / f).is_file()


def test_decay_figure_and_no_decay_on_cubic(camp, summary, elong):
    d, s = elong
    assert (d / "figures" / "fig7_tension_decay.png").stat().st_size > 1000
    assert "xi_um" not in summary  # cubic scene: no decay analysis unless asked


# --- numbers, recomputed from the raw files -------------------------------------------------

def test_counts_and_network(camp, summary):
    files = pull_files(camp)
    assert summary["n_pulls"] == len(files) == 2 * len(DIRS)
    n, gaps = [], []
    for eq in sorted(camp.glob("r*/equilibrated.h5")):
        r = raw(eq)
        n.append(len(r["crosslinks/reference_length"]))
        fil, s = r["crosslinks/filament"].ravel(), r["crosslinks/s"].ravel()
        for f in np.unique(fil):
            ss = np.sort(s[fil == f])
            gaps += list(np.diff(ss))
    assert summary["n_crosslinks_mean"] == pytest.approx(np.mean(n))
    assert summary["mean_segment_length_um"] == pytest.approx(np.mean(gaps), rel=1e-12)
    assert 0 < summary["largest_component_fraction_mean"] <= 1


def test_spring_constants(camp, summary):
    k = {"low": {"a": [], "t": []}, "high": {"a": [], "t": []}}
    for p in pull_files(camp):
        r = raw(p)
        F = r["levels/force_pN"]
        d = r["levels/load_point_displacement"] @ r["attrs"]["force_direction"]
        o = np.argsort(F)
        F, d = F[o], d[o]
        kind = "a" if r["attrs"]["direction"] in ("+t", "-t") else "t"
        k["low"][kind].append(np.polyfit(d[:2], F[:2], 1)[0])
        k["high"][kind].append(np.polyfit(d[-2:], F[-2:], 1)[0])
    for reg in ("low", "high"):
        a, t = k[reg]["a"], k[reg]["t"]
        assert summary[f"k_{reg}_axial_mean"] == pytest.approx(np.mean(a), rel=1e-8)
        assert summary[f"k_{reg}_transverse_mean"] == pytest.approx(np.mean(t), rel=1e-8)
        assert summary[f"k_{reg}_mean"] == pytest.approx(np.mean(a + t), rel=1e-8)
        assert all(v > 0 for v in a + t)


def test_axial_force_statistics(camp, summary):
    eq, mx, seen = [], [], set()
    for p in pull_files(camp):
        r = raw(p)
        if p.parent not in seen:
            seen.add(p.parent)
            eq.append(on_assembly(r, r["reference/element_axial_force"]))
        mx.append(on_assembly(r, r["levels/element_axial_force"][np.argmax(r["levels/force_pN"])]))
    for key, x in (("axial_force_equilibrated", np.concatenate(eq)), ("axial_force_max", np.concatenate(mx))):
        s = summary[key]
        assert s["mean"] == pytest.approx(x.mean(), rel=1e-9, abs=1e-15)
        assert s["std"] == pytest.approx(x.std(), rel=1e-9)
        assert s["median"] == pytest.approx(np.median(x), rel=1e-9, abs=1e-15)
        assert s["skewness"] == pytest.approx(scipy.stats.skew(x), rel=1e-7)
    # the equilibrated network is (nearly) unloaded on average, the pulled one in tension
    assert summary["axial_force_max"]["mean"] > summary["axial_force_equilibrated"]["mean"]


def test_chain_fractions(camp, summary):
    cf = summary["chain_fraction"]
    for thr in (0.01, 0.1, 1.0, 0.075):
        for F in (2.0, 20.0, 100.0):
            vals = []
            for p in pull_files(camp):
                r = raw(p)
                k = int(np.nonzero(np.isclose(r["levels/force_pN"], F))[0][0])
                ident, l = assembly_elements(r), r["filaments/element_length"]
                E = np.bincount(ident, weights=r["levels/element_energy"][k].sum(axis=1))
                l = np.bincount(ident, weights=l)
                vals.append(l[E > thr].sum() / l.sum())
            assert cf[f"{thr:g}"][f"{F:g}"] == pytest.approx(np.mean(vals), rel=1e-12, abs=1e-15)
    # monotone: more force -> more chain, higher threshold -> less chain
    assert cf["0.01"]["100"] >= cf["0.01"]["2"] and cf["0.01"]["100"] >= cf["1"]["100"]
    assert cf["0.01"]["100"] > 0


def test_chain_power_laws_per_pull_above_one_element(camp, summary):
    """Every pull's own fraction-against-force exponent, and the pooled one, recomputed from the raw
    files on assembly elements: least squares in log-log over 20-100 pN, points whose fraction is
    at least one element's (median assembly-element length over the total)."""
    laws = summary["chain_power_laws"]
    assert laws["element_measure"] == "assembly"
    curves, floors = [], []
    for p in pull_files(camp):
        r = raw(p)
        ident = assembly_elements(r)
        l = np.bincount(ident, weights=r["filaments/element_length"])
        E = np.stack([np.bincount(ident, weights=e.sum(axis=1)) for e in r["levels/element_energy"]])
        F = r["levels/force_pN"]
        f = (l[None, :] * (E > 0.01)).sum(axis=1) / l.sum()
        floor = np.median(l) / l.sum()
        curves.append((F, f))
        floors.append(floor)
        fit = laws["per_pull"][f"{p.parent.name} {r['attrs']['direction']}"]["vs_force"]["0.01"]
        ok = (F >= 20) & (F <= 100) & (f > 0) & (f >= floor)
        if ok.sum() < 2:
            assert fit is None
            continue
        assert fit["floor_fraction"] == pytest.approx(floor, rel=1e-12)
        assert fit["exponent"] == pytest.approx(np.polyfit(np.log(F[ok]), np.log(f[ok]), 1)[0], rel=1e-9)
    assert len(laws["per_pull"]) == len(curves)
    floor = np.median(floors)
    F = curves[0][0]
    mean = np.mean([c[1] for c in curves], axis=0)
    ok = (F >= 20) & (F <= 100) & (mean > 0) & (mean >= floor)
    pooled = laws["vs_force"]["0.01"]
    assert pooled["floor_fraction"] == pytest.approx(floor, rel=1e-12)
    assert pooled["exponent"] == pytest.approx(np.polyfit(np.log(F[ok]), np.log(mean[ok]), 1)[0], rel=1e-9)


def test_a_fit_keeps_to_the_fraction_floor():
    x = np.logspace(-2, 1, 31)
    fit = chains.power_law_fit(x, x ** -2.0, floor=0.1)  # y >= 0.1 only up to x = sqrt(10)
    assert fit["exponent"] == pytest.approx(-2.0) and fit["range"][1] <= np.sqrt(10) + 1e-12
    assert chains.tail_range(x, x ** -2.0, floor=0.1)[1] <= np.sqrt(10) + 1e-12


def test_decay_lengths(elong):
    d, s = elong
    files = pull_files(d)
    assert s["n_pulls"] == len(files)
    for F, xi in s["xi_um"].items():
        F = float(F)
        prof = []
        for p in files:
            r = raw(p)
            fil = int(r["attrs"]["load_filament"])
            els = np.nonzero(r["filaments/element_filament"] == fil)[0]
            l = r["filaments/element_length"][els]
            sc = np.cumsum(l) - 0.5 * l
            dist = np.abs(sc - r["attrs"]["load_s"])
            k = int(np.nonzero(np.isclose(r["levels/force_pN"], F))[0][0])
            N = r["levels/element_axial_force"][k][els]
            o = np.argsort(dist, kind="stable")
            prof.append((dist[o], N[o]))
        dist = prof[0][0]
        mean = np.mean([q[1] for q in prof], axis=0)
        end = int(np.argmax(mean < 0.02 * F)) if (mean < 0.02 * F).any() else len(mean)
        slope = np.polyfit(dist[:end], np.log(mean[:end]), 1)[0]
        assert xi == pytest.approx(-1 / slope, rel=1e-9)
        assert s["xi_fit"][f"{F:g}"]["fit_range_um"] == pytest.approx([dist[0], dist[end - 1]])
        assert 0.1 < xi < 20


def test_continuum_scatter_against_raw(camp):
    p = pull_files(camp)[0]
    r = raw(p)
    k = int(np.nonzero(np.isclose(r["levels/force_pN"], 2.0))[0][0])
    x = r["reference/node_position"] - r["reference/load_point"]
    box = r["box/edges"]
    x -= box * np.round(x / box)
    u = r["levels/node_displacement"][k]
    ok = ~np.isnan(x[:, 0])
    Fv = 2.0 * r["attrs"]["force_direction"]
    from pipelines.analysis.loading import read_pull
    X, Y = continuum.continuum_scatter(read_pull(p), 2.0)
    assert np.allclose(X, x[ok] @ Fv) and np.allclose(Y, (u[ok] * x[ok]).sum(1) * np.linalg.norm(x[ok], axis=1))


# --- pure functions on exact data --------------------------------------------------------------

def test_fits_recover_exact_parameters():
    rng = np.random.default_rng(0)
    X = rng.normal(size=200)
    fit = continuum.fit_modulus(X, continuum.continuum_slope(0.3, 1234.0) * X, 0.3)
    assert fit["E_eff_Pa"] == pytest.approx(1234.0)
    x = np.logspace(-2, 1, 20)
    assert chains.power_law_fit(x, 3 * x ** -6.0)["exponent"] == pytest.approx(-6.0)
    assert chains.power_law_fit(x, x ** 0.5, lo=0.1, hi=1)["range"][1] <= 1
    d = np.linspace(0, 10, 41)
    f = decay.fit_decay(d, 50 * np.exp(-d / 2.5), 50.0)
    assert f["xi_um"] == pytest.approx(2.5) and f["fit_range_um"][1] < 10


# --- rendering and CLI --------------------------------------------------------------------------

def test_render_geometry(camp):
    eq = camp / "r000" / "equilibrated.h5"
    st = render.state_from_file(eq)
    r = raw(eq)
    seg = st.crosslink_segments()
    L = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    # crosslinks drawn between their spots (with the periodic shift): about their rest length
    assert np.median(np.abs(L / r["crosslinks/reference_length"] - 1)) < 0.05
    pd = render.filament_polydata(st)
    assert pd.n_cells == len(r["filaments/element_length"])
    # unbroken filaments: consecutive elements of a filament share their end points
    pts = st.element_points()
    ef = r["filaments/element_filament"]
    same = ef[1:] == ef[:-1]
    assert np.allclose(pts[:-1, -1][same], pts[1:, 0][same])


def test_cli_render_and_analyze(camp, tmp_path):
    runner = CliRunner()
    p = camp / "r000" / "pull_+n1.h5"
    res = runner.invoke(app, ["render", str(p), "--force", "20", "-o", str(tmp_path / "x")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "x_filaments.vtp").stat().st_size > 0 and (tmp_path / "x_crosslinks.vtp").stat().st_size > 0
    res = runner.invoke(app, ["render", str(p), "--force", "3"])
    assert res.exit_code == 2
    res = runner.invoke(app, ["analyze", str(camp), "--no-render", "-o", str(tmp_path / "an"), "-q"])
    assert res.exit_code == 0, res.output
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    for key in ("n_pulls", "n_crosslinks_mean", "mean_segment_length_um", "k_low_mean", "k_low_axial_mean",
                "k_low_transverse_mean", "k_high_mean", "k_high_axial_mean", "k_high_transverse_mean",
                "axial_force_equilibrated", "axial_force_max", "chain_fraction"):
        assert key in s
    res = runner.invoke(app, ["analyze", str(tmp_path / "empty")])
    assert res.exit_code == 2


def test_empty_directory_is_an_error(tmp_path):
    with pytest.raises(ConfigError):
        analyze(tmp_path)


def test_decay_profiles_of_differently_refined_pulls_are_interpolated():
    """A pull whose loaded filament has other elements joins the mean on the first pull's grid."""
    class P:
        def __init__(self, d, N):
            self.d, self.N = np.asarray(d, float), np.asarray(N, float)
    coarse = P([0.25, 0.75, 1.25, 1.75], np.exp(-np.array([0.25, 0.75, 1.25, 1.75])))
    fine_d = np.arange(0.125, 2.0, 0.25)
    fine = P(fine_d, np.exp(-fine_d))
    orig = decay.tension_profile
    try:
        decay.tension_profile = lambda p, F: (p.d, F * p.N)
        out = decay.tension_decay([coarse, fine], forces=(10.0,))[10.0]
    finally:
        decay.tension_profile = orig
    np.testing.assert_array_equal(out["d"], coarse.d)
    np.testing.assert_allclose(out["curves"][1], 10 * np.interp(coarse.d, fine_d, np.exp(-fine_d)))
    assert out["fit"]["xi_um"] == pytest.approx(1.0, rel=0.02)  # exp(-d) interpolated linearly
