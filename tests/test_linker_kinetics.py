"""Linker kinetics (pipelines/network/linkers.py): binding spots, binding/unbinding rules, free diffusion.

Statistical tests use 4 standard errors of the stated sample size (false-failure rate ~6e-5 per check)
and fixed seeds, so they are deterministic; each states the estimator and its standard error.
"""
import math

import numpy as np
import pytest

from oracles import TreeSearch
from pipelines.network import linkers as kin
from pipelines.network.linkers import (
    DOUBLE, FREE, SINGLE, LinkerParams, Linkers, binding_pass, crosslink_topology, crosslink_vectors,
    diffuse_free, empty_linkers, follow_spots, initial_linkers, make_spots, minimum_image,
    unbinding_pass, wrap)

BOX = np.full(3, 10.0)
DT = 0.01


# ----------------------------------------------------------------------------- spots

def test_spot_count_and_elements_4um():
    sp = make_spots([4.0], [0], [1.0] * 4)
    assert sp.n == 41
    np.testing.assert_allclose(sp.s, np.arange(41) * 0.1, atol=1e-12)
    # a spot exactly on a node belongs to the element on its left; element 0 also gets s = 0
    assert np.bincount(sp.element).tolist() == [11, 10, 10, 10]
    assert sp.element[10] == 0 and sp.xi[10] == pytest.approx(1.0)
    assert sp.element[11] == 1 and sp.xi[11] == pytest.approx(-0.8)
    assert sp.element[0] == 0 and sp.xi[0] == pytest.approx(-1.0)
    assert sp.element[40] == 3 and sp.xi[40] == pytest.approx(1.0)
    assert np.all((sp.xi >= -1) & (sp.xi <= 1))
    # xi reproduces s on the straight reference
    np.testing.assert_allclose(sp.element * 1.0 + (sp.xi + 1) / 2, sp.s, atol=1e-12)


def test_spots_several_filaments_global_ids():
    lengths = [4.0, 0.35, 20.0]
    el = [1.0] * 4 + [0.35] + [0.2] * 100
    sp = make_spots(lengths, [0, 4, 5], el)
    assert sp.first.tolist() == [0, 41, 45, 246]
    assert np.bincount(sp.filament).tolist() == [41, 4, 201]      # floor((L + 1e-7)/0.1) + 1
    assert sp.element[41:45].tolist() == [4, 4, 4, 4]
    f2 = slice(45, 246)
    assert sp.element[f2][:4].tolist() == [5, 5, 5, 6]             # s = 0.2 is on node 1 -> left
    assert sp.element[f2][-1] == 104
    assert np.bincount(sp.element[f2] - 5).tolist() == [3] + [2] * 99
    with pytest.raises(ValueError):
        make_spots([4.0], [0], [1.0] * 3)                          # lengths do not sum to L


# ----------------------------------------------------------------------------- fixtures

def two_parallel(gap=0.1, origin=(3.0, 5.0, 5.0)):
    """Filaments A (spots 0..40) along x and B (41..81) at y + gap; 4 elements of 1 um each."""
    sp = make_spots([4.0, 4.0], [0, 4], [1.0] * 8)
    o = np.asarray(origin)
    pos = np.zeros((sp.n, 3))
    pos[:, 0] = sp.s
    pos[sp.filament == 1, 1] = gap
    pos += o
    g1 = np.tile([1.0, 0.0, 0.0], (sp.n, 1))
    return sp, pos, g1


def linkers_at(points):
    lk = empty_linkers(len(points))
    lk.position = wrap(np.asarray(points, dtype=float), BOX)
    return lk


P = LinkerParams()  # paper: k_on = 1e5 -> p_on = 1


# ----------------------------------------------------------------------------- deterministic binding

