"""Step control of every continuation: a parameter ``p`` (a load factor, a force in pN, a time in
s) is advanced from ``a`` to ``b`` in trial steps, each one a nonlinear solve (``newton.newton``)
that either converges or raises ``NewtonFailure``.

``advance(attempt, a, b, steps, state, set_state)`` holds the current value ``p`` and the step
``h`` (``Steps.first`` at the start) and repeats, while ``p < until`` (default ``b``):

* trial value ``p'`` (``Steps.snap``): with ``snap = s``, ``p' = b`` if ``p + s h >= b``, else
  ``p + h`` (a load ends on ``b`` exactly; ``s > 1`` also takes a last step of up to ``s h``
  rather than leaving a sliver); with ``snap = None``, the increment ``dh = min(h, b - p)`` and
  ``p' = p + dh`` (a time step: the solve's ``dt`` is the increment exactly);
* ``attempt(trial)`` solves at ``trial.value`` and returns its Newton iterations;
* on ``NewtonFailure`` the state taken before the trial is restored (``set_state(state())``) and
  the failure counted (``cuts``); ``on_failure(trial, err)``, if given, may end the advance (it
  returns the iterations of a solve that reached ``b`` otherwise, the state then at ``b``) or
  raise; then the step is cut, ``h <- cut h``, while ``cuts <= max_cuts`` and ``h > min_step``
  (either limit None: none); when neither allows it, ``last_resort(trial, err)`` returns the
  iterations of another way to ``trial.value`` (the state then there, counted as a converged
  step) or raises, and without one ``StepsExhausted`` is raised;
* after a converged step ``p <- p'``, and after ``grow_after`` converged steps in a row (since the
  last failure or growth) a step below ``max_step`` grows, ``h <- min(grow h, max_step)``; with
  ``align`` only when ``p - a`` is a multiple of the grown step ``grow dh`` (sub-steps that stay
  on the grid of the halvings of the base step, to 1e-9).

``h`` is the step before the clipping at ``b``: the cut, growth and limit rules see ``h``, the
solve sees ``trial``.  The routine knows nothing of the problem: ``attempt`` sets the load or
time and solves; the hooks carry what a caller adds (a guess tried once, a fold check, a
relaxation as the last resort, its own error messages).
"""
import math
from dataclasses import dataclass

from beamfem.newton import NewtonFailure


class StepsExhausted(NewtonFailure):
    """No step cut is left and no last resort was given (a ``NewtonFailure``: an enclosing
    continuation may cut its own step)."""


@dataclass(frozen=True)
class Trial:
    """One trial step: from ``start`` to ``value`` by the increment ``step`` (``value - start``
    up to round-off), after ``cuts`` failures of this advance."""
    start: float
    value: float
    step: float
    cuts: int


@dataclass(frozen=True)
class Steps:
    """The step policy of ``advance`` (module docstring): first step, cut factor and limits,
    growth factor, its delay and cap, the trial rule (``snap``)."""
    first: float
    cut: float = 0.5
    max_cuts: int | None = None
    min_step: float | None = None
    grow: float = 2.0
    grow_after: int = 1
    max_step: float = math.inf
    align: bool = False
    snap: float | None = 1.0

    def trial(self, p, h, b, cuts):
        """The trial from ``p`` with step ``h`` towards ``b``."""
        if self.snap is None:
            dh = min(h, b - p)
            return Trial(p, p + dh, dh, cuts)
        value = b if p + self.snap * h >= b else p + h
        return Trial(p, value, value - p, cuts)

    def may_cut(self, h, cuts):
        """Whether a step ``h`` that has just failed, the ``cuts``-th failure, may be cut."""
        return (self.max_cuts is None or cuts <= self.max_cuts) and (self.min_step is None or h > self.min_step)

    def grown(self, h, p, a, trial, in_row):
        """The step after ``in_row`` converged steps in a row, the last one ``trial``; None: as is."""
        if in_row < self.grow_after or not h < self.max_step:
            return None
        if self.align:
            n = (p - a) / (self.grow * trial.step)
            if not abs(n - round(n)) < 1e-9:
                return None
        return min(h * self.grow, self.max_step)


def reraise(trial, err):
    """A ``last_resort`` that raises the last failure itself (no step cut left: the caller's
    ``NewtonFailure``)."""
    raise err


@dataclass
class Reached:
    """The result of ``advance``: the value reached, Newton iterations of the converged attempts
    (and of the hooks' solves), converged steps, failures, the smallest converged increment."""
    value: float
    iterations: int = 0
    steps: int = 0
    cuts: int = 0
    min_step: float = math.inf
    step: float = math.nan  # the step h at the end and the converged steps in a row since the last
    in_row: int = 0  # failure or growth: what a following advance continues with


def advance(attempt, a, b, steps, state, set_state, until=None, on_failure=None, last_resort=None, in_row=0):
    """Advance the parameter from ``a`` to ``b`` under the policy ``steps`` (module docstring);
    returns ``Reached``.  ``in_row``: converged steps in a row already made with ``steps.first``
    (a previous advance's ``Reached.in_row``, to continue its growth count).

    attempt(trial) -> iterations, raising ``NewtonFailure``; state() / set_state(s): a copy of the
    solver's state and its restoration; until: the value from which ``b`` counts as reached
    (default ``b``); on_failure(trial, err) -> None or iterations (``b`` reached); last_resort(trial,
    err) -> iterations (``trial.value`` reached), both may raise.
    """
    until = b if until is None else until
    out = Reached(a)
    p, h = a, steps.first
    while p < until:
        trial = steps.trial(p, h, b, out.cuts)
        saved = state()
        try:
            out.iterations += attempt(trial)
        except NewtonFailure as err:
            set_state(saved)
            out.cuts += 1
            in_row = 0
            if on_failure is not None:
                done = on_failure(trial, err)
                if done is not None:
                    out.value, out.iterations = b, out.iterations + done
                    return out
            if steps.may_cut(h, out.cuts):
                h *= steps.cut
                continue
            if last_resort is None:
                raise StepsExhausted(f"no convergence from {p:.6g} towards {b:.6g} with step {h:.3g} "
                                     f"after {out.cuts - 1} step cuts: {err}") from None
            out.iterations += last_resort(trial, err)
        p = trial.value
        out.steps += 1
        out.min_step = min(out.min_step, trial.step)
        in_row += 1
        grown = steps.grown(h, p, a, trial, in_row)
        if grown is not None:
            h, in_row = grown, 0
    out.value, out.step, out.in_row = p, h, in_row
    return out
