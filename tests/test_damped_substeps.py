"""The damped equilibration's sub-step control (``pipelines.equilibrate._damped_steps``): a failed
implicit Euler sub-step is halved, the sub-step is kept from one grid step to the next and doubled
after ``numerics.equilibrate.restore_after`` converged sub-steps that end on the doubled sub-step's grid."""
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
        self.model, self.h_ok, self.trials, self.reuse = FakeModel(), h_ok, [], []

    def step(self, h, scale, tol, max_iter, tol_inc=1e-9, redo_ordinary=True, reuse_first=False):
        assert not redo_ordinary  # a failed sub-step is halved at once
        assert (tol, tol_inc) == (E["damped_tol"], E["tol_inc"])  # the damped steps' own tolerances
        self.trials.append(h)
        self.reuse.append((round(self.model.t / E["dt"], 9), reuse_first))
        if h > self.h_ok(self.model.t) * (1 + 1e-12):
            raise NewtonFailure(f"sub-step {h:g} too long")
        self.model.t += h
        return 1

    def residual_norms(self):
        return 1.0, 1.0


E = {"dt": 0.01, "tol": 1e-8, "damped_tol": 1e-7, "tol_inc": 1e-6, "max_iter": 25, "step_max_iter": 8, "max_halvings": 6,
     "checkpoint_every": 3, "restore_after": 4}


def run(mech, n, first=0, stats=None, ck=None):
    stats = stats or {k: 0 for k in eq.STATS + eq.DAMPED_CARRY}
    eq._damped_steps(mech, E, Progress(n, "test", False), ck, stats, first, n)
    return stats


class FakeCheckpoint:
    def __init__(self):
        self.calls = []

    def save(self, stats, final=False, resume_point=True):
        self.calls.append((stats["steps"], final, resume_point))


def test_steps_reuse_factors_except_where_a_resume_may_start():
    """Every sub-step of grid step k starts on the last solve's factors, except in the steps a
    resume may start (k a multiple of checkpoint_every, 3 here); the partial is offered for writing
    after every step but marked a resume point only after those."""
    mech, ck = FakeMech(lambda t: 0.01 / 2 if 0.0349 < t < 0.0451 else 1.0), FakeCheckpoint()
    run(mech, 7, ck=ck)
    starts = {}
    for k, reuse in mech.reuse:
        starts.setdefault(int(k), set()).add(reuse)
    assert starts == {k: {k % 3 != 0} for k in range(7)}
    assert len(mech.reuse) > 8  # step 4 (t = 0.04 s) was halved: its trials all count as step 4's
    assert ck.calls == [(k + 1, k + 1 == 7, (k + 1) % 3 == 0) for k in range(7)]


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


def test_restore_after_is_the_run_of_converged_substeps_before_a_doubling(monkeypatch):
    """``numerics.equilibrate.restore_after``: with 1, each converged sub-step that ends on the
    doubled sub-step's grid doubles it.  dt, dt/2 and dt/4 fail at t = 0; dt/8 converges and ends at
    dt/8, off the dt/4 grid, so dt/8 again, which ends at dt/4: then dt/4 to dt/2, dt/2 to dt, and
    dt on.  With 4 the first four converged sub-steps are all dt/8."""
    monkeypatch.setitem(E, "restore_after", 1)
    dt = 0.01
    mech = FakeMech(lambda t: dt / 8 if t < 1e-12 else 1.0)
    run(mech, 2)
    ok = [h for h, c in zip(mech.trials, _converged(mech)) if c]
    assert ok == pytest.approx([dt / 8, dt / 8, dt / 4, dt / 2, dt])
    monkeypatch.setitem(E, "restore_after", 4)
    mech = FakeMech(lambda t: dt / 8 if t < 1e-12 else 1.0)
    run(mech, 2)
    ok4 = [h for h, c in zip(mech.trials, _converged(mech)) if c]
    assert len(ok4) > len(ok) and ok4[:4] == pytest.approx([dt / 8] * 4)


def test_the_first_substep_is_dt_halved_start_halvings_times():
    """``numerics.equilibrate.start_halvings``: the relaxation's first sub-step is dt / 2^k (capped at
    max_halvings), so a state that needs dt / 8 pays no failed attempts at k = 3, where k = 0 pays
    three; a resumed run starts from its carried sub-step instead."""
    dt = 0.01
    for k, failed in ((0, 3), (3, 0), (2, 1)):
        mech = FakeMech(lambda t: dt / 8 if t < 1e-12 else 1.0)
        eq._damped(mech, {**E, "time": 2 * dt, "start_halvings": k, "restore_after": 1}, False)
        assert mech.trials[0] == pytest.approx(dt / 2 ** k)
        assert sum(not c for c in _converged(mech)) == failed
        assert mech.model.t == pytest.approx(2 * dt)
    mech = FakeMech(lambda t: 1.0)
    eq._damped(mech, {**E, "time": dt, "start_halvings": 99}, False)
    assert mech.trials[0] == pytest.approx(dt / 2 ** E["max_halvings"])
