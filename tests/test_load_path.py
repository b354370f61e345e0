"""Load-free parts of a pulled network (pipelines/load_path.py).

A hand-built structure with every kind of part: filament A (clamped at s = 0, pinned at s = 3, the
loaded one); filament B hanging on A by one crosslink; filament C hanging on B by one crosslink
that crosses a periodic face (C is stored one box length away, the crosslink carries the shift);
filament D linked twice to C (a loop hanging on the same single crosslink); filament E crosslinked
only to A's end element beyond A's pin.  The full static solve (no pruning) must move every
load-free part rigidly with its attachment: ``carry`` from the reference state reproduces it.
"""
import numpy as np
import pytest

from beamfem.elements.linker import Crosslinks, default_stiffness
from beamfem.loads import PointLoad, support_mask
from beamfem.model import BeamModel, Stiffness
from beamfem.static import StaticProblem, solve_static
from pipelines.load_path import carry, load_path

ACTIN = Stiffness.from_material(E=1e9, G=1e9 / 2.6, A=1.9e-7, I2=2.85e-11, I3=2.85e-11, Ip=5.7e-11)
BOX = np.array([10.0, 0.0, 0.0])


def structure():
    lines = [np.array([[0.0, 0, 0], [4.0, 0, 0]]),            # A (4 elements): clamp s=0, pin s=3
             np.array([[1.5, 0.1, -1.0], [1.5, 0.1, 2.0]]),   # B crosses A at s_A = 1.5, s_B = 1
             np.array([[11.6, -1.0, 1.5], [11.6, 2.0, 1.5]]),  # C, stored + BOX; near B at s_B = 2.5
             np.array([[11.7, 0.8, 0.5], [11.7, 0.8, 2.5]]),  # D, twice linked to C
             np.array([[3.5, -0.1, -1.0], [3.5, -0.1, 1.0]])]  # E, on A's end beyond the pin
    m = BeamModel.from_polylines(lines, [4, 3, 3, 2, 2], ACTIN)
    cl = Crosslinks(m, default_stiffness())
    cl.add(m.locate(0, 1.5), m.locate(1, 1.0))
    cl.add(m.locate(1, 2.5), m.locate(2, 1.1), shift=-BOX)
    cl.add(m.locate(2, 1.8), m.locate(3, 0.1))
    cl.add(m.locate(3, 1.9), m.locate(2, 2.0))
    cl.add(m.locate(0, 3.5), m.locate(4, 1.0))
    return m, cl


def pinned_node(m, filament, s):
    e, xi = m.locate(filament, s)
    return int(m.elements.nodes[e, 0 if xi < 0 else 1])


def test_parts_and_attachments():
    m, cl = structure()
    load_e, _ = m.locate(0, 1.2)
    pins = [pinned_node(m, 0, 0.0), pinned_node(m, 0, 3.0)]
    path = load_path(m, cl, np.arange(m.elements.n), load_e, pins)
    fil = np.repeat(np.arange(5), [4, 3, 3, 2, 2])
    # A is kept whole: its end element beyond the pin hangs on a node (not load-free in the
    # discrete model); B+C+D hang on one crosslink of A, E on one crosslink of A's end element
    assert set(np.nonzero(path.element_kept)[0].tolist()) == {0, 1, 2, 3}
    assert all(p.attachment[0] == "spot" for p in path.parts) and len(path.parts) == 2
    bcd = next(p for p in path.parts if p.attachment[1] == m.locate(0, 1.5)[0])
    assert set(fil[bcd.elements]) == {1, 2, 3} and sorted(bcd.links) == [0, 1, 2, 3]
    assert bcd.attachment[2] == pytest.approx(m.locate(0, 1.5)[1])
    # C and D are stored one box length away: their offset brings them next to B (and A)
    for e in bcd.elements:
        np.testing.assert_array_equal(bcd.element_offset[int(e)], -BOX if fil[e] in (2, 3) else 0.0)
    e_part = next(p for p in path.parts if p is not bcd)
    assert set(fil[e_part.elements]) == {4} and list(e_part.links) == [4]
    assert e_part.attachment[1] == 3
    assert not path.link_kept.any() and set(path.held_nodes) == set(bcd.nodes) | set(e_part.nodes)


def test_parts_hanging_only_on_the_supports_do_not_move():
    m, cl = structure()
    load_e, _ = m.locate(0, 1.2)
    pins = [pinned_node(m, 0, 0.0), pinned_node(m, 0, 3.0), pinned_node(m, 4, 0.0)]
    path = load_path(m, cl, np.arange(m.elements.n), load_e, pins)
    # E is now pinned at its own end: it hangs on the ground and on a crosslink -> a cycle, kept
    assert path.element_kept[12] and path.element_kept[13]
    # without the link to A, E hangs on the supports only
    cl.remove(4)
    path = load_path(m, cl, np.arange(m.elements.n), load_e, pins)
    ground = [p for p in path.parts if p.attachment[0] == "ground"]
    assert len(ground) == 1 and set(ground[0].elements) == {12, 13}
    state = m.state()
    m.node_r[:] += 0.1  # any motion of the rest
    carry(m, cl, path, state)
    np.testing.assert_array_equal(m.node_r[ground[0].nodes], state[0][ground[0].nodes])


@pytest.mark.parametrize("force", [[0.0, 0.0, 0.02], [0.0, 0.3, 0.3]])
def test_full_solve_moves_load_free_parts_rigidly(force):
    """Full static solve (nothing pruned) vs carry of the parts from the reference state."""
    m, cl = structure()
    pins = [pinned_node(m, 0, 0.0), pinned_node(m, 0, 3.0)]
    fixed = support_mask(m, [(0, 0.0, "clamped"), (0, 3.0, "pinned")])
    load = PointLoad.at(m, 0, 1.2, force=force)
    ref = m.state()
    sp = StaticProblem(m, [load], fixed, extra=[cl])
    solve_static(sp, steps=4)
    full = m.state()
    path = load_path(m, cl, np.arange(m.elements.n), load.element, pins)
    moved = np.nanmax(np.abs(full[0] - ref[0]))
    assert moved > 1e-3  # the load does move the structure (else the test shows nothing)
    held = path.held_nodes
    # put the parts back to their reference state, then carry them
    m.node_r[held], m.node_t[held], m.node_q[held] = ref[0][held], ref[1][held], ref[2][held]
    carry(m, cl, path, ref)
    b = held[m.node_boundary[held]]
    np.testing.assert_allclose(m.node_r[b], full[0][b], atol=1e-8 * (1 + moved))
    np.testing.assert_allclose(m.node_t[b], full[1][b], atol=1e-8)
    dots = np.abs(np.einsum("ij,ij->i", m.node_q[held], full[2][held]))
    np.testing.assert_allclose(dots, 1.0, atol=1e-10)
    # and the parts carry no force: their elements are stress-free in the full solution
    assert np.abs(cl.forces()[1]).max() < 1e-6 * np.linalg.norm(force)
