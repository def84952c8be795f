"""legible's two-block pick from Python: steps per second through the bindings, the side of
bench_robosuite.py (issue 32). Protocol: bench_common.py. Cases:

  one_env     legible.envs.TwoBlock(), called directly (dict observations, the defaults);
  make        gymnasium.make("legible/TwoBlock-v0"), with the wrappers make adds;
  native      legible._native.TwoBlockEnv(2), the raw extension type (flat observations, no
              Gymnasium class around it);
  vector_t1   legible.envs.TwoBlockVectorEnv(16, num_threads=1), ``--vector-calls`` step calls
              of (16, 4) actions per pass (default ``--steps``): steps/s = 16 x step calls/s,
              NEXT_STEP autoreset inside step (so no reset outside the clock; a sub-environment's
              autoreset step counts as a step);
  vector_t2   the same with num_threads=2;
  rust_loop   legible._native.TwoBlockEnv.run_actions: the same episodes on the same action
              block, each episode's steps in one call (the loop in Rust, no Python per step).
              one_env − rust_loop is the bindings' overhead per step on exactly the same
              workload (same bits); criterion's env_step (another action stream) cross-checks.

The cases are interleaved: all are made and warmed up, then each of the ``--repeats`` repeats
runs one pass of every case in turn (records before 2026-12-25 ran each case's repeats back to
back, so a drift of the machine's speed fell on some cases only).

one_env, make and native run the same episodes: seeds seed, seed+1, ... from the start of every
pass, on the same action block; so they simulate the same bits, pass after pass, and differ only
in what the bindings and wrappers cost. Only the step calls are timed; a reset is
outside the clock. The record also gives the share of those steps that ran physics (a step with
no cube held and the arm far from the cubes skips it, and costs a fraction), counted on an
untimed replay of one pass: the per-step cost depends on it (≈ 50 µs with physics, ≈ 9 µs
without, on a loaded machine on 2026-12-24), and it varies a lot from episode to episode (more
than half of the random episodes never run physics), so a pass of few episodes measures a
workload unlike the Rust bench's average.

    python bench_steps.py --out legible.json
"""

from __future__ import annotations

import itertools
import os
import time
from typing import Any, Callable, Dict, List, Optional

import numpy as np

import bench_common as bc

N_ENVS = 16
CASES = ("one_env", "make", "native", "rust_loop", "vector_t1", "vector_t2")


class Case:
    """One case of the bench: made (and warmed up) once, then timed one pass at a time by
    ``one_pass``, so that the passes of all cases can be interleaved; ``result`` reads the
    repeats."""

    def __init__(self, one_pass: Callable[[], None], result: Callable[[], Dict[str, Any]],
                 close: Callable[[], None] = lambda: None) -> None:
        self.one_pass, self.result, self.close = one_pass, result, close


def medians(reps: Dict[str, List[float]], us_key: str = "us_per_step") -> Dict[str, Any]:
    med = bc.median(reps["steps_per_s"])
    return {"steps_per_s": med, us_key: 1e6 / med}


def single_case(
    step: Callable,
    reset_seeded: Callable[[int], Any],
    reset_unseeded: Optional[Callable[[], Any]],
    args: Any,
) -> Case:
    """One environment with a Gymnasium-style step, warmed up; every pass runs the episodes
    seed, seed+1, ... on the same action block. ``reset_unseeded`` (if given) is timed
    ``--resets`` times after each pass."""
    acts = bc.actions(args.seed, args.steps, (4,))

    def first_episode() -> Callable[[], Any]:
        seeds = itertools.count(args.seed)
        reset_seeded(next(seeds))
        return lambda: reset_seeded(next(seeds))

    bc.time_gym_steps(step, first_episode(), acts[: args.warmup])
    reps: Dict[str, List[Any]] = {"steps_per_s": [], "episodes": []}
    if reset_unseeded is not None:
        reps["reset_ms"] = []

    def one_pass() -> None:
        total, resets = bc.time_gym_steps(step, first_episode(), acts)
        reps["steps_per_s"].append(args.steps / total)
        reps["episodes"].append(resets + 1)
        if reset_unseeded is not None:
            reps["reset_ms"].append(1e3 * bc.time_resets(reset_unseeded, args.resets))

    def result() -> Dict[str, Any]:
        out: Dict[str, Any] = {"repeats": reps, "median": medians(reps)}
        if reset_unseeded is not None:
            out["median"]["reset_ms"] = bc.median(reps["reset_ms"])
        return out

    return Case(one_pass, result)


def rust_loop_case(args: Any) -> Case:
    """The single-env episodes (seeds seed, seed+1, ... on the same action block) with each
    episode's steps in one ``run_actions`` call; only those calls are timed."""
    from legible import _native

    env = _native.TwoBlockEnv(2)
    horizon = env.horizon
    acts = bc.actions(args.seed, args.steps, (4,))

    def run(block: np.ndarray) -> Any:
        seeds = itertools.count(args.seed)
        env.reset(next(seeds))
        i, total, episodes = 0, 0.0, 1
        clock = time.perf_counter
        while i < len(block):
            chunk = block[i : i + horizon]
            t0 = clock()
            taken = len(env.run_actions(chunk)[1])
            total += clock() - t0
            i += taken
            if i < len(block):
                env.reset(next(seeds))
                episodes += 1
        return total, episodes

    run(acts[: args.warmup])
    reps: Dict[str, List[Any]] = {"steps_per_s": [], "episodes": []}

    def one_pass() -> None:
        total, eps = run(acts)
        reps["steps_per_s"].append(args.steps / total)
        reps["episodes"].append(eps)

    return Case(one_pass, lambda: {"repeats": reps, "median": medians(reps), "env": repr(env)})


