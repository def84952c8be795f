"""What bench_robosuite.py and bench_steps.py share: the command line, the action stream, the
step-timing loop and the provenance of a record. Standard library and numpy only, so that it runs
in both venvs (robosuite's pins numpy 1.26, legible's has numpy 2).

The protocol, the same for every environment:
  - actions: one block of ``--steps`` actions from ``numpy.random.default_rng(seed)``, uniform
    in [-1, 1), drawn once before any timing; every repeat steps through the same block;
  - warm-up: the first ``--warmup`` actions of the block, untimed, once;
  - ``--repeats`` timed passes over the block, each from a fresh reset. legible's single envs
    are reset with seeds seed, seed+1, ... from the start of every pass, so every pass simulates
    the same episodes; robosuite's resets draw from its own generator (seeded once). Only the
    step calls are timed: when an episode ends (terminated or truncated; robosuite's done) the
    clock stops, the env is reset, and the clock starts again (the vector env autoresets inside
    its step instead);
  - after each pass, ``--resets`` resets are timed (where the script says so);
  - the figure of a pass is steps / (time in step calls); the record's figure is the median of
    the passes.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--steps", type=int, default=2000, help="timed step calls per repeat (2000)")
    p.add_argument("--warmup", type=int, default=200, help="untimed steps first (200)")
    p.add_argument("--resets", type=int, default=50, help="timed resets per repeat (50)")
    p.add_argument("--repeats", type=int, default=5, help="timed blocks; the median is reported (5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the action stream and the env (0)")
    p.add_argument("--out", help="write the JSON record here (default: stdout)")
    return p


def actions(seed: int, n: int, shape: Tuple[int, ...]) -> np.ndarray:
    """The block of ``n`` random actions of ``shape``: ``default_rng(seed)``, uniform in
    [-1, 1), float64, C order."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n,) + shape)


def time_gym_steps(step: Callable, reset: Callable, acts: np.ndarray) -> Tuple[float, int]:
    """Steps a Gymnasium-style ``step`` (5-tuple) through ``acts``, timing only the step calls;
    an ended episode is reset outside the clock (not after the last step). Returns (seconds in
    step calls, resets)."""
    n = len(acts)
    i = 0
    total = 0.0
    resets = 0
    clock = time.perf_counter
    while i < n:
        t0 = clock()
        while i < n:
            _, _, terminated, truncated, _ = step(acts[i])
            i += 1
            if terminated or truncated:
                break
        total += clock() - t0
        if (terminated or truncated) and i < n:
            reset()
            resets += 1
    return total, resets


def time_resets(reset: Callable, n: int) -> float:
    """Seconds per call of ``reset()`` over ``n`` calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        reset()
    return (time.perf_counter() - t0) / n


def median(xs: List[float]) -> float:
    return float(statistics.median(xs))


def _run(cmd: List[str]) -> Optional[str]:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None


def cpu() -> Dict[str, Any]:
    """The CPU as lscpu names it, and which of the instruction sets that matter it has."""
    text = _run(["lscpu"]) or ""
    fields = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    flags = set(fields.get("Flags", "").split())
    return {
        "model_name": fields.get("Model name"),
        "cpus": fields.get("CPU(s)"),
        "flags": {f: f in flags for f in ("avx2", "fma", "avx512f")},
    }


def load() -> Dict[str, Any]:
    """The load averages (1, 5, 15 min) and ``uptime``'s line."""
    up = _run(["uptime"])
    return {"loadavg": list(os.getloadavg()), "uptime": up.strip() if up else None}


def provenance(tool: str) -> Dict[str, Any]:
    """The fields every record starts with; ``load_after`` is added by :func:`finish`."""
    return {
        "tool": tool,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "hostname": socket.gethostname(),
        "cpu": cpu(),
        "load_before": load(),
        "nice": os.nice(0),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "threads_env": {
            k: os.environ.get(k)
            for k in ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
        },
        "argv": sys.argv[1:],
    }


def protocol(args: argparse.Namespace, **extra: Any) -> Dict[str, Any]:
    """The record's ``protocol``: the options of :func:`parser`, and ``extra``."""
    keys = ("steps", "warmup", "resets", "repeats", "seed")
    return {**{k: getattr(args, k) for k in keys}, **extra}


def finish(record: Dict[str, Any], out: Optional[str]) -> None:
    """Adds the load after the run and writes the record (``out``, or stdout)."""
    record["load_after"] = load()
    text = json.dumps(record, indent=2) + "\n"
    if out:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)


def git_commit(path: str) -> Dict[str, Any]:
    """The commit of the repository holding ``path`` and whether tracked files differ from it."""

    def git(*a: str) -> Optional[str]:
        try:
            return subprocess.run(
                ["git", "-C", path, *a], capture_output=True, text=True, check=True
            ).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None

    head = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": head, "dirty": None if status is None else bool(status)}
