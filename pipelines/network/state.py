"""A network: filaments (beam model), binding spots, linkers and crosslink beams, with checkpoints.

Positions are stored **unwrapped**: every filament is a continuous curve that may extend past the
box faces (its elements need no unshifting), and each crosslink keeps the integer image shift of
its second spot fixed at birth, so linker vectors are ``p_b + shift * box - p_a``.  Free linkers
are stored wrapped into [0, box).  Pictures and minimum-image analyses wrap what they need.
"""
from dataclasses import dataclass

import numpy as np

from beamfem.elements import _link_kernels as lk
from beamfem.elements.linker import Crosslinks
from beamfem.model import BeamModel, element_boundaries
from pipelines import checkpoint
from pipelines.network import linkers as kin
from pipelines.network.spots import Spots, make_spots


def random_filaments(scene, rng):
    """Straight filaments: the central one, explicit ones, then uniform centres in the box with
    isotropic directions."""
    polylines, n_el = [], []
    if scene.central is not None:
        c = 0.5 * scene.box
        half = 0.5 * scene.central["length"] * scene.central["axis"]
        polylines.append(np.array([c - half, c + half]))
        n_el.append(scene.central["elements"])
    for p in scene.explicit:
        polylines.append(np.array(p))
        n_el.append(scene.filament_elements)
    n = scene.n_filaments
    centres = rng.random((n, 3)) * scene.box
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    half = 0.5 * scene.filament_length * u
    polylines += [np.array([a - h, a + h]) for a, h in zip(centres, half)]
    n_el += [scene.filament_elements] * n
    return polylines, n_el


def stored_stations(element_filament, element_length):
    """``BeamModel.stations`` of a stored discretization (elements numbered along each filament,
    the ``from_polylines`` layout): None for a filament of equal elements."""
    ef, l = np.asarray(element_filament, np.int64), np.asarray(element_length, float)
    return [element_boundaries(l[ef == f]) for f in range(int(ef.max(initial=-1)) + 1)]


