"""PI^BB, Busch et al.'s black-box optimiser (Appendix 1), ask/tell in Rust (crate pibb).

:class:`PiBB` hands out K samples with :meth:`PiBB.ask`, takes their costs with
:meth:`PiBB.tell`, and updates the mean (Eq. 6-7) and the exploration covariance. Its state is
a plain value: :meth:`PiBB.to_json` / :meth:`PiBB.from_json` (and pickling, and
:meth:`PiBB.save_json` / :meth:`PiBB.load_json`) restore it bit for bit, so a run can stop
between ``ask`` and ``tell`` and resume elsewhere with the same numbers.

Bad arguments raise :class:`legible.LegibleError` (a ``ValueError``) with the Rust message.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import numpy as np

from legible import _native

__all__ = ["PiBB"]


class PiBB:
    """The PI^BB optimiser (ask/tell), bit for bit the Rust crate ``pibb``'s.

    Args:
        theta0: the initial mean ``(D,)``.
        covariance: an initial covariance ``(D, D)`` (symmetric positive definite); default
            ``sigma0 * I``.
        n_samples: K samples per update (8).
        sigma0: the initial variance (5.0; ignored with ``covariance``).
        lam: the decay factor λ (0.9).
        eliteness: h of Eq. 6 (10.0).
        decay: ``"lambda"`` (Σ ← λΣ, the paper), ``"lambda_squared"`` (dmpbbo's), or
            ``("reward_weighted", floor, ceiling)``.
        seed: the seed of the sample generator (0).
        config: a raw ``PiBBConfig`` overlay (dict), merged under the named arguments.

    Raises:
        ValueError: a bad value (the Rust message names the field).
    """

    def __init__(
        self,
        theta0: Any,
        covariance: Any = None,
        *,
        n_samples: Optional[int] = None,
        sigma0: Optional[float] = None,
        lam: Optional[float] = None,
        eliteness: Optional[float] = None,
        decay: Union[None, str, tuple] = None,
        seed: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
        _native_obj: Optional["_native.PiBB"] = None,
    ) -> None:
        if _native_obj is not None:
            self._opt = _native_obj
            return
        o: Dict[str, Any] = dict(config or {})
        for key, value in (("n_samples", n_samples), ("sigma0", sigma0), ("lambda", lam),
                           ("eliteness", eliteness), ("seed", seed)):
            if value is not None:
                if isinstance(value, float) and not math.isfinite(value):
                    raise _native.LegibleError(f"invalid `{key}` = {value}: must be finite")
                o[key] = value
        if decay is not None:
            if decay == "lambda":
                o["decay"] = "Lambda"
            elif decay == "lambda_squared":
                o["decay"] = "LambdaSquared"
            elif isinstance(decay, tuple) and len(decay) == 3 and decay[0] == "reward_weighted":
                o["decay"] = {"RewardWeighted": {"floor": decay[1], "ceiling": decay[2]}}
            else:
                raise _native.LegibleError(
                    f"invalid `decay` = {decay!r}: 'lambda', 'lambda_squared' or "
                    "('reward_weighted', floor, ceiling)"
                )
        try:
            overlay = json.dumps(o, allow_nan=False) if o else None
        except (TypeError, ValueError) as e:
            raise _native.LegibleError(f"invalid config overlay: {e}") from None
        theta0 = np.asarray(theta0, dtype=np.float64)
        if covariance is not None:
            covariance = np.asarray(covariance, dtype=np.float64)
        self._opt = _native.PiBB(theta0, covariance, overlay)

    @classmethod
    def from_json(cls, text: str) -> "PiBB":
        """An optimiser from :meth:`to_json` output (validated)."""
        return cls(None, _native_obj=_native.PiBB.from_json(text))

    @classmethod
    def load_json(cls, path: Union[str, os.PathLike]) -> "PiBB":
        """An optimiser from a file :meth:`save_json` wrote."""
        return cls(None, _native_obj=_native.PiBB.load_json(os.fspath(path)))

    def to_json(self) -> str:
        """The whole state as JSON (every float round-trips exactly)."""
        return self._opt.to_json()

    def save_json(self, path: Union[str, os.PathLike]) -> None:
        """Writes :meth:`to_json` to ``path`` atomically."""
        self._opt.save_json(os.fspath(path))

    def __getstate__(self) -> str:
        return self._opt.to_json()

    def __setstate__(self, state: str) -> None:
        self._opt = _native.PiBB.from_json(state)

    def ask(self) -> np.ndarray:
        """The K samples to evaluate next ``(K, D)``; the same ones again until :meth:`tell`."""
        return self._opt.ask()

    @property
    def pending_samples(self) -> Optional[np.ndarray]:
        """The samples awaiting their costs, or None."""
        return self._opt.pending_samples

    def tell(self, costs: Any) -> Dict[str, Any]:
        """Updates from the costs ``(K,)`` of the pending samples (in ``ask`` order); returns
        the update record. On an error the optimiser is unchanged."""
        return self._opt.tell(np.asarray(costs, dtype=np.float64))

    def minimize(self, cost: Callable[[np.ndarray], float], n_updates: int) -> Dict[str, Any]:
        """``n_updates`` updates of ``cost`` (the mean once, then the K samples, per update);
        an exception in ``cost`` propagates."""
        return self._opt.minimize(cost, n_updates)

    @property
    def mean(self) -> np.ndarray:
        """The current mean θ ``(D,)``."""
        return self._opt.mean

    @property
    def covariance(self) -> np.ndarray:
        """The current covariance Σ ``(D, D)``."""
        return self._opt.covariance

    @property
    def n_updates(self) -> int:
        """Completed updates."""
        return self._opt.n_updates

    @property
    def dim(self) -> int:
        """The dimension D of θ."""
        return self._opt.dim

    @property
    def config(self) -> Dict[str, Any]:
        """The ``PiBBConfig``, as a dict."""
        return json.loads(self._opt.config_json)

    def history(self) -> List[Dict[str, Any]]:
        """One record per completed update, oldest first."""
        return self._opt.history()

    def __repr__(self) -> str:
        return repr(self._opt)
