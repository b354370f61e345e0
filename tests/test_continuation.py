"""``beamfem.continuation.advance`` on a fake problem whose solve fails above a step size: the
trial sequence, the state restored after a failure, the cut and growth rules, the hooks, the
error when the cuts run out."""
import pytest
from beamfem.continuation import Steps, StepsExhausted, Trial, advance, reraise
from beamfem.newton import NewtonFailure


class Fake:
    """A 'solver' whose state is the parameter value reached; a trial step longer than
    ``max_step`` fails after it has moved the state (as Newton iterates do)."""

    def __init__(self, max_step):
        self.max_step, self.value, self.trials = max_step, 0.0, []

    def attempt(self, trial):
        self.trials.append((trial.start, trial.value, trial.cuts))
        assert self.value == trial.start  # every trial starts from the last converged state
        self.value = float("nan")  # a failed solve leaves garbage behind
        if trial.step > self.max_step:
            raise NewtonFailure(f"step {trial.step} too long")
        self.value = trial.value
        return 2

    def state(self):
        return self.value

    def set_state(self, v):
        self.value = v


def run(fake, steps, a=0.0, b=1.0, **hooks):
    return advance(fake.attempt, a, b, steps, fake.state, fake.set_state, **hooks)


def test_halving_on_failure_and_doubling_back_after_each_success():
    fake = Fake(0.3)
    r = run(fake, Steps(1.0, max_step=1.0))
    assert [t[:2] for t in fake.trials] == [(0, 1), (0, 0.5), (0, 0.25), (0.25, 0.75), (0.25, 0.5),
                                            (0.5, 1.0), (0.5, 0.75), (0.75, 1.0)]
    assert [t[2] for t in fake.trials] == [0, 1, 2, 2, 3, 3, 4, 4]  # failures before each trial
    assert (r.value, r.steps, r.cuts, r.iterations, r.min_step) == (1.0, 4, 4, 8, 0.25)
    assert fake.value == 1.0


def test_growth_is_capped_at_max_step():
    fake = Fake(1.0)
    run(fake, Steps(0.125, max_step=0.25))
    assert [t[1] for t in fake.trials] == [0.125, 0.375, 0.625, 0.875, 1.0]


def test_no_growth_with_factor_one():
    fake = Fake(0.3)
    r = run(fake, Steps(1.0, grow=1.0, snap=None))
    assert [t[1] for t in fake.trials] == [1.0, 0.5, 0.25, 0.5, 0.75, 1.0]
    assert (r.steps, r.cuts) == (4, 2)


def test_snap_takes_a_last_step_of_up_to_snap_steps_whole():
    trials = {}
    for snap in (1.0, 1.5):
        fake = Fake(1.0)
        run(fake, Steps(0.3125, grow=1.0, snap=snap))
        trials[snap] = [t[1] for t in fake.trials]
    assert trials[1.0] == [0.3125, 0.625, 0.9375, 1.0]
    assert trials[1.5] == [0.3125, 0.625, 1.0]


def test_increment_rule_gives_the_solve_the_exact_increment():
    seen = []
    advance(lambda t: seen.append(t) or 1, 0.0, 0.3, Steps(0.2, grow=1.0, snap=None), lambda: None,
            lambda s: None)
    assert [(t.start, t.step) for t in seen] == [(0.0, 0.2), (0.2, 0.3 - 0.2)]
    assert seen[1].value == 0.2 + (0.3 - 0.2)  # p + dh, not b: the step is exact, the end up to round-off


def test_max_cuts_then_the_last_resort_or_the_error():
    calls = []

    def last_resort(trial, err):  # another way to trial.value (a relaxation)
        calls.append((trial, str(err)))
        fake.value = trial.value
        return 7

    fake = Fake(0.3)
    r = run(fake, Steps(1.0, max_cuts=1, max_step=1.0), last_resort=last_resort)
    # 1.0 fails (cut 1 allowed), 0.5 fails (cut 2 > max_cuts): the last resort reaches 0.5; the
    # step is not cut but grows, 0.5 -> 1.0 fails (no cut left): the last resort again
    assert calls == [(Trial(0.0, 0.5, 0.5, 1), "step 0.5 too long"), (Trial(0.5, 1.0, 0.5, 2), "step 0.5 too long")]
    assert fake.trials == [(0.0, 1.0, 0), (0.0, 0.5, 1), (0.5, 1.0, 2)]
    assert (fake.value, r.value, r.iterations, r.steps, r.cuts) == (1.0, 1.0, 14, 2, 3)
    with pytest.raises(StepsExhausted, match=r"from 0 towards 1 with step 0.5 after 1 step cuts: step 0.5 too long"):
        run(Fake(0.3), Steps(1.0, max_cuts=1))
    with pytest.raises(NewtonFailure, match="^step 0.5 too long$"):
        run(Fake(0.3), Steps(1.0, max_cuts=1), last_resort=reraise)


