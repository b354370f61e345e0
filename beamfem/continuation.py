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
  (either limit None: none), again while the cut step's trial value is the failed one (the snap
  rule: the same solve would fail again); when neither allows it, ``last_resort(trial, err)`` returns the
  iterations of another way to ``trial.value`` (the state then there, counted as a converged
  step) or raises, and without one ``StepsExhausted`` is raised;
* after a converged step ``p <- p'``; ``done()``, if given, may end the advance there (it returns
  the iterations of a last solve of its own, or None to go on); after a cut the step is held for
  ``hold`` converged steps; then, after ``grow_after`` converged steps in a row (since the last
  failure or growth) a step other than ``max_step`` grows, ``h <- min(grow h, max_step)`` (a first
  step above ``max_step`` comes down to it); with
  ``align`` only when ``p - a`` is a multiple of the grown step ``grow dh`` (sub-steps that stay
  on the grid of the halvings of the base step, to 1e-9);
* a cut needs, besides ``max_cuts`` and ``min_step``, at most ``max_cuts_in_row`` failures in a
  row; the advance returns after ``max_steps`` converged steps even short of ``until`` (the caller
  reads ``Reached.value``).

An open-ended advance (``b = inf``, ``snap = None``: a pseudo-time that runs until ``done`` says
so) is resumable: ``on_point(reached)`` receives, after every attempt that does not end the
advance, a ``Reached`` holding the step control's whole state, and ``advance(..., start=reached)``
continues from it with the same attempts.

``h`` is the step before the clipping at ``b``: the cut, growth and limit rules see ``h``, the
solve sees ``trial``.  The routine knows nothing of the problem: ``attempt`` sets the load or
time and solves; the hooks carry what a caller adds (a guess tried once, a fold check, a
relaxation as the last resort, its own error messages).
"""
import math
from dataclasses import dataclass, replace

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
    growth factor, its delay and cap, the trial rule (``snap``), the hold after a cut and the
    limit of converged steps."""
    first: float
    cut: float = 0.5
    max_cuts: int | None = None
    min_step: float | None = None
    grow: float = 2.0
    grow_after: int = 1
    max_step: float = math.inf
    align: bool = False
    snap: float | None = 1.0
    max_cuts_in_row: int | None = None
    hold: int = 0
    max_steps: int | None = None

    def trial(self, p, h, b, cuts):
        """The trial from ``p`` with step ``h`` towards ``b``."""
        if self.snap is None:
            dh = min(h, b - p)
            return Trial(p, p + dh, dh, cuts)
        value = b if p + self.snap * h >= b else p + h
        return Trial(p, value, value - p, cuts)

    def may_cut(self, h, cuts, fails=1):
        """Whether a step ``h`` that has just failed, the ``cuts``-th failure and the ``fails``-th
        in a row, may be cut."""
        return ((self.max_cuts is None or cuts <= self.max_cuts) and (self.min_step is None or h > self.min_step)
                and (self.max_cuts_in_row is None or fails <= self.max_cuts_in_row))

    def grown(self, h, p, a, trial, in_row):
        """The step after ``in_row`` converged steps in a row, the last one ``trial``; None: as is."""
        if in_row < self.grow_after or h == self.max_step:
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
    (and of the hooks' solves), converged steps, failures, the smallest converged increment; and
    the step control's state there (``advance``'s ``start``): the step h, the converged steps in a
    row since the last failure or growth, the failures in a row, the converged steps still held."""
    value: float
    iterations: int = 0
    steps: int = 0
    cuts: int = 0
    min_step: float = math.inf
    step: float = math.nan
    in_row: int = 0
    fails: int = 0
    hold: int = 0


def _cut(steps, p, h, b, failed, out):
    """The step after ``failed`` (from ``p`` with step ``h``), cut as often as needed for another
    trial value (the snap rule can map a cut step onto the trial that has just failed, which would
    fail again: the solve depends on its start and its value alone); None: no cut left."""
    while steps.may_cut(h, out.cuts, out.fails):
        h *= steps.cut
        if steps.trial(p, h, b, out.cuts).value != failed.value:
            return h
    return None


def advance(attempt, a, b, steps, state, set_state, until=None, on_failure=None, last_resort=None, in_row=0,
            done=None, start=None, on_point=None):
    """Advance the parameter from ``a`` to ``b`` under the policy ``steps`` (module docstring);
    returns ``Reached``.  ``in_row``: converged steps in a row already made with ``steps.first``
    (a previous advance's ``Reached.in_row``, to continue its growth count).

    attempt(trial) -> iterations, raising ``NewtonFailure``; state() / set_state(s): a copy of the
    solver's state and its restoration; until: the value from which ``b`` counts as reached
    (default ``b``); on_failure(trial, err) -> None or iterations (``b`` reached); last_resort(trial,
    err) -> iterations (``trial.value`` reached), both may raise; done(trial, reached) -> None or
    iterations (the advance ends at ``trial.value``); start: a ``Reached`` that ``on_point``
    received, to continue from (``a`` and ``in_row`` are then its own).
    """
    until = b if until is None else until
    out = Reached(a, step=steps.first, in_row=in_row) if start is None else replace(start)
    while out.value < until and (steps.max_steps is None or out.steps < steps.max_steps):
        p, h = out.value, out.step
        trial = steps.trial(p, h, b, out.cuts)
        saved = state()
        try:
            out.iterations += attempt(trial)
        except NewtonFailure as err:
            set_state(saved)
            out.cuts += 1
            out.fails += 1
            out.in_row = 0
            if on_failure is not None:
                finished = on_failure(trial, err)
                if finished is not None:
                    out.value, out.iterations = b, out.iterations + finished
                    return out
            cut = _cut(steps, p, h, b, trial, out)
            if cut is not None:
                out.step, out.hold = cut, steps.hold
                if on_point is not None:
                    on_point(replace(out))
                continue
            if last_resort is None:
                raise StepsExhausted(f"no convergence from {p:.6g} towards {b:.6g} with step {h:.3g} "
                                     f"after {out.cuts - 1} step cuts: {err}") from None
            out.iterations += last_resort(trial, err)
        out.value, out.fails = trial.value, 0
        out.steps += 1
        out.min_step = min(out.min_step, trial.step)
        if done is not None:
            finished = done(trial, out)
            if finished is not None:
                out.iterations += finished
                return out
        out.in_row += 1
        if out.hold > 0:
            out.hold -= 1
        else:
            grown = steps.grown(h, out.value, a, trial, out.in_row)
            if grown is not None:
                out.step, out.in_row = grown, 0
        if on_point is not None:
            on_point(replace(out))
    return out
