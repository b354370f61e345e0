"""The matplotlib figures of ``netforce analyze`` (PNG and PDF, Agg backend, units on every axis)."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipelines.analysis import chains as ch  # noqa: E402
from pipelines.analysis.continuum import continuum_slope  # noqa: E402
from pipelines.analysis.stiffness import work_conjugate_displacement  # noqa: E402

AXIAL_COLOR, TRANSVERSE_COLOR = "tab:red", "tab:blue"
D_LABEL = r"load-point displacement along the force $u\cdot\hat f$ ($\mu$m)"
plt.rcParams.update({"font.size": 11, "axes.labelsize": 11, "legend.fontsize": 9})


def save(fig, out_dir, name):
    """``out_dir/name.png`` and ``.pdf``; returns both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    plt.close(fig)
    return paths


def _color(p):
    return AXIAL_COLOR if p.axial else TRANSVERSE_COLOR


def _axial_legend(ax):
    from matplotlib.lines import Line2D
    ax.legend([Line2D([], [], color=AXIAL_COLOR), Line2D([], [], color=TRANSVERSE_COLOR)],
              ["axial ($\\pm t$)", "transverse ($\\pm n_1, \\pm n_2$)"], loc="lower right")


def force_displacement(pulls, out_dir, inset_force=10.0):
    """Fig. 2A: F against u.f of every pull; inset: F <= ``inset_force``."""
    fig, ax = plt.subplots(figsize=(8, 5))
    ins = ax.inset_axes([0.08, 0.45, 0.35, 0.45])
    for p in pulls:
        F, d = work_conjugate_displacement(p)
        F0, d0 = np.concatenate([[0.0], F]), np.concatenate([[0.0], d])
        ax.plot(d0, F0, "-", color=_color(p), lw=1, alpha=0.8, marker=".", ms=3)
        m = F0 <= inset_force
        ins.plot(d0[m], F0[m], "-", color=_color(p), lw=1, marker=".", ms=3)
    ax.set_xlabel(D_LABEL)
    ax.set_ylabel("point force $F$ (pN)")
    ax.set_title(f"force-displacement, {len(pulls)} pulls")
    ins.set_title(f"$F \\leq {inset_force:g}$ pN", fontsize=9)
    ins.tick_params(labelsize=8)
    _axial_legend(ax)
    return save(fig, out_dir, "fig2a_force_displacement")


def _hist(ax, values, color=None, label=None, bins=None):
    v = np.asarray([x for x in values if np.isfinite(x)])
    if len(v):
        ax.hist(v, bins=bins if bins is not None else max(5, min(30, len(v))), color=color, alpha=0.6,
                label=label, edgecolor="k", linewidth=0.5)


def spring_constant_histograms(rows, out_dir):
    """Fig. 2B-E: k_low and k_high histograms, overall and split axial/transverse."""
    fig, axs = plt.subplots(2, 2, figsize=(10, 7))
    for j, (k, name) in enumerate((("k_low", "low force (first two levels)"), ("k_high", "high force (two largest forces)"))):
        allv = np.array([r[k] for r in rows], float)
        fin = allv[np.isfinite(allv)]
        bins = np.linspace(fin.min(), fin.max(), 16) if len(fin) > 1 and fin.max() > fin.min() else 10
        _hist(axs[0, j], allv, "tab:gray", "all", bins)
        _hist(axs[1, j], [r[k] for r in rows if r["axial"]], AXIAL_COLOR, "axial", bins)
        _hist(axs[1, j], [r[k] for r in rows if not r["axial"]], TRANSVERSE_COLOR, "transverse", bins)
        for i in range(2):
            axs[i, j].set_xlabel(r"effective spring constant $k = \Delta F / \Delta(u\cdot\hat f)$ (pN/$\mu$m)")
            axs[i, j].set_ylabel("number of pulls")
            axs[i, j].legend()
        axs[0, j].set_title(name)
    fig.suptitle("effective spring constants (work-conjugate displacement)")
    fig.tight_layout()
    return save(fig, out_dir, "fig2be_spring_constants")


