"""Legible robot motion from Python (Rust inside).

Submodules:
    legible.envs: the two-block pick as a Gymnasium environment (``"legible/TwoBlock-v0"``) and
        a vector environment stepped in Rust with the GIL released.
    legible.pibb: the PI^BB optimiser, ask/tell, with its exact JSON state.
    legible.dmp: dynamic movement primitives (build, train, integrate), exact JSON.
    legible.viapoint: Busch's viapoint policy, the jerk cost of Eq. 1, the min-jerk line.
    legible.robomimic: read and write robomimic's HDF5 dataset layout, numpy in and out.
    legible.metrics: GLMM Eq. 8 and its normaliser, Dragan's goal posterior and legibility
        (Eq. 1-3), Busch's trajectory completion, on numpy arrays.

Bad arguments raise :class:`LegibleError`, a ``ValueError`` carrying the Rust message.
"""

from legible._native import LegibleError, __version__
from legible import dmp, envs, metrics, pibb, robomimic, viapoint

__all__ = [
    "LegibleError", "__version__", "dmp", "envs", "metrics", "pibb", "robomimic", "viapoint",
]
