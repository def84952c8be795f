"""Read and write robomimic's HDF5 dataset layout in Rust (crate robomimic, pure-Rust HDF5; no
libhdf5 needed), numpy in and out. The files are the ones the workspace's demonstrator writes and
robomimic, h5py and this package all read.

A dataset is a dict ``{"demos": [demo, ...], "env_args": dict, "masks": {split: [names]}}``; a
demo is a dict ``{"name", "obs": {key: (T, d)}, "next_obs": dict or None, "actions": (T, A),
"rewards": (T,), "dones": (T,) bool, "target": int or None, "reset_seed": int or None,
"mode": str or None}``. Observation keys are robosuite's (``robot0_eef_pos``, ``cubeA_pos``, ...,
the keys of :class:`legible.envs.TwoBlock`'s observations).

Bad data raise :class:`legible.LegibleError` (a ``ValueError``) naming the file, demo and key; a
file that cannot be opened raises ``FileNotFoundError`` / ``OSError``.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from legible import _native

__all__ = ["read", "write"]


def read(path: Union[str, os.PathLike], n_cubes: Optional[int] = None) -> Dict[str, Any]:
    """Reads a robomimic-layout file (ours, or one h5py/robomimic wrote), demos in robomimic's
    order (by the integer after ``demo_``). With ``n_cubes`` every demo must have that many."""
    demos, env_args, masks = _native.read_dataset(os.fspath(path), n_cubes)
    return {"demos": demos, "env_args": json.loads(env_args), "masks": masks}


def write(
    path: Union[str, os.PathLike],
    demos: Sequence[Mapping[str, Any]],
    env_args: Mapping[str, Any],
    masks: Optional[Mapping[str, List[str]]] = None,
) -> None:
    """Writes ``demos`` with ``env_args`` (JSON-serialisable) and ``masks`` to ``path``
    atomically (validated first; the same data give the same bytes)."""
    try:
        env_json = json.dumps(env_args, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise _native.LegibleError(f"invalid `env_args`: {e}") from None
    _native.write_dataset(os.fspath(path), list(demos), env_json,
                          None if masks is None else {k: list(v) for k, v in masks.items()})
