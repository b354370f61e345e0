"""Element measures (pipelines/analysis/measure.py): per-element quantities of a locally refined
pull read on the assembly's elements, recomputed here from the raw file by arc length."""
import copy

import h5py
import numpy as np
import pytest

from pipelines.analysis import chains
from pipelines.analysis.loading import load_campaign
from pipelines.analysis.measure import summing_matrix
from pipelines.analysis.synthetic import TINY, synthetic_campaign
from pipelines.config import ConfigError


def test_summing_matrix_groups_consecutive_sub_elements():
    # filament 0: 2 assembly elements solved as 8; filament 1: 3 left as 3; elements interleaved
    ef = np.array([1, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0])
    l = np.where(ef == 0, 0.25, 1.0)  # filament 0: 2 um in 8, filament 1: 3 um in 3
    S = summing_matrix(ef, l, [2, 3]).toarray()
    rows = [np.nonzero(S[:, e])[0][0] for e in range(len(ef))]
    # filament 0's elements in index order: 1,2,4,5 -> assembly 0; 6,7,9,10 -> 1; filament 1's -> 2,3,4
    assert rows == [2, 0, 0, 3, 0, 0, 1, 1, 4, 1, 1]
    assert np.all(S.sum(axis=0) == 1)
    with pytest.raises(ConfigError, match="refinement"):  # 7 equal elements across 2 assembly ones
        summing_matrix(ef[ef == 0][:7], np.full(7, 2.0 / 7), [2])


def test_summing_matrix_by_arc_length_for_unequal_elements():
    # a 2 um filament of 2 assembly elements with nodes added at 0.3, 0.7 and 1.55 um
    l = np.diff([0.0, 0.3, 0.7, 1.0, 1.55, 2.0])
    S = summing_matrix(np.zeros(5, int), l, [2]).toarray()
    assert S.tolist() == [[1, 1, 1, 0, 0], [0, 0, 0, 1, 1]]
    with pytest.raises(ConfigError, match="refinement"):  # an element across the boundary at 1 um
        summing_matrix(np.zeros(4, int), np.diff([0.0, 0.3, 0.7, 1.55, 2.0]), [2])


@pytest.fixture(scope="module")
def refined_camp(tmp_path_factory):
    d = tmp_path_factory.mktemp("measure")
    cfg = copy.deepcopy(TINY)
    cfg["pull"].update(directions=["+t"], levels=[1.0, 10.0, 100.0], refine_near=[1.2, 0.6])
    synthetic_campaign(cfg, d, realizations=1)
    return d


def by_arc_length(path):
    """(assembly element id per solved element, energies (levels, ne), axial (levels, ne), lengths)."""
    with h5py.File(path, "r") as f:
        fil = f["filaments"]
        ef, l = fil["element_filament"][()], fil["element_length"][()]
        E = f["levels"]["element_energy"][()].sum(axis=-1)
        N = f["levels"]["element_axial_force"][()]
    n0 = TINY["filaments"]["elements"]
    ident = np.empty(len(ef), np.int64)
    for fi in np.unique(ef):
        els = np.nonzero(ef == fi)[0]
        s_mid = np.cumsum(l[els]) - 0.5 * l[els]
        ident[els] = fi * n0 + np.floor(s_mid / (l[els].sum() / n0)).astype(int)
    return ident, E, N, l


def test_assembly_measure_sums_energies_and_averages_axial_forces(refined_camp):
    (path,) = sorted(refined_camp.glob("r*/pull_*.h5"))
    ident, E, N, l = by_arc_length(path)
    assert len(l) > TINY["filaments"]["count"] * TINY["filaments"]["elements"]  # something was refined
    (p,) = load_campaign(refined_camp).pulls
    k = len(p.force) - 1
    E_ref = np.bincount(ident, weights=E[k])
    N_ref = np.bincount(ident, weights=N[k] * l) / np.bincount(ident, weights=l)
    np.testing.assert_allclose(chains.element_energy(p, k), E_ref, rtol=1e-12)
    np.testing.assert_allclose(p.measured_mean(N[k]), N_ref, rtol=1e-10, atol=1e-12)
    thr = np.median(E_ref)
    L_asm = np.bincount(ident, weights=l)
    assert chains.chain_fraction(p, thr, k) == pytest.approx(L_asm[E_ref > thr].sum() / l.sum(), rel=1e-12)
    (q,) = load_campaign(refined_camp, "solved").pulls
    np.testing.assert_allclose(chains.element_energy(q, k), E[k], rtol=1e-12)
    assert chains.chain_fraction(q, thr, k) == pytest.approx(l[E[k] > thr].sum() / l.sum(), rel=1e-12)


def test_an_unknown_measure_is_refused(refined_camp):
    with pytest.raises(ConfigError, match="element measure 'paper'"):
        load_campaign(refined_camp, "paper")
