"""Path-following by load-point displacement control: the force of a point load as an unknown.

A dead point load ``F v`` at a point of a filament enters the residual as ``R(u) - F f`` with
``f`` the vector that spreads a unit force along ``v`` over the DOFs (pN per pN).  ``f`` is also
the gradient of the load point's displacement along the force, ``g(u) = (x(u) - x_0) . v`` (um),
its work-conjugate.  Under load control a soft network (a loaded filament that swings about its
crosslinks at zero load, ~0.3 pN/um) or a limit point of ``F(d)`` defeats Newton: its predictor
overshoots by the ratio of the secant to the tangent stiffness.  Prescribing ``d`` instead, with
``F`` the unknown, gives the bordered Newton system

    [ K    -f ] [du]   [ -R         ]
    [ f^T   0 ] [dF] = [ d - g(u)   ]

which stays regular through limit points of the load (where K is singular).  It is solved with
the factors of K alone (an indefinite K past a limit point goes to the solver's LDL^T):

    a = K^-1 (-R),   b = K^-1 f,   dF = (d - g - f.a) / (f.b),   du = a + dF b.

``LoadPointControl`` is the ``border`` that ``beamfem.newton`` solves this system with (the
rotation trust region scales ``du`` and ``dF`` together).  ``to_force`` steps ``d`` from the
current state until ``F`` reaches a target and lands there; the caller then solves the state at
the target force under load control (a dead load: the recorded state is an equilibrium at the
force itself, not at a displacement).
"""
from dataclasses import dataclass

import numpy as np

from beamfem.newton import NewtonFailure


class LoadPointControl:
    """The border of a displacement-controlled Newton solve (module docstring).

    load: (ndof,) the unit point force spread over the DOFs, f; measure(): g of the current state,
    um; set_force(F): puts the load ``F f`` into the problem's residual; force: the present F, pN.
    ``target``: the prescribed displacement d, um (at first the present one)."""

    def __init__(self, load, measure, set_force, force):
        self.load = np.asarray(load, float)
        self.measure = measure
        self._set_force = set_force
        self.load_factor = float(force)
        self.target = float(measure())

    def set_load_factor(self, F):
        """Put the force F (pN) into the residual."""
        self.load_factor = float(F)
        self._set_force(self.load_factor)

    def gap(self):
        """d - g(u), um: how far the state is from the prescribed displacement."""
        return self.target - float(self.measure())

    def bordered(self, a, b):
        """The increment ``(du, dF)`` of the bordered system from ``a = K^-1 (-R)`` and ``b = K^-1 f``."""
        fb = float(self.load @ b)
        if not fb != 0.0:
            raise NewtonFailure("displacement control: the load point does not move under its force (f.K^-1 f = 0)")
        dF = (self.gap() - float(self.load @ a)) / fb
        return a + dF * b, dF


@dataclass(frozen=True)
class PathSteps:
    """Step control of ``to_force``: the first and the largest displacement step (um), the
    growth after an easy solve (at most ``easy`` Newton iterations) and the cut after a failed one,
    the smallest step, the steps allowed, and the force tolerance of the landing (a fraction of the
    force to go); ``stop_at_limit``: a fall of the force along the path (a limit point of the load,
    past which a dead load jumps) ends the path with ``LimitPoint``."""
    first: float = 0.1
    max_step: float = 0.4
    grow: float = 2.0
    easy: int = 4
    cut: float = 0.5
    min_step: float = 1e-4
    max_steps: int = 40
    land_rtol: float = 0.02
    stop_at_limit: bool = False


class LimitPoint(NewtonFailure):
    """The force fell along the path (``PathSteps.stop_at_limit``): past a limit point a dead load
    leaves the path, and its equilibrium is that of the jump, not the path's."""


@dataclass
class Followed:
    """What ``to_force`` did: Newton iterations of its converged solves and of its failed ones,
    displacement steps converged and failed, the force and displacement reached."""
    iterations: int = 0
    failed_iterations: int = 0
    steps: int = 0
    failures: int = 0
    force: float = float("nan")
    displacement: float = float("nan")


def to_force(solve, control, F, steps, state, set_state, counted=None):
    """Step the prescribed displacement of ``control`` until its force reaches ``F`` (pN) within
    ``steps.land_rtol`` of the force to go, from the current state (an equilibrium at
    ``control.load_factor`` < F); returns ``Followed`` (the state then there) or raises
    ``NewtonFailure`` (the state and force restored to the start's; ``LimitPoint`` where the force
    falls along the path, with ``steps.stop_at_limit``).

    solve(control) -> Newton iterations of the displacement-controlled solve at ``control.target``
    (raising ``NewtonFailure``); state() / set_state(s): the problem's state; counted(): the
    iterations made so far by every attempt (failed ones too), for ``Followed.failed_iterations``.

    Steps: ``h`` grows by ``grow`` (up to ``max_step``) after a solve of at most ``easy``
    iterations and is cut by ``cut`` after a failure; while the force rises, the next step is at
    most the secant's estimate of the displacement to ``F`` (d where the line through the last two
    points reaches F, plus the landing tolerance); once a point lies above ``F``, the steps are
    secant (regula falsi) steps between the last points below and above it.
    """
    F0, start = control.load_factor, state()
    out = Followed()
    go = F - F0
    d, Fd = control.measure(), F0
    h, below, above = steps.first, None, None  # the last converged (d, F) below the target, the last above
    n = 0
    while n < steps.max_steps:
        n += 1
        saved, Fs = state(), control.load_factor
        control.target = d + h
        before = counted() if counted is not None else 0
        try:
            k = solve(control)
        except NewtonFailure as err:
            set_state(saved)
            control.set_load_factor(Fs)
            out.failures += 1
            if counted is not None:
                out.failed_iterations += counted() - before
            h *= steps.cut
            if abs(h) < steps.min_step:
                set_state(start)
                control.set_load_factor(F0)
                raise NewtonFailure(f"displacement control: no step from d = {d:.6g} um at F = {Fs:.6g} pN "
                                    f"towards {F:.6g} pN ({err})") from None
            continue
        out.iterations += k
        out.steps += 1
        d_new, F_new = control.target, control.load_factor
        if steps.stop_at_limit and (F_new - Fd) * (d_new - d) < 0:
            set_state(start)
            control.set_load_factor(F0)
            raise LimitPoint(f"displacement control: the force falls from {Fd:.6g} to {F_new:.6g} pN between "
                             f"d = {d:.6g} and {d_new:.6g} um: a limit point of the load")
        if abs(F_new - F) <= steps.land_rtol * abs(go):
            out.force, out.displacement = F_new, d_new
            return out
        if F_new > F:
            above = (d_new, F_new)
        else:
            below = (d_new, F_new)
        if above is not None:  # F bracketed: regula falsi between the last points below and above
            lo = below if below is not None else (d, Fd)
            h = lo[0] + (F - lo[1]) * (above[0] - lo[0]) / (above[1] - lo[1]) - d_new
        else:
            h = min(h * steps.grow if k <= steps.easy else h, steps.max_step)
            slope = (F_new - Fd) / (d_new - d)
            if slope > 0:
                h = min(h, (F - F_new) / slope * (1 + steps.land_rtol))
        d, Fd = d_new, F_new
    set_state(start)
    control.set_load_factor(F0)
    raise NewtonFailure(f"displacement control: {F:.6g} pN not reached in {steps.max_steps} steps "
                        f"(at {Fd:.6g} pN, d = {d:.6g} um)")