def test_single_then_double_on_parallel_filaments():
    sp, pos, g1 = two_parallel()
    A20, B20 = 20, 41 + 20
    lk = linkers_at([pos[A20] + [0, 0.05, 0]])          # 0.050 from A20 and from B20
    rng = np.random.default_rng(0)
    ev = binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert len(ev) == 1 and ev[0].new_state == SINGLE and lk.state[0] == SINGLE
    first = int(lk.bonds[0, 0])
    assert first in (A20, B20)
    np.testing.assert_allclose(lk.position[0], pos[first])
    ev = binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert len(ev) == 1 and ev[0].new_state == DOUBLE and ev[0].other_spot == first
    assert lk.state[0] == DOUBLE and set(lk.bonds[0].tolist()) == {A20, B20}
    np.testing.assert_allclose(lk.position[0], 0.5 * (pos[A20] + pos[B20]))
    assert lk.bond_shift[0].tolist() == [0, 0, 0]
    assert binding_pass(lk, sp, pos, g1, BOX, P, DT, rng) == []    # doubly bound: no more events
    lk.check(sp.n)


def test_outside_tolerance_never_binds():
    sp, pos, g1 = two_parallel()
    lk = linkers_at([pos[20] + [0, 0, 0.052], pos[20] + [0, 0, 0.0489], pos[20] + [0, -0.0512, 0]])
    rng = np.random.default_rng(1)
    for _ in range(50):
        assert binding_pass(lk, sp, pos, g1, BOX, P, DT, rng) == []
    assert np.all(lk.state == FREE)
    # inside the shell, at its edges: binds
    lk = linkers_at([pos[20] + [0, 0, 0.0491], pos[25] + [0, 0, -0.0509]])
    assert len(binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)) == 2


def test_full_spot_refuses_second_linker():
    sp, pos, g1 = two_parallel()
    pts = [pos[20] + [0, 0, 0.05], pos[20] + [0, 0, -0.05]]   # only spot A20 is in range of both
    lk = linkers_at(pts)
    rng = np.random.default_rng(2)
    ev = binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert len(ev) == 1 and ev[0].spot == 20
    for _ in range(20):
        binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert sorted(lk.state.tolist()) == [FREE, DOUBLE]             # the other one never got A20
    assert lk.spot_occupancy(sp.n).max() == 1
    # capacity 2: both bind A20 in the same pass
    lk = linkers_at(pts)
    ev = binding_pass(lk, sp, pos, g1, BOX, LinkerParams(max_per_spot=2), DT, rng)
    assert [e.spot for e in ev] == [20, 20]


def test_no_duplicate_spot_pair_with_capacity_two():
    sp, pos, g1 = two_parallel()
    par = LinkerParams(max_per_spot=2)
    lk = linkers_at([pos[20] + [0, 0.05, 0]] * 2)
    rng = np.random.default_rng(3)
    for _ in range(5):
        binding_pass(lk, sp, pos, g1, BOX, par, DT, rng)
    # both bound to A20/B20 first; only one may link the pair A20-B20, the other stays single
    assert sorted(lk.state.tolist()) == [SINGLE, DOUBLE]


def test_no_binding_on_same_filament():
    sp, pos, g1 = two_parallel()
    pos = pos.copy()
    pos[sp.filament == 1] += [0, 3.0, 0]                     # B far away
    # bend A into a hairpin: spot 35 (element 3) and spot 9 (element 0) placed 0.1 from spot 20 (element 1)
    pos[35] = pos[20] + [0, 0.1, 0]
    pos[9] = pos[20] + [0, -0.1, 0]
    assert sp.element[[9, 20, 35]].tolist() == [0, 1, 3]
    rng = np.random.default_rng(4)
    lk = linkers_at([pos[20] + [0, 0, 0.05]])
    for _ in range(20):
        binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert lk.state[0] == SINGLE and lk.bonds[0, 0] == 20     # A19, A21, A9, A35 all on filament A
    # 4C rule (no shared node): element 3 is allowed, element 0 (adjacent to 1) and neighbours are not
    par = LinkerParams(require_different_filament=False)
    binding_pass(lk, sp, pos, g1, BOX, par, DT, rng)
    assert lk.state[0] == DOUBLE and lk.bonds[0].tolist() == [20, 35]


