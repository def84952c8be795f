"""Dynamic movement primitives in Rust (crate dmp; dmpbbo's formulation, Busch et al.'s
joint-space policy): build one from start, goal and duration or train it on a demonstration,
set its weights θ, integrate it (RK4 or dmpbbo's Euler). :meth:`Dmp.to_json` /
:meth:`Dmp.from_json` (and pickling) restore it exactly.

Bad arguments raise :class:`legible.LegibleError` (a ``ValueError``) with the Rust message.
"""

from __future__ import annotations

import json
from typing import Any, Dict, Mapping, Optional

import numpy as np

from legible import _native

__all__ = ["Dmp"]


def _config(config: Optional[Mapping[str, Any]], n_basis: Optional[int]) -> Optional[str]:
    o: Dict[str, Any] = dict(config or {})
    if n_basis is not None:
        o["n_basis"] = n_basis
    try:
        return json.dumps(o, allow_nan=False) if o else None
    except (TypeError, ValueError) as e:
        raise _native.LegibleError(f"invalid config overlay: {e}") from None


class Dmp:
    """A DMP: a critically damped spring from ``start`` to ``goal`` over ``tau`` s, shaped by
    ``n_basis`` radial basis functions per dimension with weights θ (zero at first).

    Args:
        start, goal: ``(D,)``.
        tau: the duration (s, > 0).
        n_basis: basis functions per dimension (3).
        config: a raw ``DmpConfig`` overlay (``alpha`` 20, ``beta`` 5, ``alpha_s`` 4,
            ``n_basis``, ``intersection_height`` 0.7).

    Raises:
        ValueError: a bad config, lengths that differ, a non-finite value, ``tau <= 0``.
    """

    def __init__(
        self,
        start: Any,
        goal: Any,
        tau: float,
        *,
        n_basis: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
        _native_obj: Optional["_native.Dmp"] = None,
    ) -> None:
        if _native_obj is not None:
            self._dmp = _native_obj
            return
        self._dmp = _native.Dmp(np.asarray(start, dtype=np.float64),
                                np.asarray(goal, dtype=np.float64), tau, _config(config, n_basis))

    @classmethod
    def train(
        cls,
        times: Any,
        positions: Any,
        regularisation: float = 0.0,
        *,
        n_basis: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
    ) -> "Dmp":
        """A DMP fitted to a demonstration: ``times`` ``(n,)``, ``positions`` ``(n, D)``
        (velocities and accelerations by finite differences), ridge ``regularisation``."""
        return cls(None, None, 0.0, _native_obj=_native.Dmp.train(
            np.asarray(times, dtype=np.float64), np.asarray(positions, dtype=np.float64),
            regularisation, _config(config, n_basis)))

    @classmethod
    def from_json(cls, text: str) -> "Dmp":
        """A DMP from :meth:`to_json` output (validated)."""
        return cls(None, None, 0.0, _native_obj=_native.Dmp.from_json(text))

    def to_json(self) -> str:
        """Config, tau, start, goal and weights as JSON (exact)."""
        return self._dmp.to_json()

    def __getstate__(self) -> str:
        return self._dmp.to_json()

    def __setstate__(self, state: str) -> None:
        self._dmp = _native.Dmp.from_json(state)

    def integrate(self, dt: float, n_samples: int, integrator: str = "rk4") -> Dict[str, np.ndarray]:
        """``n_samples`` samples ``dt`` apart from t = 0 (``"rk4"`` or ``"euler"``):
        ``{"times" (n,), "positions", "velocities", "accelerations"}`` (each ``(n, D)``)."""
        return self._dmp.integrate(dt, n_samples, integrator)

    def integrate_duration(self, duration: float, dt: float,
                           integrator: str = "rk4") -> Dict[str, np.ndarray]:
        """From 0 to ``duration`` s at spacing ``dt``; as :meth:`integrate`."""
        return self._dmp.integrate_duration(duration, dt, integrator)

    @property
    def weights(self) -> np.ndarray:
        """θ, flat ``(D * B,)``, dimension-major."""
        return self._dmp.weights

    @weights.setter
    def weights(self, w: Any) -> None:
        self._dmp.weights = np.asarray(w, dtype=np.float64)

    @property
    def start(self) -> np.ndarray:
        """y0 ``(D,)``."""
        return self._dmp.start

    @start.setter
    def start(self, v: Any) -> None:
        self._dmp.start = np.asarray(v, dtype=np.float64)

    @property
    def goal(self) -> np.ndarray:
        """g ``(D,)``."""
        return self._dmp.goal

    @goal.setter
    def goal(self, v: Any) -> None:
        self._dmp.goal = np.asarray(v, dtype=np.float64)

    @property
    def tau(self) -> float:
        """The duration (s)."""
        return self._dmp.tau

    @tau.setter
    def tau(self, v: float) -> None:
        self._dmp.tau = v

    @property
    def n_dims(self) -> int:
        """D."""
        return self._dmp.n_dims

    @property
    def n_basis(self) -> int:
        """B, basis functions per dimension."""
        return self._dmp.n_basis

    @property
    def n_weights(self) -> int:
        """D * B."""
        return self._dmp.n_weights

    def phase(self, t: float) -> float:
        """s(t) = exp(-alpha_s t / tau)."""
        return self._dmp.phase(t)

    def forcing(self, s: float) -> np.ndarray:
        """The forcing term at phase ``s``, ``(D,)``."""
        return self._dmp.forcing(s)

    def __repr__(self) -> str:
        return repr(self._dmp)
