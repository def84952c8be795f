"""A random agent in legible/TwoBlock-v0 and its vector env: episodes, returns, steps per second.

    python crates/legible-py/examples/random_agent.py --episodes 5 --n-cubes 3
"""

import argparse
import time

import gymnasium
import numpy as np

import legible  # noqa: F401  (registers legible/TwoBlock-v0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--n-cubes", type=int, default=2)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    env = gymnasium.make("legible/TwoBlock-v0", n_cubes=args.n_cubes, horizon=args.horizon)
    env.action_space.seed(args.seed)
    steps, t0 = 0, time.perf_counter()
    for ep in range(args.episodes):
        obs, info = env.reset(seed=args.seed + ep)
        ret, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, info = env.step(env.action_space.sample())
            ret += r
            steps += 1
            done = terminated or truncated
        print(f"episode {ep}: {info['step']} steps, return {ret}, success {info['success']}, "
              f"failure {info['failure']}, cubeA at {np.round(obs['cubeA_pos'], 3)}")
    print(f"one env: {steps / (time.perf_counter() - t0):.0f} steps/s")

    vec = gymnasium.make_vec("legible/TwoBlock-v0", num_envs=args.num_envs,
                             n_cubes=args.n_cubes, horizon=args.horizon)
    vec.action_space.seed(args.seed)
    vec.reset(seed=args.seed)
    n, t0 = 50, time.perf_counter()
    for _ in range(n):
        vec.step(vec.action_space.sample())
    print(f"vector of {args.num_envs}: {n * args.num_envs / (time.perf_counter() - t0):.0f} steps/s")
    vec.close()
    env.close()


if __name__ == "__main__":
    main()
