"""The pulls of one ``pull()`` call share one linear solver (``mechanics.static_solver``): its
analysis is made once per sparsity pattern, and every pull gives the same file content as when it
runs alone (each factorization starts again from the first backend of the chain, so nothing of an
earlier pull's matrices reaches a later one)."""
import shutil

import numpy as np
import pytest

from beamfem.linsolve import PardisoSolver, available_backends
from pipelines import checkpoint
from pipelines.mechanics import static_solver
from pipelines.pull import pull
from tests.test_pull import run  # noqa: F401  (module fixture: the equilibrated test network)

LEVELS = {"pull": {"levels": [0.5, 5.0]}}


def test_shared_solver_gives_the_files_of_separate_pulls(run, tmp_path, monkeypatch):  # noqa: F811
    together, alone = tmp_path / "together", tmp_path / "alone"
    for d in (together, alone):
        d.mkdir()
        shutil.copy(run / "equilibrated.h5", d / "equilibrated.h5")
    if "pardiso" not in available_backends():
        pytest.skip("PARDISO is not installed here")
    analyses = []
    order = PardisoSolver._order
    monkeypatch.setattr(PardisoSolver, "_order", lambda self, A: (analyses.append(A.shape), order(self, A))[1])
    solver = static_solver()
    pull(together, ["+t", "-n1"], LEVELS, progress=False, solver=solver)
    shared = len(analyses)
    pull(alone, ["-n1"], LEVELS, progress=False)
    single = len(analyses) - shared
    _, g1 = checkpoint.read(together / "pull_-n1.h5", "pull")
    _, g2 = checkpoint.read(alone / "pull_-n1.h5", "pull")
    for name, a in g2["levels"].items():
        if name != "wall_time_s":
            np.testing.assert_array_equal(g1["levels"][name], a, err_msg=name)
    # two pulls on one solver: the analyses of one (the same pattern)
    assert single >= 1 and shared == single