def test_min_step_limits_the_cuts_by_size():
    fake = Fake(0.2)
    with pytest.raises(StepsExhausted):
        run(fake, Steps(1.0, min_step=0.25))
    assert [t[1] for t in fake.trials] == [1.0, 0.5, 0.25]  # 0.25 = min_step: not cut again
    assert fake.value == 0.0  # restored after the last failure
    fake = Fake(0.2)
    run(fake, Steps(1.0, min_step=0.2))
    assert [t[1] for t in fake.trials][:4] == [1.0, 0.5, 0.25, 0.125]


def test_on_failure_may_finish_the_advance_or_raise():
    fake = Fake(0.3)

    def shortcut(trial, err):
        fake.value = 1.0  # another way to b (a guess)
        return 5

    r = run(fake, Steps(1.0), on_failure=shortcut)
    assert (r.value, r.iterations, r.cuts, len(fake.trials)) == (1.0, 5, 1, 1)

    def stop(trial, err):
        if trial.cuts + 1 >= 2:
            raise RuntimeError(f"stopped at {trial.value}")

    with pytest.raises(RuntimeError, match="stopped at 0.5"):
        run(Fake(0.3), Steps(1.0), on_failure=stop)


def test_aligned_growth_after_successes_in_a_row():
    s = Steps(1.0, grow_after=2, max_step=1.0, align=True, snap=None)
    t = Trial(0.5, 0.75, 0.25, 0)
    assert s.grown(0.25, 0.75, 0.0, t, 2) is None  # 0.75 is no multiple of 0.5
    assert s.grown(0.25, 0.5, 0.0, Trial(0.25, 0.5, 0.25, 0), 1) is None  # one success only
    assert s.grown(0.25, 0.5, 0.0, Trial(0.25, 0.5, 0.25, 0), 2) == 0.5
    assert s.grown(1.0, 1.0, 0.0, Trial(0.0, 1.0, 1.0, 0), 5) is None  # at max_step
    # a run: 1.0 and 0.5 fail, 0.25 twice, grows to 0.5 at t = 0.5, which reaches 1.0
    fake = Fake(0.5)
    fake.max_step = 0.3
    seen = []

    def attempt(trial):
        seen.append(trial.value)
        if trial.step > fake.max_step:
            raise NewtonFailure("long")
        fake.max_step = 0.6 if len(seen) >= 4 else 0.3
        return 1
    r = advance(attempt, 0.0, 1.0, s, lambda: None, lambda v: None)
    assert seen == [1.0, 0.5, 0.25, 0.5, 1.0] and r.steps == 3 and r.min_step == 0.25


def test_until_ends_short_of_b():
    fake = Fake(1.0)
    r = run(fake, Steps(0.25, grow=1.0), until=0.7)
    assert r.value == 0.75 and [t[1] for t in fake.trials] == [0.25, 0.5, 0.75]


def test_a_failure_restarts_the_count_of_successes_before_growth():
    outcomes, seen = iter([True, False] + [True] * 10), []

    def attempt(trial):
        seen.append(trial.value)
        if not next(outcomes):
            raise NewtonFailure("scripted")
        return 1
    advance(attempt, 0.0, 1.0, Steps(0.25, grow_after=2, max_step=1.0), lambda: None, lambda v: None)
    # 0.25 converges, 0.5 fails (h 0.125), 0.375 is the first success since: no growth yet
    assert seen == [0.25, 0.5, 0.375, 0.5, 0.75, 1.0]


def test_a_second_advance_continues_the_first_ones_step_and_growth_count():
    """Two advances over [0, 1] and [1, 2] with the first one's ``step`` and ``in_row`` passed on
    make the same trials as one advance over [0, 2] (the damped equilibration's grid steps)."""
    policy = dict(grow_after=5, max_step=1.0, align=True, snap=None)
    whole = Fake(0.3)
    run(whole, Steps(1.0, **policy), b=2.0)
    split = Fake(0.3)
    first = run(split, Steps(1.0, **policy), b=1.0)
    assert (first.step, first.in_row) == (0.25, 4)  # one converged step short of the next growth
    second = run(split, Steps(first.step, **policy), a=1.0, b=2.0, in_row=first.in_row)
    assert [t[:2] for t in split.trials] == [t[:2] for t in whole.trials] and second.value == 2.0