def physics_share(args: Any) -> Dict[str, Any]:
    """Replays one pass of the single-env stream (untimed, on the native env) and counts the
    steps whose ``info["physics_steps"]`` is > 0."""
    from legible import _native

    env = _native.TwoBlockEnv(2)
    counted = [0, 0]  # steps, steps with physics

    def step(a: np.ndarray) -> Any:
        r = env.step(a)
        counted[0] += 1
        counted[1] += r[4]["physics_steps"] > 0
        return r

    seeds = itertools.count(args.seed)
    env.reset(next(seeds))
    _, resets = bc.time_gym_steps(
        step, lambda: env.reset(next(seeds)), bc.actions(args.seed, args.steps, (4,))
    )
    return {
        "steps": counted[0],
        "with_physics": counted[1],
        "share": counted[1] / counted[0],
        "episodes": resets + 1,
    }


def vector_case(num_threads: int, args: Any) -> Case:
    """The vector env: (16, 4) actions per call, autoreset inside step; every pass starts from
    ``reset(seed=seed)`` (sub-environment i: seed + i) on the same action block."""
    import legible.envs

    env = legible.envs.TwoBlockVectorEnv(N_ENVS, num_threads=num_threads)
    n = args.vector_calls
    acts = bc.actions(args.seed, n, (N_ENVS, 4))
    step = env.step
    env.reset(seed=args.seed)
    for a in acts[: args.warmup]:
        step(a)
    calls_per_s: List[float] = []

    def one_pass() -> None:
        env.reset(seed=args.seed)
        t0 = time.perf_counter()
        for a in acts:
            step(a)
        calls_per_s.append(n / (time.perf_counter() - t0))

    def result() -> Dict[str, Any]:
        med = bc.median(calls_per_s)
        return {
            "num_envs": env.num_envs,
            "num_threads": env.num_threads,
            "repeats": {"steps_per_s": [N_ENVS * c for c in calls_per_s], "calls_per_s": calls_per_s},
            "median": {
                "steps_per_s": N_ENVS * med,
                "calls_per_s": med,
                "us_per_call": 1e6 / med,
                "us_per_env_step": 1e6 / (N_ENVS * med),
            },
            "env": str(env),
        }

    return Case(one_pass, result, env.close)


def main() -> None:
    p = bc.parser(__doc__.splitlines()[0])
    p.add_argument("--vector-calls", type=int, help="the vector env's step calls per pass (--steps)")
    p.add_argument("--cases", default=",".join(CASES), help=f"comma-separated ({','.join(CASES)})")
    args = p.parse_args()
    args.vector_calls = args.vector_calls or args.steps
    assert args.steps > 0 and args.repeats > 0 and args.resets > 0
    cases = [c for c in args.cases.split(",") if c]
    unknown = set(cases) - set(CASES)
    assert not unknown, f"unknown cases {sorted(unknown)}"

    import gymnasium
    import legible
    import legible.envs
    from legible import _native

    record = bc.provenance("legible")
    record["versions"] = {"legible": legible.__version__, "gymnasium": gymnasium.__version__}
    record["legible_module"] = os.path.dirname(legible.__file__)
    record["git"] = bc.git_commit(os.path.dirname(os.path.abspath(__file__)))
    record["protocol"] = bc.protocol(
        args, num_envs=N_ENVS, vector_calls=args.vector_calls,
        order="interleaved: every case made and warmed up, then each repeat one pass of every case",
    )

    # Every case is made and warmed up first; then each repeat runs one pass of every case, in
    # the order of --cases, so that a machine whose speed drifts over the run (these VMs' does,
    # by a third within minutes) moves every case alike instead of whichever ran last.
    made: Dict[str, Case] = {}
    for case in cases:
        if case in ("one_env", "make"):
            env = legible.envs.TwoBlock() if case == "one_env" else gymnasium.make("legible/TwoBlock-v0")
            made[case] = single_case(
                env.step,
                lambda s, env=env: env.reset(seed=s),
                env.reset if case == "one_env" else None,  # unseeded: from env.np_random
                args,
            )
            made[case].close = env.close
            made[case].label = str(env)
        elif case == "native":
            env = _native.TwoBlockEnv(2)
            made[case] = single_case(env.step, env.reset, lambda env=env: env.reset(0), args)
            made[case].label = repr(env)
        elif case == "rust_loop":
            made[case] = rust_loop_case(args)
        else:
            made[case] = vector_case(int(case[-1]), args)
    for _ in range(args.repeats):
        for case in cases:
            made[case].one_pass()
    results: Dict[str, Any] = {}
    for case in cases:
        results[case] = made[case].result()
        if hasattr(made[case], "label"):
            results[case]["env"] = made[case].label
        made[case].close()
    if {"one_env", "make", "native", "rust_loop"} & set(cases):
        record["single_env_physics"] = physics_share(args)
    record["results"] = results
    bc.finish(record, args.out)


if __name__ == "__main__":
    main()
