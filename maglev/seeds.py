"""The one seed helper: independent seeds from a root seed, by ``numpy.random.SeedSequence``.

Every part of the suite that derives seeds (noise seeds of repeated runs, Monte Carlo streams,
falsifier restarts) derives them here, never as ``root + i`` (neighbouring integers give
correlated counter-based streams in :mod:`maglev.signals`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["spawn_seeds", "streams"]


def streams(root: int | np.random.SeedSequence, n: int) -> list[np.random.SeedSequence]:
    """``n`` independent child sequences of ``root`` (for ``numpy.random.default_rng``)."""
    ss = root if isinstance(root, np.random.SeedSequence) else np.random.SeedSequence(int(root))
    return ss.spawn(n)


def spawn_seeds(root: int, n: int) -> list[int]:
    """``n`` independent scenario seeds in [0, 2^63) from ``root`` (the ``seed`` parameter)."""
    return [int(c.generate_state(1, dtype=np.uint64)[0]) >> 1 for c in streams(root, n)]