def continuum(comp, out_dir, nu=0.3):
    """Fig. 4: (u.x)|x| against (F.x) at each force, with the continuum line of the fitted modulus."""
    data, fit = comp["data"], comp["fit"]
    n = max(len(data), 1)
    fig, axs = plt.subplots(1, n, figsize=(4.2 * n, 4), squeeze=False)
    for ax, (F, (X, Y)) in zip(axs[0], sorted(data.items())):
        # one marker per node and force (~10^5 per panel at paper scale): a raster image in the
        # PDF, whose vector markers took a minute to write and tens of MB
        ax.plot(X, Y, ".", ms=2, color="k", alpha=0.5, rasterized=True)
        if fit and np.isfinite(fit["E_eff_Pa"]):
            xs = np.array([X.min(), X.max()])
            ax.plot(xs, continuum_slope(nu, fit["E_eff_Pa"]) * xs, "--", color="tab:orange",
                    label=f"continuum, $E_{{eff}}$ = {fit['E_eff_Pa']:.3g} Pa")
            ax.legend(loc="upper left")
        ax.set_xlabel(r"$F\cdot x$ (pN $\mu$m)")
        ax.set_ylabel(r"$(u\cdot x)\,|x|$ ($\mu$m$^3$)")
        ax.set_title(f"F = {F:g} pN ({len(X)} nodes)")
    fig.tight_layout()
    return save(fig, out_dir, "fig4_continuum")


