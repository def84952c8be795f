"""Busch's optimiser with your own cost: PI^BB over the viapoint policy θ = (r, α) of a reach to
the red button, the path IK'd and played in the button scene; the cost here is the jerk cost plus
a penalty for pressing late or the wrong button (replace `my_cost` with yours: a robot, a person).

    python crates/legible-py/examples/pibb_own_cost.py --updates 10
"""

import argparse

import numpy as np

from legible import metrics
from legible.envs import ButtonScene
from legible.pibb import PiBB
from legible.viapoint import ViapointPolicy, jerk_cost

DT = 0.01


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    scene = ButtonScene()
    red, yellow = scene.button_position(0), scene.button_position(1)
    policy = ViapointPolicy(scene.home_tcp, red, 1.5)
    observer = metrics.GoalPosterior(np.stack([red, yellow]), beta=50.0)

    def rollout(theta):
        tr = policy.sample(theta, DT)
        q, ik = scene.task_path_to_joints(tr["times"], tr["positions"])
        return tr, scene.play(tr["times"], q)

    def my_cost(theta) -> float:
        tr, r = rollout(theta)
        if r["pressed"] != 0:
            return 1e3  # no press, or the wrong button
        legibility = observer.legibility(tr["times"], r["tcp"], 0)
        return 1e-3 * jerk_cost(tr["positions"], DT) - legibility + r["t_robot"]

    opt = PiBB([0.0, 0.0], sigma0=0.01, lam=0.9, seed=args.seed)
    report = opt.minimize(my_cost, args.updates)
    for u, c in enumerate(report["mean_costs"]):
        print(f"update {u}: cost of the mean {c:.4f}")
    theta = report["best_theta"]
    tr, r = rollout(theta)
    print(f"best theta {np.round(theta, 4)}: cost {report['best_cost']:.4f}, pressed "
          f"{['red', 'yellow'][r['pressed']]} at T_robot = {r['t_robot']:.3f} s, legibility "
          f"{observer.legibility(tr['times'], r['tcp'], 0):.3f}")


if __name__ == "__main__":
    main()
