"""pipelines.network.components against a breadth-first search written out here (the oracle)."""
import numpy as np
import pytest

from pipelines.network.components import filament_components


def _bfs_labels(n, pairs):
    adj = [[] for _ in range(n)]
    for a, b in pairs:
        adj[a].append(b)
        adj[b].append(a)
    label = [-1] * n
    for s in range(n):  # s is the smallest index of its component when first reached
        if label[s] < 0:
            label[s], todo = s, [s]
            while todo:
                for j in adj[todo.pop()]:
                    if label[j] < 0:
                        label[j] = s
                        todo.append(j)
    return np.array(label)


@pytest.mark.parametrize("seed", range(6))
def test_labels_equal_a_breadth_first_search(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    pairs = rng.integers(0, n, size=(int(rng.integers(0, 2 * n)), 2))
    assert np.array_equal(filament_components(n, pairs), _bfs_labels(n, pairs))


def test_no_crosslinks_and_no_filaments():
    assert np.array_equal(filament_components(4, np.zeros((0, 2), int)), np.arange(4))
    assert filament_components(0, np.zeros((0, 2), int)).shape == (0,)
