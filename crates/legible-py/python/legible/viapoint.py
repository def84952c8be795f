"""Busch et al.'s viapoint policy and the jerk cost of their Eq. 1, in Rust (crate viapoint).

- :class:`ViapointPolicy`: a minimum-jerk path from S to G through a viapoint set by
  ``theta = (r, alpha)``; ``sample(theta, dt)`` gives times, positions and their derivatives.
- :func:`jerk_cost`: the energy term of Eq. 1 (third differences at Δt = 0.2 s).
- :func:`min_jerk_line`: the minimum-jerk straight line.

With :class:`legible.envs.ButtonScene` and :class:`legible.pibb.PiBB` this is Busch's
optimiser, with your own cost. Bad arguments raise :class:`legible.LegibleError`.
"""

from legible._native import VIAPOINT_N_PARAMS as N_PARAMS
from legible._native import ViapointPolicy, jerk_cost, min_jerk_line

__all__ = ["N_PARAMS", "ViapointPolicy", "jerk_cost", "min_jerk_line"]
