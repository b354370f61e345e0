"""A result that fails its finish check is never written as finished (pipelines/finish_checks.py).

Violations are injected into one pull level (a wrong reaction, a wrong residual, a stored energy
above the work of the load, a non-finite value), into the equilibration's final residual and into
the assembled state; each must stop the stage with a one-line message naming the check and its
values, leave no finished file, and keep a pull's earlier levels in its partial checkpoint.  A
normal pull of the small network passes every check.
"""
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from pipelines import assemble as assemble_stage
from pipelines import checkpoint, finish_checks, pull_record
from pipelines.equilibrate import equilibrate, load_network
from pipelines.mechanics import Mechanics
from pipelines.pull import output_name, pull
from pipelines.pull_setup import PullSetup
from tests.test_pull import run  # noqa: F401  (the fixture: the small equilibrated network)

LEVELS = [0.5, 5.0, 50.0]


@pytest.fixture
def fresh(run, tmp_path):
    """A copy of the equilibrated run directory (no pull files)."""
    for name in ("assembled.h5", "equilibrated.h5"):
        (tmp_path / name).write_bytes((run / name).read_bytes())
    return tmp_path


def _pull(d, direction="+n1"):
    return pull(d, direction, {"pull": {"levels": LEVELS}}, progress=False)


def _refused(d, match, direction="+n1"):
    """The pull raises FinishCheckError naming ``match``; no finished file, level 1 kept."""
    with pytest.raises(finish_checks.FinishCheckError, match=match) as err:
        _pull(d, direction)
    out = d / output_name(direction)
    assert not out.exists()
    attrs, g = checkpoint.read(pull_record.partial_path(out), pull_record.STAGE)
    assert int(attrs["levels_done"]) == 1 and list(g["levels"]["force_pN"]) == [LEVELS[0]]
    assert "level 2 (5 pN)" in str(err.value) and "kept in pull_+n1.partial.h5" in str(err.value)
    return str(err.value)


def _at_level_2(orig, tamper):
    """``PullChecks.__call__`` seeing the rows with ``tamper(rows)`` applied once level 2 is recorded."""
    def call(self, rows):
        if len(rows["force_pN"]) == 2:
            tamper(rows)
        return orig(self, rows)
    return call


def test_normal_pull_passes(fresh):
    (path,) = _pull(fresh)
    attrs, g = checkpoint.read(path, "pull")
    lv = g["levels"]
    F, v = lv["force_pN"], attrs["force_direction"]
    balance = np.linalg.norm(lv["reaction_sum"] + F[:, None] * v, axis=1)
    n_free = finish_checks.PullChecks(*_setup_mech(fresh)).n_free
    assert np.all(balance <= np.sqrt(n_free) * lv["residual_norm"])
    assert np.all(lv["residual_norm"] <= finish_checks.STALL_FACTOR * attrs["tol_res"] * F)
    assert not pull_record.partial_path(path).exists()


def _setup_mech(d):
    setup = PullSetup(load_network(d / "equilibrated.h5", "equilibrate")[0])
    return setup, setup.mechanics(), np.array([1.0, 0.0, 0.0])


def test_force_balance_violation(fresh, monkeypatch):
    """A reaction off by 1e-6 pN at one pinned node (the Newton solves untouched) from level 2 on."""
    setup = PullSetup(load_network(fresh / "equilibrated.h5", "equilibrate")[0])
    dof = int(setup.pinned_r[0])
    orig = Mechanics.static_residual

    def wrong(self):
        R = orig(self)
        if np.linalg.norm(self.external) > 1.0:  # levels above 0.5 pN
            R[dof] += 1e-6
        return R
    monkeypatch.setattr(Mechanics, "static_residual", wrong)
    msg = _refused(fresh, "finish check 'force balance' failed")
    # the injected 1e-6 pN on top of the converged state's own imbalance, which is within the tolerance
    got = re.search(r"\|sum of reactions \+ F v\| = ([0-9.e+-]+) pN > tolerance ([0-9.e+-]+) pN", msg)
    assert got, msg
    assert abs(float(got.group(1)) - 1e-6) <= float(got.group(2))