@dataclass
class Network:
    scene: object
    model: BeamModel
    endpoints: np.ndarray  # (nf, 2, 3) reference straight filaments, um
    n_elements: np.ndarray  # (nf,)
    spots: Spots
    linkers: kin.Linkers
    crosslinks: Crosslinks
    link_of_linker: np.ndarray  # (n_linkers,) crosslink index of a doubly bound linker, else -1
    time: float = 0.0
    step: int = 0

    @classmethod
    def initial(cls, scene, rng):
        polylines, n_el = random_filaments(scene, rng)
        model = BeamModel.from_polylines(polylines, n_el, scene.stiffness) if polylines else None
        net = cls._assemble_parts(scene, model, np.array(polylines).reshape(-1, 2, 3), np.array(n_el, int))
        net.linkers = kin.initial_linkers(scene.linkers["count"], scene.box, rng)
        net.link_of_linker = np.full(net.linkers.n, -1, np.int64)
        return net

    @classmethod
    def _assemble_parts(cls, scene, model, endpoints, n_el):
        fl = [f.length for f in model.filaments]
        starts = [int(f.elements[0]) for f in model.filaments]
        spots = make_spots(fl, starts, model.elements.l, scene.linkers["spot_spacing"])
        return cls(scene, model, endpoints, n_el, spots, kin.empty_linkers(0),
                   Crosslinks(model, scene.linker_stiffness), np.zeros(0, np.int64))

    def linker_params(self, k_on=None, k_off=None):
        s = self.scene
        L = s.linkers
        D = s.kT / (3 * np.pi * s.viscosity * L["length"])
        return kin.LinkerParams(length=L["length"], tolerance=L["tolerance"],
                                k_on=L["k_on"] if k_on is None else k_on,
                                k_off=L["k_off"] if k_off is None else k_off, diffusion=D,
                                max_per_spot=L["max_per_spot"], angle_window=L["angle_window"],
                                free_binding=L["free_binding"],
                                temperature=max(s.temperature, 1e-300), viscosity=s.viscosity)

    def spot_states(self):
        """Current spot positions (unwrapped) and g1 vectors (n_spots, 3)."""
        m = self.model
        return lk.spot_states_all(m.node_r, m.node_t, m.node_q, m.elements.nodes, m.elements.l,
                                  self.spots.element, self.spots.xi)

    def apply_events(self, bind_events, unbind_events):
        """Create/delete crosslink beams for 1->2 and 2->1 events; True if the set changed."""
        changed = False
        for ev in unbind_events:
            if ev.old_state == 2:
                k = self.link_of_linker[ev.linker]
                self.crosslinks.remove(k)
                self.link_of_linker[self.link_of_linker > k] -= 1
                self.link_of_linker[ev.linker] = -1
                changed = True
        for ev in bind_events:
            if ev.new_state == 2:
                a, b = ev.other_spot, ev.spot
                sp = self.spots
                self.link_of_linker[ev.linker] = self.crosslinks.add(
                    (int(sp.element[a]), float(sp.xi[a])), (int(sp.element[b]), float(sp.xi[b])),
                    np.asarray(ev.shift, float) * self.scene.box)
                changed = True
        return changed

    # --- checkpoints -------------------------------------------------------------------------

    def save(self, path, stage, extra_attrs=None, extra_groups=None):
        m = self.model
        cl = self.crosslinks
        topo = self.crosslink_topology()
        groups = {
            "box": {"edges": (self.scene.box, "um")},
            "filaments": {
                "endpoints": (self.endpoints, "um", "reference straight filaments (start, end)"),
                "elements_per_filament": (self.n_elements, "1"),
                "node_position": (m.node_r, "um", "unwrapped; NaN on middle (rotation-only) nodes"),
                "node_tangent": (m.node_t, "1", "d r / d s at boundary nodes"),
                "node_quaternion": (m.node_q, "1", "triad (w, x, y, z), material -> spatial"),
                "node_is_boundary": (m.node_boundary, "1"),
                "element_nodes": (m.elements.nodes, "1", "left, right, middle node ids"),
                "element_length": (m.elements.l, "um"),
                "element_filament": (self.element_filament(), "1"),
            },
            "linkers": {
                "position": (self.linkers.position, "um", "free: wrapped; bound: on the spot/midpoint"),
                "state": (self.linkers.state, "1", "0 free, 1 singly, 2 doubly bound"),
                "bonds": (self.linkers.bonds, "1", "spot ids (-1: none)"),
                "bond_shift": (self.linkers.bond_shift, "1", "image shift of the 2nd spot, box edges"),
                "crosslink_index": (self.link_of_linker, "1"),
            },
            "crosslinks": {
                "element": (cl.elem, "1", "elements of both ends"),
                "xi": (cl.xi, "1", "element coordinate of both ends, [-1, 1]"),
                "filament": (topo["filament"], "1"),
                "s": (topo["s"], "um", "arc length of both ends along their filaments"),
                "joint_quaternion": (cl.Q, "1", "frozen spot-to-linker rotations"),
                "shift": (cl.shift, "um", "periodic image offset of end b"),
                "reference_length": (cl.L0, "um"),
            },
            "spots": {"filament": (self.spots.filament, "1"), "element": (self.spots.element, "1"),
                      "xi": (self.spots.xi, "1"), "s": (self.spots.s, "um")},
        }
        groups.update(extra_groups or {})
        attrs = {"time_s": self.time, "step": self.step, "seed": self.scene.seed, **(extra_attrs or {})}
        return checkpoint.write(path, stage, groups, attrs, config=self.scene.raw)

    def element_filament(self):
        out = np.empty(self.model.elements.n, np.int64)
        for i, f in enumerate(self.model.filaments):
            out[f.elements] = i
        return out

    def crosslink_topology(self):
        cl = self.crosslinks
        ef = self.element_filament()
        fil = ef[cl.elem] if cl.n else np.zeros((0, 2), np.int64)
        s = np.zeros((cl.n, 2))
        for k in range(cl.n):
            for j in range(2):
                e = cl.elem[k, j]
                f = self.model.filaments[ef[e]]
                i = int(np.nonzero(f.elements == e)[0][0])
                s[k, j] = f.s_start[i] + 0.5 * (cl.xi[k, j] + 1.0) * self.model.elements.l[e]
        return {"filament": fil, "s": s}

    @classmethod
    def load(cls, path, scene, stage=None):
        attrs, g = checkpoint.read(path, stage)
        f = g["filaments"]
        polylines = list(f["endpoints"])
        model = BeamModel.from_polylines(polylines, f["elements_per_filament"], scene.stiffness,
                                         stored_stations(f["element_filament"], f["element_length"]))
        model.node_r[:] = f["node_position"]
        model.node_t[:] = f["node_tangent"]
        model.node_q[:] = f["node_quaternion"]
        net = cls._assemble_parts(scene, model, f["endpoints"], f["elements_per_filament"])
        L = g["linkers"]
        net.linkers = kin.Linkers(L["position"], L["state"], L["bonds"], L["bond_shift"])
        net.link_of_linker = L["crosslink_index"]
        c = g["crosslinks"]
        cl = net.crosslinks
        cl.elem, cl.xi, cl.Q, cl.shift, cl.L0 = (c["element"].reshape(-1, 2), c["xi"].reshape(-1, 2),
                                                 c["joint_quaternion"].reshape(-1, 2, 4), c["shift"].reshape(-1, 3),
                                                 c["reference_length"])
        net.time = float(attrs["time_s"])
        net.step = int(attrs["step"])
        return net, attrs, g
