"""Read and write robomimic's HDF5 dataset layout in Rust (crate robomimic, pure-Rust HDF5; no
libhdf5 needed), numpy in and out. The files are the ones the workspace's demonstrator writes and
robomimic, h5py and this package all read.

:func:`make_demos` writes the GLMM study's scripted demonstrations of the two-block pick, the
data a policy trained in Python learns from.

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
import sys
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

from legible import _native

__all__ = ["make_demos", "read", "write"]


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


def make_demos(
    path: Union[str, os.PathLike],
    n: int = 280,
    seed: int = 0,
    *,
    n_cubes: int = 2,
    demonstrator: Optional[Mapping[str, Any]] = None,
    progress: Union[bool, Callable[[int, int], None]] = False,
    **scene: Any,
) -> Dict[str, Any]:
    """Generates ``n`` successful scripted demonstrations of the two-block pick and writes them
    to ``path`` (robomimic's layout, a seeded 90/10 ``train``/``valid`` split), as
    ``cargo run --example make_demos`` does: the GLMM study's multimodal demos (legible,
    straight, deceptive and arc approaches, balanced over the cubes). The same arguments give
    the same file.

    Args:
        path: the HDF5 file to write (atomically).
        n: the number of successful demos (the study uses 280).
        seed: the demo set's seed.
        n_cubes: the number of cubes (2..=5).
        demonstrator: a ``DemonstratorConfig`` overlay (``mode_weights``, ``max_attempts``, ...).
        progress: ``True`` prints ``demos k/n`` to stderr; a callable is called as
            ``progress(k, n)`` after each demo.
        **scene: the scene, as :class:`legible.envs.TwoBlock`'s keyword arguments
            (``robot_urdf``, ``grasp_rule``, ``table_contact``, ``config``, ...).

    Returns:
        ``{"demos", "samples", "attempts", "failures": [{"demo_index", "mode", "reason"}]}``.
        The file's ``env_args["env_kwargs"]`` is the scene config: ``TwoBlock(n_cubes,
        config=env_args["env_kwargs"])`` rolls out in the scene the demos were made in.
    """
    from legible.envs import make_overlay

    overlay = make_overlay(**scene)
    try:
        demo_json = None if demonstrator is None else json.dumps(dict(demonstrator), allow_nan=False)
    except (TypeError, ValueError) as e:
        raise _native.LegibleError(f"invalid `demonstrator`: {e}") from None
    if progress is True:
        def progress(k: int, total: int) -> None:
            end = "\n" if k == total else ""
            print(f"\rdemos {k}/{total}", end=end, file=sys.stderr, flush=True)
    elif progress is False:
        progress = None
    return _native.make_demos(
        os.fspath(path), n, seed, n_cubes, overlay, demo_json, progress
    )