def test_nothing_binds_when_k_on_zero():
    rng0 = np.random.default_rng(5)
    sp, pos, g1 = two_parallel()
    lk = linkers_at([pos[k] + [0, 0.05, 0] for k in range(41)])
    par = LinkerParams(k_on=0.0)
    state = rng0.bit_generator.state
    for _ in range(10):
        assert binding_pass(lk, sp, pos, g1, BOX, par, DT, rng0) == []
    assert np.all(lk.state == FREE)
    assert rng0.bit_generator.state == state                  # no search, no RNG draws
    assert len(binding_pass(lk, sp, pos, g1, BOX, P, DT, rng0)) > 0  # same setup binds with k_on > 0


def test_binding_across_periodic_face(monkeypatch):
    """Spots of A at x = 0.01, of B at x = -0.09 (given wrapped: 9.91), linker at x = 9.96."""
    sp, pos, g1 = two_parallel()
    pos = pos.copy()
    pos[:, 0], pos[:, 1] = 5.0, 3.0 + sp.s                   # both along y, z = 5
    pos[sp.filament == 0, 0] = 0.01
    pos[sp.filament == 1, 0] = 9.91
    g1 = np.tile([0.0, 1.0, 0.0], (sp.n, 1))
    A20, B20 = 20, 61
    x = np.array([9.96, pos[A20, 1], 5.0])
    assert np.linalg.norm(x - pos[A20]) > 9.9                  # raw distance: no bond in 4C
    for search in (kin._CellGrid, TreeSearch):  # the cell list, and the k-d tree oracle in its place
        monkeypatch.setattr(kin, "_CellGrid", search)
        lk = linkers_at([x])
        rng = np.random.default_rng(6)
        par = LinkerParams()
        binding_pass(lk, sp, pos, g1, BOX, par, DT, rng)
        assert lk.state[0] == SINGLE and lk.bonds[0, 0] in (A20, B20)
        ev = binding_pass(lk, sp, pos, g1, BOX, par, DT, rng)
        assert lk.state[0] == DOUBLE and set(lk.bonds[0].tolist()) == {A20, B20}
        s1, s2 = lk.bonds[0]
        span = pos[s2] + lk.bond_shift[0] * BOX - pos[s1]
        assert np.linalg.norm(span) == pytest.approx(0.1, abs=1e-12)
        assert abs(lk.bond_shift[0, 0]) == 1 and np.all(lk.bond_shift[0, 1:] == 0)
        np.testing.assert_array_equal(ev[0].shift, lk.bond_shift[0])
        # midpoint sits on the face x = 0 (wrapped into [0, L))
        assert min(lk.position[0, 0], 10.0 - lk.position[0, 0]) == pytest.approx(0.04, abs=1e-12)
        ids, d = crosslink_vectors(lk, pos, BOX)
        assert np.linalg.norm(d[0]) == pytest.approx(0.1, abs=1e-12)


def test_angle_window_rejects_crossing_filaments():
    sp, pos, g1 = two_parallel()
    pos = pos.copy()
    g1 = g1.copy()
    B = sp.filament == 1
    pos[B] = [pos[20, 0], 5.0 - 2.0, 5.1] + sp.s[B, None] * [0, 1.0, 0]   # B along y, 0.1 above A20
    g1[B] = [0, 1.0, 0]
    B20 = 61
    assert np.linalg.norm(pos[B20] - pos[20]) == pytest.approx(0.1)
    x = 0.5 * (pos[20] + pos[B20])

    def run(par, n=5):
        lk = linkers_at([x])
        rng = np.random.default_rng(7)
        for _ in range(n):
            binding_pass(lk, sp, pos, g1, BOX, par, DT, rng)
        return int(lk.state[0])

    assert run(LinkerParams()) == DOUBLE                                   # any angle (default)
    assert run(LinkerParams(angle_window=(0.0, math.pi / 8))) == SINGLE    # crossing at 90 deg rejected
    assert run(LinkerParams(angle_window=(math.pi / 2, math.pi / 8))) == DOUBLE
    with pytest.raises(ValueError):
        binding_pass(linkers_at([x]), sp, pos, None, BOX, LinkerParams(angle_window=(0, 0.3)), DT,
                     np.random.default_rng(0))


# ----------------------------------------------------------------------------- random networks

