"""The design of a study: which parameter values each sample gets, and each sample's seed.

A grid is the product of the dimensions' points; random, Sobol (:class:`scipy.stats.qmc.Sobol`)
and Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`) samplers draw points of the unit
cube that each dimension maps to its values (the inverse CDF of its distribution); a
Sobol-indices study is a Saltelli design of blocks A, B and AB_i. The samplers draw from their own
stream of the spec's root seed, which no per-sample seed can reach.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .spec import StudySpec

__all__ = ["design", "sample_seeds", "updates_for"]

# The sampler's own stream is a SeedSequence child that no per-sample spawn can reach: spawned
# children carry spawn keys (0,), (1,), ... (n-1,), this one (2**32,).
_SAMPLER_SPAWN_KEY = 2**32


def sample_seeds(root: int, n: int) -> list[int]:
    """One independent seed per sample: ``SeedSequence(root).spawn(n)``, each child's first
    64-bit word shifted into [0, 2^63) (the range a Scenario seed accepts)."""
    children = np.random.SeedSequence(root).spawn(n)
    return [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children]


def _sampler_rng(root: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=(_SAMPLER_SPAWN_KEY,)))


def _unit_points(kind: str, n: int, d: int, rng: np.random.Generator, scramble: bool) -> np.ndarray:
    import warnings

    from scipy.stats import qmc

    if kind == "random":
        return rng.random((n, d))
    if kind == "sobol":
        eng = qmc.Sobol(d, scramble=scramble, rng=rng)
        with warnings.catch_warnings():  # a non-power-of-2 N loses balance; the user chose N
            warnings.simplefilter("ignore", UserWarning)
            return eng.random(n)
    if kind == "lhs":
        return qmc.LatinHypercube(d, scramble=scramble, rng=rng).random(n)
    raise ValueError(kind)


def design(spec: StudySpec) -> tuple[list[dict[str, Any]], list[str]]:
    """The samples' parameter values (one dict per row, dimension name -> value) and each row's
    block label ("" outside a Sobol-indices design; "A", "B", "AB1".."ABd" inside one)."""
    dims = spec.dimensions
    d = len(dims)
    sm = spec.sampler
    if sm.kind == "grid":
        axes = [dim.grid(spec._grid_points(dim)) for dim in dims]
        mesh = np.array(np.meshgrid(*[np.arange(len(a)) for a in axes], indexing="ij")).reshape(d, -1).T
        rows = [{dim.name: axes[j][idx[j]] for j, dim in enumerate(dims)} for idx in mesh]
        return rows, [""] * len(rows)
    n = int(sm.samples)
    rng = _sampler_rng(sm.seed)
    if not spec.sobol_metrics:
        u = _unit_points(sm.kind, n, d, rng, sm.scramble)
        cols = [dim.from_unit(u[:, j]) for j, dim in enumerate(dims)]
        return [{dim.name: cols[j][i] for j, dim in enumerate(dims)} for i in range(n)], [""] * n
    # Saltelli design as scipy.stats.sobol_indices builds it: A and B from one 2d-dimensional
    # sequence, AB_i = A with column i taken from B.
    u = _unit_points(sm.kind, n, 2 * d, rng, sm.scramble)
    a_u, b_u = u[:, :d], u[:, d:]
    blocks_u = [a_u, b_u]
    labels = ["A"] * n + ["B"] * n
    for i in range(d):
        ab = a_u.copy()
        ab[:, i] = b_u[:, i]
        blocks_u.append(ab)
        labels += [f"AB{i + 1}"] * n
    allu = np.vstack(blocks_u)
    cols = [dim.from_unit(allu[:, j]) for j, dim in enumerate(dims)]
    return [{dim.name: cols[j][i] for j, dim in enumerate(dims)} for i in range(len(allu))], labels


def updates_for(spec: StudySpec, row: dict[str, Any], seed: int) -> dict[str, Any]:
    """The dotted-name updates (on top of the base) that make one sample's scenario."""
    upd: dict[str, Any] = {"seed": seed}
    for dim in spec.dimensions:
        v = row[dim.name]
        upd[dim.name] = v
        for a in dim.also:
            upd[a] = v
    return upd
