"""Connected components of the filament-crosslink graph (scipy.sparse.csgraph)."""
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def filament_components(n_filaments, pairs):
    """Component label of every filament: the smallest filament index of its component.

    ``pairs`` (m, 2): the two filaments of every crosslink.  Returns an int array (n_filaments,)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_filaments, n_filaments))
    _, labels = connected_components(graph, directed=False)
    smallest = np.full(labels.max() + 1 if n_filaments else 0, n_filaments, dtype=np.int64)
    np.minimum.at(smallest, labels, np.arange(n_filaments))
    return smallest[labels]
