"""Small geometrically crosslinked networks for tests and example figures (seconds, not minutes).

Linker kinetics in a tiny box bind too few crosslinks in a short assembly for the network to carry
100 pN, so this builder skips them: random straight filaments are bent thermally for a few Brownian
steps, then every spot is linked (once) to the nearest spot of another filament closer than
``cutoff`` (minimum image), born stress-free.  The result is written as ``RUN/assembled.h5`` in a
campaign directory; ``pipelines.campaign.campaign`` then equilibrates and pulls it as usual.
"""
from pathlib import Path

import numpy as np

from pipelines.assemble import brownian_problem, stage_rng
from pipelines.network.state import Network
from pipelines.scene import parse_scene


def crosslinked_network(cfg, realization=0, cutoff=0.4, bd_steps=5):
    scene = parse_scene(cfg)
    seed = scene.seed
    net = Network.initial(scene, stage_rng(seed, realization, "init"))
    bp = brownian_problem(net)
    for k in range(bd_steps):
        bp.advance(0.01, bp.noise.draw(stage_rng(seed, realization, "assemble", k)))
    pos, _ = net.spot_states()
    sp = net.spots
    used = np.zeros(sp.n, bool)
    for a in range(sp.n):
        if used[a]:
            continue
        d = pos - pos[a]
        shift = -np.round(d / scene.box)
        dist = np.linalg.norm(d + shift * scene.box, axis=1)
        ok = (sp.filament != sp.filament[a]) & ~used & (dist < cutoff) & (dist > 0.05)
        if ok.any():
            b = int(np.nonzero(ok)[0][np.argmin(dist[ok])])
            net.crosslinks.add((int(sp.element[a]), float(sp.xi[a])), (int(sp.element[b]), float(sp.xi[b])),
                               shift[b] * scene.box)
            used[a] = used[b] = True
    net.time = bd_steps * 0.01
    return net


def synthetic_campaign(cfg, out, realizations=2, cutoff=0.4, jobs=1, progress=False):
    """Write crosslinked ``rNNN/assembled.h5`` then run the real campaign (equilibrate + pulls)."""
    from pipelines.campaign import campaign, run_dir
    from pipelines import checkpoint
    out = Path(out)
    for r in range(realizations):
        d = run_dir(out, r)
        d.mkdir(parents=True, exist_ok=True)
        if not checkpoint.is_complete(d / "assembled.h5", "assemble"):
            net = crosslinked_network(cfg, r, cutoff)
            net.save(d / "assembled.h5", "assemble", {"realization": r})
    return campaign(cfg, out, realizations=realizations, jobs=jobs, progress=progress)


# a 3 um box of 16 filaments of 3 um (3 elements), ~110 crosslinks per network
TINY = {"name": "tiny-synthetic", "seed": 4, "box": [3.0, 3.0, 3.0],
        "filaments": {"count": 16, "length": 3.0, "elements": 3}, "linkers": {"count": 0},
        "assemble": {"time": 0.0}, "pull": {"levels": [0.5, 1, 2, 5, 10, 20, 50, 100]}}

# the elongated scene in miniature: a 5 um central filament of 20 elements along x in a 7 x 3 x 3 um box
# (its ends, at x = 1 and 6 um, lie outside the 0.5 um pinned shell)
TINY_ELONGATED = {"name": "tiny-elongated", "seed": 5, "box": [7.0, 3.0, 3.0],
                  "filaments": {"count": 36, "length": 3.0, "elements": 3},
                  "central_filament": {"length": 5.0, "elements": 20, "axis": [1, 0, 0]},
                  "linkers": {"count": 0}, "assemble": {"time": 0.0},
                  "pull": {"levels": [0.5, 1, 2, 5, 10, 20, 50, 100], "directions": ["+t", "-t@start"],
                           "filament": 0, "s": "end"}}
