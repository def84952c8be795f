"""Legibility metrics on numpy arrays, the Rust crate glmm-metrics' numbers bit for bit.

- :func:`distance_legibility`: GLMM Eq. 8 of a complete end-effector path; :func:`start_term`,
  the part of it the start state fixes.
- :class:`Eq8Normaliser`: Eq. 8 scores mapped to [0, 1] over a fitting set (not clipped).
- :func:`summarise_rollouts`: success rate, goal accuracy, raw and normalised Eq. 8 of rollouts.
- :class:`GoalPosterior`: Dragan's goal posterior (Eq. 2, 3) and legibility (Eq. 1).
- :func:`trajectory_completion`: Busch et al.'s completion at prediction time, in percent.

Positions are arrays of shape ``(n, 3)``; anything numpy converts to float64 is accepted.
Bad input raises :class:`legible.LegibleError` (a ``ValueError``) with the Rust message.
"""

from legible._native import (
    Eq8Normaliser,
    GoalPosterior,
    distance_legibility,
    start_term,
    summarise_rollouts,
    trajectory_completion,
)

__all__ = [
    "Eq8Normaliser",
    "GoalPosterior",
    "distance_legibility",
    "start_term",
    "summarise_rollouts",
    "trajectory_completion",
]