def axial_histogram(eq, mx, fmax, out_dir, bins=80):
    """Fig. 5: histograms of element-centre axial force, log count axis."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lo, hi = min(eq.min(), mx.min()), max(eq.max(), mx.max())
    b = np.linspace(lo, hi, bins)
    ax.hist(eq, bins=b, color="tab:blue", alpha=0.6, label="equilibrated")
    ax.hist(mx, bins=b, color="tab:red", alpha=0.6, label=f"F = {max(fmax):g} pN (all pulls)")
    ax.set_yscale("log")
    ax.set_xlabel("axial force at element centres $N$ (pN, tension > 0)")
    ax.set_ylabel("number of elements")
    ax.legend()
    return save(fig, out_dir, "fig5_axial_force")


def chain_fractions(pulls, out_dir, thresholds=ch.FRACTION_THRESHOLDS, forces=ch.FRACTION_FORCES, laws=None):
    """Fig. 6D/E: chain length fraction against force and against threshold, log-log, with fits."""
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    styles = (":", "--", "-", "-.")
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    grid = ch.threshold_grid()
    for i, p in enumerate(pulls):
        c = colors[i % 10]
        for j, t in enumerate(thresholds):
            F, f = ch.fraction_vs_force(p, t)
            ok = f > 0
            axs[0].plot(F[ok], f[ok], styles[j % 4], color=c, lw=1)
        for j, F in enumerate(forces):
            f = ch.fraction_vs_threshold(p, F, grid)
            if f is not None:
                ok = f > 0
                axs[1].plot(grid[ok], f[ok], styles[j % 4], color=c, lw=1)
    from matplotlib.lines import Line2D
    h0 = [Line2D([], [], ls=styles[j % 4], color="k") for j in range(len(thresholds))]
    l0 = [f"$E_{{th}}$ = {t:g} aJ" for t in thresholds]
    h1 = [Line2D([], [], ls=styles[j % 4], color="k") for j in range(len(forces))]
    l1 = [f"F = {F:g} pN" for F in forces]
    if laws:
        for j, t in enumerate(thresholds):
            fit = laws["vs_force"].get(t)
            if fit:
                xs = np.array(fit["range"])
                axs[0].plot(xs, fit["prefactor"] * xs ** fit["exponent"], color="k", lw=2.5, alpha=0.4)
                l0[j] += f": $\\sim F^{{{fit['exponent']:.2f}}}$ ({xs[0]:g}-{xs[1]:g} pN)"
        for j, F in enumerate(forces):
            fit = laws["vs_threshold"].get(F)
            if fit:
                xs = np.array(fit["range"])
                axs[1].plot(xs, fit["prefactor"] * xs ** fit["exponent"], color="k", lw=2.5, alpha=0.4)
                l1[j] += f": $\\sim E^{{{fit['exponent']:.1f}}}$ ({xs[0]:.2g}-{xs[1]:.2g} aJ)"
    axs[0].legend(h0, l0, loc="lower right")
    axs[1].legend(h1, l1, loc="lower left")
    for ax in axs:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel("fraction of filament length above threshold")
    axs[0].set_xlabel("point force $F$ (pN)")
    axs[1].set_xlabel("element energy threshold $E_{th}$ (aJ)")
    axs[0].set_title("chain fraction vs force (colour: pull)")
    axs[1].set_title("chain fraction vs threshold (colour: pull)")
    fig.tight_layout()
    return save(fig, out_dir, "fig6de_chain_fraction")


def tension_decay(decay, out_dir):
    """Fig. 7D-F: mean N(d) semilog with std at 5 points and fits; individual curves at min/max force."""
    Fs = sorted(decay)
    fig = plt.figure(figsize=(12, 8))
    ax = fig.add_subplot(2, 1, 1)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(Fs)))
    for c, F in zip(colors, Fs):
        r = decay[F]
        d, m, s = r["d"], r["mean"], r["std"]
        ok = m > 0
        ax.plot(d[ok], m[ok], "-", color=c, label=f"F = {F:g} pN")
        idx = np.unique(np.linspace(0, len(d) - 1, 5).round().astype(int))
        ax.errorbar(d[idx], m[idx], yerr=s[idx], fmt="o", color=c, ms=3, capsize=3)
        fit = r["fit"]
        if fit:
            xs = np.array(fit["fit_range_um"])
            ax.plot(xs, fit["N0_pN"] * np.exp(-xs / fit["xi_um"]), "--", color=c, lw=2, alpha=0.6)
            ax.lines[-1].set_label(f"  fit {xs[0]:.2g}-{xs[1]:.2g} $\\mu$m: $\\xi$ = {fit['xi_um']:.2f} $\\mu$m")
    ax.set_yscale("log")
    ax.set_xlabel(r"distance from the load point along the filament $d$ ($\mu$m)")
    ax.set_ylabel("axial force $N$ (pN), mean over pulls")
    n_pulls = len(decay[Fs[0]]["curves"]) if Fs else 0
    ax.set_title(f"tension decay along the loaded filament ({n_pulls} pulls; bars: std)")
    ax.legend(fontsize=8, ncol=2)
    for j, F in enumerate((Fs[0], Fs[-1]) if Fs else ()):
        a = fig.add_subplot(2, 2, 3 + j)
        r = decay[F]
        for k, cur in enumerate(r["curves"]):
            a.plot(r["d"], cur, ("-", "--", ":", "-.")[k % 4], lw=1)
        a.set_xlabel(r"distance from the load point $d$ ($\mu$m)")
        a.set_ylabel("axial force $N$ (pN)")
        a.set_title(f"individual pulls, F = {F:g} pN")
    fig.tight_layout()
    return save(fig, out_dir, "fig7_tension_decay")


def network_statistics(stats, out_dir):
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    g = stats["segment_lengths_um"]
    if len(g):
        axs[0].hist(g, bins=30, color="tab:green", edgecolor="k", lw=0.5)
        axs[0].axvline(g.mean(), color="k", ls="--", label=f"mean {g.mean():.3f} $\\mu$m")
        axs[0].legend()
    axs[0].set_xlabel(r"segment length between consecutive crosslinks ($\mu$m)")
    axs[0].set_ylabel("number of segments")
    c = stats["crosslinks_per_filament"]
    if len(c):
        axs[1].hist(c, bins=np.arange(c.max() + 2) - 0.5, color="tab:purple", edgecolor="k", lw=0.5)
    axs[1].set_xlabel("crosslinks per filament")
    axs[1].set_ylabel("number of filaments")
    axs[1].set_title(f"largest component: {100 * (stats['largest_component_fraction_mean'] or 0):.1f}% of filaments")
    axs[0].set_title(f"{stats['n_crosslinks_mean']:.1f} crosslinks per network (mean)")
    fig.tight_layout()
    return save(fig, out_dir, "network_statistics")
