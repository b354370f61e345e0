"""The damped equilibration's sub-step control (``pipelines.equilibrate._damped_steps``): a failed
implicit Euler sub-step is halved, the sub-step is kept from one grid step to the next and doubled
after ``DAMPED_RESTORE_AFTER`` converged sub-steps that end on the doubled sub-step's grid."""
import numpy as np
import pytest

from beamfem.newton import NewtonFailure
from pipelines import equilibrate as eq
from pipelines.assemble import Progress


class FakeModel:
    def __init__(self):
        self.t = 0.0

    def state(self):
        return self.t

    def set_state(self, t):
        self.t = t


class FakeMech:
    """Sub-steps longer than ``h_ok(t)`` fail; the 'state' is the time reached."""

    def __init__(self, h_ok):
        self.model, self.h_ok, self.trials = FakeModel(), h_ok, []

    def step(self, h, scale, tol, max_iter, tol_inc=1e-9, redo_ordinary=True):
        assert not redo_ordinary  # a failed sub-step is halved at once
        assert (tol, tol_inc) == (E["damped_tol"], E["tol_inc"])  # the damped steps' own tolerances
        self.trials.append(h)
        if h > self.h_ok(self.model.t) * (1 + 1e-12):
            raise NewtonFailure(f"sub-step {h:g} too long")
        self.model.t += h
        return 1

    def residual_norms(self):
        return 1.0, 1.0


E = {"dt": 0.01, "tol": 1e-8, "damped_tol": 1e-7, "tol_inc": 1e-6, "max_iter": 25, "step_max_iter": 8, "max_halvings": 6}


def run(mech, n, first=0, stats=None):
    stats = stats or {k: 0 for k in eq.STATS + eq.DAMPED_CARRY}
    eq._damped_steps(mech, E, Progress(n, "test", False), None, stats, first, n)
    return stats


def test_substep_is_kept_across_grid_steps_and_restored():
    mech = FakeMech(lambda t: 0.01 / 4 if t < 0.0149 else 1.0)
    stats = run(mech, 3)
    dt = 0.01
    # step 1: dt and dt/2 fail, four quarters converge; the fourth ends at dt, on the dt/2 grid:
    # the sub-step doubles to dt/2 (it fails until t = 0.015, then converges)
    assert mech.trials[:6] == pytest.approx([dt, dt / 2, dt / 4, dt / 4, dt / 4, dt / 4])
    # step 2 starts at the carried dt/2 (no retry at dt): it fails at t = 0.01 and halves
    assert mech.trials[6] == pytest.approx(dt / 2)
    assert mech.trials[7:9] == pytest.approx([dt / 4, dt / 4])
    assert mech.model.t == pytest.approx(3 * dt)
    assert stats["steps"] == 3 and stats["pseudo_time"] == pytest.approx(3 * dt)
    assert stats["halvings"] == sum(1 for h in mech.trials if h > 0) - stats["iterations"]
    # every grid point is reached exactly (sub-steps land on it)
    reached = np.cumsum([h for h, ok in zip(mech.trials, _converged(mech)) if ok])
    for t in (dt, 2 * dt, 3 * dt):
        assert np.min(np.abs(reached - t)) < 1e-15


def _converged(mech):
    """Replay: which trials converged (the time before each trial, from the successes)."""
    t, out = 0.0, []
    for h in mech.trials:
        ok = h <= mech.h_ok(t) * (1 + 1e-12)
        out.append(ok)
        t += h if ok else 0.0
    return out


def test_resume_continues_with_the_carried_substep():
    """Two grid steps, then the last one from the stats of the first two: the same trials as three
    in one go (the sub-step level and the run of converged sub-steps are in the stats)."""
    h_ok = lambda t: 0.01 / 8  # noqa: E731
    whole = FakeMech(h_ok)
    run(whole, 3)
    part = FakeMech(h_ok)
    stats = run(part, 2)
    n_first = len(part.trials)
    run(part, 3, first=2, stats=dict(stats))
    assert part.trials == whole.trials and n_first < len(whole.trials)


def test_too_many_halvings_names_the_step_and_time():
    mech = FakeMech(lambda t: 0.01 / 2 ** 10)
    with pytest.raises(NewtonFailure, match=r"damped step 1 at t = 0 s: no convergence with sub-step 0.000156 s"):
        run(mech, 1)