class Pseudo(Fake):
    """An open-ended advance (a pseudo-time): ``done`` ends it once ``value`` passes ``end``."""

    def __init__(self, max_step, end):
        super().__init__(max_step)
        self.end = end

    def done(self, trial, reached):
        return 5 if self.value >= self.end else None


def open_ended(fake, steps, **hooks):
    return advance(fake.attempt, 0.0, float("inf"), steps, fake.state, fake.set_state, done=fake.done, **hooks)


def test_hold_after_a_cut_delays_growth():
    fake = Pseudo(1.0, 20.0)
    r = open_ended(fake, Steps(2.0, grow=4.0, hold=2, snap=None))
    # 2 fails; 1 is held for 2 converged steps, then grows to 4 after the third, which fails: 2
    # fails too, and 1 is held again
    assert [t[1] - t[0] for t in fake.trials][:10] == [2.0, 1.0, 1.0, 1.0, 4.0, 2.0, 1.0, 1.0, 1.0, 4.0]
    assert r.iterations == 2 * r.steps + 5  # the done hook's iterations count
    assert fake.value >= 20.0 and r.value == fake.value


def test_failures_in_a_row_limit_the_cuts():
    fake = Fake(0.1)
    seen = []
    with pytest.raises(NewtonFailure, match="in a row"):
        run(fake, Steps(1.0, max_cuts_in_row=2),
            last_resort=lambda t, e: seen.append(t.step) or (_ for _ in ()).throw(NewtonFailure("in a row")))
    assert seen == [0.25]  # 1 and 0.5 failed and were cut, the third failure in a row is the last


def test_max_steps_returns_short_of_the_end():
    fake = Pseudo(1.0, 100.0)
    r = open_ended(fake, Steps(1.0, grow=1.0, snap=None, max_steps=3))
    assert (r.value, r.steps) == (3.0, 3)


def test_a_first_step_above_the_cap_comes_down_to_it():
    fake = Fake(10.0)
    run(fake, Steps(0.5, max_step=0.25), b=1.0)
    assert [t[1] for t in fake.trials] == [0.5, 0.75, 1.0]


def test_resume_from_any_point_repeats_the_same_trials():
    """``on_point`` gives the whole step-control state: continuing from any of them gives the
    trials and the result of the uninterrupted advance (the solver state restored with it)."""
    policy = Steps(0.5, grow=3.0, hold=2, max_step=6.0, snap=None, max_cuts_in_row=4)
    fake = Pseudo(2.0, 30.0)
    points = []
    whole = open_ended(fake, policy, on_point=lambda r: points.append((r, fake.value)))
    assert len(points) > 8 and any(p.hold for p, _ in points) and any(p.fails for p, _ in points)
    for k, (point, value) in enumerate(points):
        again = Pseudo(2.0, 30.0)
        again.value = value
        r = open_ended(again, policy, start=point)
        assert again.trials == fake.trials[-len(again.trials):], k
        assert r == whole, k


def test_a_cut_onto_the_failed_trial_is_cut_again():
    """With snap 1.5, from 0 to 1 a step of 2 tries 1 and fails; the cut step 1 would try 1 again
    (0 + 1.5 >= 1), the same solve, which would fail the same way: it is skipped and the step cut
    once more, to 0.5."""
    fake = Fake(0.4)
    run(fake, Steps(2.0, max_step=2.0, snap=1.5))
    values = [(t[0], t[1]) for t in fake.trials]
    assert values[:3] == [(0.0, 1.0), (0.0, 0.5), (0.0, 0.25)]
    assert len(values) == len(set(values))  # no trial repeated


class Fold(Fake):
    """A 'solver' with no solution beyond ``limit`` (a limit point), whatever the step."""

    def __init__(self, limit):
        super().__init__(float("inf"))
        self.limit = limit

    def attempt(self, trial):
        if trial.value > self.limit:
            self.trials.append((trial.start, trial.value, trial.cuts))
            self.value = float("nan")
            raise NewtonFailure("past the limit point")
        return super().attempt(trial)


def test_no_cut_off_the_failed_trial_goes_to_the_last_resort():
    """The pull's case: after a converged half step the step grows back to the whole and fails
    past a limit point; its cut, the minimum step, snaps onto the same trial: no trial is left,
    so the last resort comes at once instead of the same solve again."""
    seen = []
    fake = Fold(0.7)

    def last_resort(trial, err):
        seen.append(trial.value)
        fake.value = trial.value
        return 7
    r = run(fake, Steps(0.5, min_step=0.5, max_step=1.0, snap=1.5), last_resort=last_resort)
    assert [t[1] for t in fake.trials] == [0.5, 1.0] and seen == [1.0] and r.iterations == 2 + 7