def random_network(rng, n_fil=150, length=1.0, box=3.0):
    b = np.full(3, box)
    sp = make_spots(np.full(n_fil, length), np.arange(n_fil) * 2, np.full(2 * n_fil, length / 2))
    x0 = rng.random((n_fil, 3)) * b
    t = rng.normal(size=(n_fil, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    pos = x0[sp.filament] + sp.s[:, None] * t[sp.filament]     # unwrapped: filaments stick out of the box
    return sp, pos, t[sp.filament].copy(), b, t


def assemble(seed, n_steps=60, n_link=3000):
    """Frozen-shape filaments that jiggle rigidly each step (so that shells get swept)."""
    rng = np.random.default_rng(seed)
    sp, pos, g1, b, _ = random_network(rng)
    par = LinkerParams()
    lk = initial_linkers(n_link, b, rng)
    births = []
    for _ in range(n_steps):
        pos = pos + rng.normal(0, 0.02, size=(sp.first.size - 1, 3))[sp.filament]
        diffuse_free(lk, par.D, DT, b, rng)
        follow_spots(lk, pos, b)
        for e in binding_pass(lk, sp, pos, g1, b, par, DT, rng):
            if e.new_state == DOUBLE:
                births.append((e.other_spot, e.spot, pos[e.spot] + e.shift * b - pos[e.other_spot],
                               lk.position[e.linker].copy(), pos[e.other_spot].copy(), e.shift))
        assert lk.spot_occupancy(sp.n).max() <= 1
        lk.check(sp.n)
    return lk, sp, pos, b, births


def test_every_crosslink_at_birth_spans_linker_length():
    lk, sp, pos, b, births = assemble(11)
    assert len(births) >= 50, len(births)
    assert sum(np.any(sh != 0) for *_, sh in births) >= 10    # many across faces (unwrapped spot_pos)
    for s1, s2, span, x_link, x1, _ in births:
        assert 0.098 <= np.linalg.norm(span) <= 0.102                         # with the stored shift
        assert np.allclose(span, minimum_image(span, b))                       # shift = minimum image
        assert sp.filament[s1] != sp.filament[s2]
        np.testing.assert_allclose(x_link, wrap(x1 + 0.5 * span, b), atol=1e-12)
    topo = crosslink_topology(lk, sp)
    assert topo["linker"].size == lk.counts()[2]
    assert np.all(topo["filament0"] != topo["filament1"])


def test_same_seed_same_result_and_search_methods_agree(monkeypatch):
    """Same seed, same events; the cell list's events equal those with the k-d tree oracle's
    candidates (both lists are refiltered by the same exact shell test); another seed differs."""
    a = assemble(12, n_steps=15)[0]
    b = assemble(12, n_steps=15)[0]
    monkeypatch.setattr(kin, "_CellGrid", TreeSearch)
    c = assemble(12, n_steps=15)[0]
    monkeypatch.undo()
    d = assemble(13, n_steps=15)[0]
    for x in (b, c):
        for k in ("position", "state", "bonds", "bond_shift"):
            np.testing.assert_array_equal(getattr(a, k), getattr(x, k))
    assert a.counts()[1] > 0
    assert not np.array_equal(a.bonds, d.bonds)


def test_follow_spots_after_motion():
    sp, pos, g1 = two_parallel()
    lk = linkers_at([pos[20] + [0, 0.05, 0], pos[5] + [0, 0, 0.05]])
    rng = np.random.default_rng(8)
    binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    binding_pass(lk, sp, pos, g1, BOX, P, DT, rng)
    assert lk.state.tolist() == [DOUBLE, DOUBLE]
    moved = pos + [7.0, -12.0, 20.0]                         # any shift, unwrapped coordinates
    follow_spots(lk, moved, BOX)
    for i in range(2):
        s1, s2 = lk.bonds[i]
        np.testing.assert_allclose(lk.position[i], wrap(0.5 * (moved[s1] + moved[s2]), BOX), atol=1e-12)
    assert np.all((lk.position >= 0) & (lk.position < 10))


# ----------------------------------------------------------------------------- free diffusion

def test_free_linker_msd_is_6Dt_in_periodic_box():
    """N = 4000 linkers, box 1 um (frequent wrapping), 20 steps of 0.01 s, D = kT/(3 pi eta L_l).
    r^2 = sum of 3 N(0, 2Dt)^2: mean 6Dt, relative SE sqrt(6)/3/sqrt(N) = 1.3 %; tolerance 4 SE."""
    par = LinkerParams()
    assert par.D == pytest.approx(4.0453e-3 / (3 * math.pi * 1e-3 * 0.1), rel=1e-4)   # 4.29 um^2/s
    N, b = 4000, np.full(3, 1.0)
    rng = np.random.default_rng(9)
    lk = initial_linkers(N, b, rng)
    x0 = lk.position.copy()
    tot = np.zeros((N, 3))
    incs = []
    for n in range(1, 21):
        prev = lk.position.copy()
        d = diffuse_free(lk, par.D, DT, b, rng)
        incs.append(d)
        tot += d
        np.testing.assert_allclose(minimum_image(lk.position - prev - d, b), 0, atol=1e-12)
        assert np.all((lk.position >= 0) & (lk.position < 1.0))
        if n in (1, 5, 20):
            msd = np.mean(np.sum(tot**2, axis=1))
            se = math.sqrt(6) / 3 / math.sqrt(N)
            assert abs(msd / (6 * par.D * n * DT) - 1) < 4 * se, (n, msd)
    np.testing.assert_allclose(minimum_image(lk.position - (x0 + tot), b), 0, atol=1e-9)
    z = np.concatenate(incs).ravel() / math.sqrt(2 * par.D * DT)
    assert z.size == 240_000 and np.abs(z).max() > 4.0          # no truncation (P(|z|>4) = 6e-5)
    # bound linkers do not diffuse
    lk.state[:10] = SINGLE
    lk.bonds[:10, 0] = 0
    p10 = lk.position[:10].copy()
    diffuse_free(lk, par.D, DT, b, rng)
    np.testing.assert_array_equal(lk.position[:10], p10)


# ----------------------------------------------------------------------------- p_on < 1

def isolated_spots(n_side, spacing=0.5):
    """One spot per filament (filaments 0.05 um long), on a cubic grid of the given spacing."""
    n = n_side**3
    sp = make_spots(np.full(n, 0.05), np.arange(n), np.full(n, 0.05))
    assert sp.n == n
    g = (np.indices((n_side,) * 3).reshape(3, -1).T + 0.5) * spacing
    return sp, g.astype(float), np.tile([1.0, 0, 0], (n, 1)), np.full(3, n_side * spacing)


def test_p_on_one_candidate_and_two_candidates():
    """p_on = 1 - exp(-k_on dt) = 0.3 per candidate. One feasible spot (N = 8000 linkers): bound
    fraction 0.3, SE sqrt(p(1-p)/N) = 0.0051. Two feasible spots on different filaments (N = 4000):
    1 - (1-p)^2 = 0.51 (4C draws per candidate), SE 0.0079. Tolerance 4 SE."""
    p = 0.3
    par = LinkerParams(k_on=-math.log(1 - p) / DT)
    assert par.p_on(DT) == pytest.approx(p)
    rng = np.random.default_rng(10)
    sp, pos, g1, b = isolated_spots(20)
    u = rng.normal(size=(sp.n, 3))
    lk = linkers_at(pos + 0.05 * u / np.linalg.norm(u, axis=1, keepdims=True))
    ev = binding_pass(lk, sp, pos, g1, b, par, DT, rng)
    f = len(ev) / sp.n
    assert abs(f - p) < 4 * math.sqrt(p * (1 - p) / sp.n), f
    assert all(e.spot == e.linker for e in ev)
    # two candidates: move every second spot 0.1 from its predecessor -> linker at the midpoint
    pos2 = pos.copy()
    pos2[1::2] = pos2[0::2] + [0.1, 0, 0]
    lk = linkers_at(0.5 * (pos2[0::2] + pos2[1::2]))
    n = lk.n
    ev = binding_pass(lk, sp, pos2, g1, b, par, DT, rng)
    p2 = 1 - (1 - p) ** 2
    f2 = len(ev) / n
    assert abs(f2 - p2) < 4 * math.sqrt(p2 * (1 - p2) / n), f2


# ----------------------------------------------------------------------------- unbinding

def bound_linkers(n, state):
    lk = empty_linkers(n)
    lk.state[:] = state
    if state == SINGLE:
        lk.bonds[:, 0] = np.arange(n)
    else:
        lk.bonds[:] = np.arange(2 * n).reshape(n, 2)
    return lk


def test_unbinding_skipped_when_k_off_zero():
    rng = np.random.default_rng(14)
    lk = bound_linkers(100, DOUBLE)
    st = rng.bit_generator.state
    for k_off in (0.0, 1e-9):
        assert unbinding_pass(lk, LinkerParams(k_off=k_off), DT, rng) == []
    assert rng.bit_generator.state == st and np.all(lk.state == DOUBLE)


def test_singly_bound_lifetime_is_exponential():
    """k_off = 5/s, dt = 0.01 s, N = 5000. Survival at t = n dt is (1-p)^n = exp(-k_off t) exactly
    (p = 1 - exp(-k_off dt)); checked at 0.1, 0.2, 0.4 s with binomial SE; mean lifetime dt/p
    (geometric, SE sqrt(1-p)/p dt/sqrt(N) = 2.8 ms). Tolerance 4 SE."""
    N, k_off = 5000, 5.0
    par = LinkerParams(k_off=k_off)
    p = par.p_off(DT)
    lk = bound_linkers(N, SINGLE)
    rng = np.random.default_rng(15)
    life = np.full(N, -1)
    for n in range(1, 1001):
        for e in unbinding_pass(lk, par, DT, rng):
            assert e.old_state == SINGLE and e.new_state == FREE and e.remaining == -1 and e.spot == e.linker
            life[e.linker] = n
        if n in (10, 20, 40):
            S = np.mean(lk.state == SINGLE)
            ex = math.exp(-k_off * n * DT)
            assert abs(S - ex) < 4 * math.sqrt(ex * (1 - ex) / N), (n, S, ex)
        if not np.any(lk.state == SINGLE):
            break
    assert np.all(life > 0) and np.all(lk.bonds == -1)
    tau = life * DT
    se = math.sqrt(1 - p) / p * DT / math.sqrt(N)
    assert abs(tau.mean() - DT / p) < 4 * se, tau.mean()
    lk.check()


def test_doubly_bound_dissolves_at_most_one_bond_per_step():
    """k_off = 30/s (p = 0.26), N = 5000: per pass 2 -> 1 with 1 - (1-p)^2 (SE 0.0071), never 2 -> 0;
    the dissolved bond is slot 0 or 1 with probability 1/2 each (SE 0.011). Tolerance 4 SE."""
    N = 5000
    par = LinkerParams(k_off=30.0)
    p = par.p_off(DT)
    lk = bound_linkers(N, DOUBLE)
    lk.bond_shift[:] = 1
    rng = np.random.default_rng(16)
    ev = unbinding_pass(lk, par, DT, rng)
    q = 1 - (1 - p) ** 2
    assert abs(len(ev) / N - q) < 4 * math.sqrt(q * (1 - q) / N)
    assert np.all(lk.state >= SINGLE)
    slot0 = 0
    for e in ev:
        i = e.linker
        assert e.old_state == DOUBLE and e.new_state == SINGLE
        assert {e.spot, e.remaining} == {2 * i, 2 * i + 1}
        assert lk.bonds[i].tolist() == [e.remaining, -1] and np.all(lk.bond_shift[i] == 0)
        slot0 += e.spot == 2 * i
    f = slot0 / len(ev)
    assert abs(f - 0.5) < 4 * math.sqrt(0.25 / len(ev))
    lk.check()
    # over further passes a linker loses at most one bond per step
    for _ in range(10):
        before = lk.state.copy()
        unbinding_pass(lk, par, DT, rng)
        assert np.all(before - lk.state <= 1)
        lk.check()