def test_residual_violation(fresh, monkeypatch):
    from pipelines.schema import NumericsPull
    widest = finish_checks.STALL_FACTOR * NumericsPull().tol_res * 5.0  # level 2: 5 pN

    def tamper(rows):
        rows["residual_norm"][-1] = 2.0 * widest
    monkeypatch.setattr(finish_checks.PullChecks, "__call__", _at_level_2(finish_checks.PullChecks.__call__, tamper))
    msg = _refused(fresh, "finish check 'residual' failed")
    assert f"static residual {2 * widest:.3e} pN > 10000 tol_res F = {widest:.3e} pN" in msg


def test_work_energy_violation(fresh, monkeypatch):
    def tamper(rows):
        rows["elastic_energy"][-1] += 1.0  # aJ: far above the work of 5 pN over the displacement
    monkeypatch.setattr(finish_checks.PullChecks, "__call__", _at_level_2(finish_checks.PullChecks.__call__, tamper))
    msg = _refused(fresh, "finish check 'work-energy' failed")
    assert "exceeds the work of the load" in msg


def test_non_finite_level(fresh, monkeypatch):
    def tamper(rows):
        rows["load_point_displacement"][-1] = np.array([np.nan, 0.0, 0.0])
    monkeypatch.setattr(finish_checks.PullChecks, "__call__", _at_level_2(finish_checks.PullChecks.__call__, tamper))
    _refused(fresh, "finish check 'finite values' failed: .*'load_point_displacement'")


def test_cli_exit_code_and_one_line(fresh, monkeypatch):
    def tamper(rows):
        rows["elastic_energy"][-1] += 1.0
    monkeypatch.setattr(finish_checks.PullChecks, "__call__", _at_level_2(finish_checks.PullChecks.__call__, tamper))
    res = CliRunner().invoke(app, ["pull", str(fresh), "-d", "+n1", "-q", "-c", str(_levels_yaml(fresh))])
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "work-energy" in lines[0], res.output
    assert not (fresh / "pull_+n1.h5").exists()


def _levels_yaml(d):
    p = d / "levels.yaml"
    p.write_text(f"pull: {{levels: {LEVELS}}}\n")
    return p


def test_equilibrium_residual_violation(fresh, monkeypatch):
    (fresh / "equilibrated.h5").unlink()
    monkeypatch.setattr(Mechanics, "residual_norms", lambda self: (3.0e-4, 1.0e-4))
    with pytest.raises(finish_checks.FinishCheckError,
                       match=r"finish check 'equilibrium' failed: static residual 3.000e-04 > 10000 tol = 1.000e-04 "
                             r"\(numerics.equilibrate.tol = 1e-08"):
        equilibrate(fresh, progress=False)
    assert not (fresh / "equilibrated.h5").exists()


def test_non_finite_assembled_state(tmp_path, monkeypatch):
    """A NaN quaternion after the last assembly step: assembled.h5 is not written."""
    orig = assemble_stage.kinetics_step

    def corrupting(net, params, dt, rng, temperature_on=True):
        changed = orig(net, params, dt, rng, temperature_on)
        if net.step == 1:  # the last of the two steps (net.step counts after this call)
            net.model.node_q[3] = np.nan
        return changed
    monkeypatch.setattr(assemble_stage, "kinetics_step", corrupting)
    cfg = {"seed": 1, "box": [3.0] * 3, "filaments": {"count": 4, "length": 2.0, "elements": 2},
           "linkers": {"count": 10}, "assemble": {"time": 0.02, "dt": 0.01, "checkpoint_every": 100}}
    with pytest.raises(finish_checks.FinishCheckError,
                       match=r"finish check 'finite state' failed: 1 node_quaternion value\(s\) not finite \(first at row 3\)"):
        assemble_stage.assemble(cfg, tmp_path / "r", progress=False)
    assert not (tmp_path / "r" / "assembled.h5").exists()
