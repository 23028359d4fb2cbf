"""Hindsight optimisation over a full action tree (Yoon, Fern et al. 2008; Leung et al.).

With R[j, c] the return of candidate sequence c under human sample j (candidates lexicographic over
``n_plies`` plies of ``branching`` actions), ply p's action is

    a_p = argmax_a  mean_j  max_{c in subtree(a_1 .. a_{p-1}, a)}  R[j, c]

i.e. the mean over samples of the best continuation in hindsight, recursively inside the chosen subtree.
Guard (on top of the collision penalty): only candidates that collide in the fewest samples are
eligible.  So a plan whose every sampled outcome collides is never chosen while any candidate avoids
collision in some sample, and a plan collision-free in all samples is chosen whenever one exists.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class HindsightChoice(NamedTuple):
    actions: tuple[int, ...]
    """Chosen action index of each ply."""
    candidate: int
    """Index of the chosen sequence among the candidates."""
    values: np.ndarray
    """Hindsight value of each action at ply 0 (-inf for excluded subtrees)."""
    n_excluded: int
    """Candidates excluded by the guard (colliding in more samples than the fewest)."""


def hindsight_choice(returns: np.ndarray, branching: int, n_plies: int,
                     collided: np.ndarray | None = None) -> HindsightChoice:
    """Hindsight-optimal plan from ``returns`` (S, branching ** n_plies) and optional ``collided`` (same
    shape, bool: that sample's outcome collides)."""
    r = np.asarray(returns, dtype=float)
    n_c = branching ** n_plies
    if r.ndim != 2 or r.shape[1] != n_c or r.shape[0] < 1:
        raise ValueError(f"returns must have shape (S >= 1, {n_c}), got {r.shape}")
    if np.isnan(r).any():
        raise ValueError("returns must not contain NaN")
    n_excluded = 0
    if collided is not None:
        col = np.asarray(collided, dtype=bool)
        if col.shape != r.shape:
            raise ValueError(f"collided must have shape {r.shape}, got {col.shape}")
        hits = col.sum(axis=0)
        worse = hits > hits.min()
        n_excluded = int(worse.sum())
        if n_excluded:
            r = np.where(worse[None, :], -np.inf, r)
    tree = r.reshape((r.shape[0],) + (branching,) * n_plies)
    actions = []
    first_values = None
    for p in range(n_plies):
        best = tree.max(axis=tuple(range(2, tree.ndim))) if tree.ndim > 2 else tree
        with np.errstate(invalid="ignore"):
            values = best.mean(axis=0)
        if first_values is None:
            first_values = values
        a = int(np.argmax(values))
        actions.append(a)
        tree = tree[:, a]
    candidate = int(np.ravel_multi_index(actions, (branching,) * n_plies))
    return HindsightChoice(tuple(actions), candidate, first_values, n_excluded)
