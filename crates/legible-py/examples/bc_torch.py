"""Behaviour cloning in PyTorch on demos the workspace wrote, rolled out in legible/TwoBlock-v0.

The robomimic recipe at a small size: an MLP from the low-dimensional observation and the
commanded cube (one-hot, the demo's ``target``: goal-conditioned, as GLMM's G-VAE) to the action,
trained on the demos' ``train`` split (mean-squared error of the move, binary cross-entropy of
the gripper; see ``Policy``), keeping the epoch of least loss on the ``valid`` split. Then rollouts in the scene the file records (``env_args["env_kwargs"]``) on
reset seeds the demos never used, commanding the cubes in turn, printing the success rate, how
often the lifted cube was the commanded one, and GLMM Eq. 8 (the legibility of each successful
path toward the cube it lifted, normalised over the demos as the GLMM study does)::

    python crates/legible-py/examples/bc_torch.py                 # 280 demos, 40 rollouts
    python crates/legible-py/examples/bc_torch.py --demos demos.hdf5 --epochs 200 --out bc.json

Without ``--demos`` (or when the file does not exist) the demos are made first with
``legible.robomimic.make_demos``. Everything is seeded: the same arguments give the same numbers
on one machine (torch's CPU kernels may differ between CPUs in the last bits).
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time

import gymnasium
import numpy as np
import torch
from torch import nn

import legible  # noqa: F401  (registers legible/TwoBlock-v0)
from legible import metrics, robomimic

# The policy's inputs (robomimic's low-dimensional keys; cube keys are added per cube).
ROBOT_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos")
CUBE_KEYS = ("cube{}_pos", "gripper_to_cube{}")
LETTERS = "ABCDE"


def obs_keys(n_cubes):
    return list(ROBOT_KEYS) + [k.format(L) for L in LETTERS[:n_cubes] for k in CUBE_KEYS]


def stack_obs(obs, keys, target, n_cubes):
    """One observation dict (or a demo's obs dict of (T, d) arrays) and the commanded cube as
    one flat array: the keys' values, then the target's one-hot."""
    parts = [np.asarray(obs[k], dtype=np.float64) for k in keys]
    one_hot = np.zeros(parts[0].shape[:-1] + (n_cubes,))
    one_hot[..., target] = 1.0
    return np.concatenate(parts + [one_hot], axis=-1)


class Policy(nn.Module):
    """obs -> action: an MLP with ReLU on standardised inputs, with two heads: the move
    ``[dx, dy, dz]`` (standardised with the training set's statistics: the demos' moves are a
    few hundredths of the action box, and unscaled the gripper would own the loss), trained with
    mean-squared error, and the gripper as a Bernoulli (logit of "close", trained with binary
    cross-entropy). At the cube the demonstrator waits a while with the fingers open before it
    closes them, so the mean gripper command there is "open"; a sampled one closes at the rate
    the demos do, and once the fingers move the observation says "keep closing"."""

    def __init__(self, obs_dim, hidden, obs_stats, move_stats):
        super().__init__()
        layers, d = [], obs_dim
        for h in hidden:
            layers += [nn.Linear(d, h), nn.ReLU()]
            d = h
        layers.append(nn.Linear(d, 4))
        self.net = nn.Sequential(*layers)
        for name, (mean, std) in (("obs", obs_stats), ("move", move_stats)):
            self.register_buffer(f"{name}_mean", torch.as_tensor(mean, dtype=torch.float32))
            self.register_buffer(f"{name}_std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, obs):
        """(standardised move (B, 3), gripper logit (B,))."""
        out = self.net((obs - self.obs_mean) / self.obs_std)
        return out[:, :3], out[:, 3]

    def loss(self, obs, act):
        move, logit = self(obs)
        close = (act[:, 3] > 0).float()
        target = (act[:, :3] - self.move_mean) / self.move_std
        return (nn.functional.mse_loss(move, target)
                + nn.functional.binary_cross_entropy_with_logits(logit, close))

    def act(self, obs, generator):
        """The action: the mean move, clipped to the box, and a sampled gripper (+1 closes)."""
        move, logit = self(obs)
        move = (move * self.move_std + self.move_mean).clamp(-1.0, 1.0)
        close = torch.rand(logit.shape, generator=generator) < torch.sigmoid(logit)
        return torch.cat([move, torch.where(close, 1.0, -1.0)[:, None]], dim=1)


def load(path, n_cubes):
    ds = robomimic.read(path, n_cubes=n_cubes)
    keys = obs_keys(n_cubes)
    by_name = {d["name"]: d for d in ds["demos"]}
    split = {}
    for name in ("train", "valid"):
        demos = [by_name[n] for n in ds["masks"].get(name, [])]
        if not demos:
            sys.exit(f"{path}: no demos in the {name!r} split")
        split[name] = (
            np.concatenate([stack_obs(d["obs"], keys, d["target"], n_cubes)
                            for d in demos]).astype(np.float32),
            np.concatenate([d["actions"] for d in demos]).astype(np.float32),
        )
    return ds, keys, split


def train(split, hidden, epochs, batch, lr, seed, quiet):
    torch.manual_seed(seed)
    x, y = (torch.from_numpy(a) for a in split["train"])
    xv, yv = (torch.from_numpy(a) for a in split["valid"])
    stats = lambda a: (a.mean(0), a.std(0).clamp_min(1e-6))  # noqa: E731
    policy = Policy(x.shape[1], hidden, stats(x), stats(y[:, :3]))
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    losses, best, best_state = [], math.inf, None
    for epoch in range(1, epochs + 1):
        policy.train()
        total = 0.0
        for idx in torch.randperm(len(x), generator=gen).split(batch):
            loss = policy.loss(x[idx], y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        policy.eval()
        with torch.no_grad():
            valid = policy.loss(xv, yv).item()
        losses.append({"epoch": epoch, "train": total / len(x), "valid": valid})
        if valid < best:
            best, best_state = valid, {k: v.clone() for k, v in policy.state_dict().items()}
        if not quiet and (epoch == 1 or epoch % max(1, epochs // 10) == 0 or epoch == epochs):
            print(f"epoch {epoch:4d}: train loss {total / len(x):.5f}, valid {valid:.5f}",
                  file=sys.stderr)
    policy.load_state_dict(best_state)
    return policy, losses


def rollouts(policy, keys, env_kwargs, n_cubes, n, seed0, quiet):
    env = gymnasium.make("legible/TwoBlock-v0", n_cubes=n_cubes, config=env_kwargs)
    gen = torch.Generator().manual_seed(seed0)
    out = []
    for i in range(n):
        obs, info = env.reset(seed=seed0 + i)
        goals = np.asarray(info["cube_start"])
        target = i % n_cubes
        path, done = [obs["robot0_eef_pos"]], False
        while not done:
            x = stack_obs(obs, keys, target, n_cubes)
            with torch.no_grad():
                a = policy.act(torch.as_tensor(x, dtype=torch.float32)[None], gen)[0]
            obs, _, terminated, truncated, info = env.step(a.numpy().astype(np.float64))
            path.append(obs["robot0_eef_pos"])
            done = terminated or truncated
        out.append({"path": np.asarray(path), "goals": goals, "lifted": info["lifted"],
                    "commanded": target})
        if not quiet:
            print(f"\rrollout {i + 1}/{n}", end="\n" if i + 1 == n else "", file=sys.stderr)
    env.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", help="a robomimic file (made with make_demos when missing)")
    ap.add_argument("--n-demos", type=int, default=280, help="demos to make without --demos")
    ap.add_argument("--n-cubes", type=int, default=2)
    ap.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    ap.add_argument("--epochs", type=int, default=100)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--rollouts", type=int, default=40)
    ap.add_argument("--rollout-seed", type=int, default=1_000_000,
                    help="reset seeds seed, seed+1, ... (the demos' are below 2^32 and drawn)")
    ap.add_argument("--seed", type=int, default=0, help="the demo set's and the training's seed")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--out", help="write the numbers as JSON here")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    t0 = time.perf_counter()
    tmp = None
    path = args.demos
    if path is None or not os.path.exists(path):
        if path is None:
            tmp = tempfile.TemporaryDirectory()
            path = os.path.join(tmp.name, "demos.hdf5")
        r = robomimic.make_demos(path, n=args.n_demos, seed=args.seed, n_cubes=args.n_cubes,
                                 progress=not args.quiet)
        print(f"made {r['demos']} demos ({r['samples']} samples, {r['attempts']} attempts) "
              f"in {time.perf_counter() - t0:.1f} s")
    ds, keys, split = load(path, args.n_cubes)
    print(f"demos: {len(split['train'][0])} train and {len(split['valid'][0])} valid samples, "
          f"obs {split['train'][0].shape[1]}-d ({', '.join(keys)})")

    t1 = time.perf_counter()
    policy, losses = train(split, args.hidden, args.epochs, args.batch, args.lr, args.seed,
                           args.quiet)
    best = min(losses, key=lambda r: r["valid"])
    print(f"trained {args.epochs} epochs in {time.perf_counter() - t1:.1f} s: train loss "
          f"{losses[0]['train']:.5f} -> {losses[-1]['train']:.5f}; best valid "
          f"{best['valid']:.5f} at epoch {best['epoch']} (kept)")

    # Eq. 8 normalised over the demos, as the GLMM study does (global min-max of the raw scores).
    raw = []
    for d in ds["demos"]:
        goals = np.stack([d["obs"][f"cube{L}_pos"][0] for L in LETTERS[:args.n_cubes]])
        raw.append(metrics.distance_legibility(d["obs"]["robot0_eef_pos"], goals, d["target"]))
    normaliser = metrics.Eq8Normaliser.fit_global(raw)

    rolls = rollouts(policy, keys, ds["env_args"]["env_kwargs"], args.n_cubes, args.rollouts,
                     args.rollout_seed, args.quiet)
    s = metrics.summarise_rollouts(rolls, normaliser)
    leg = np.asarray(s["legibility"], dtype=float)
    lifted = [r["lifted"] for r in rolls if r["lifted"] is not None]
    counts = [lifted.count(k) for k in range(args.n_cubes)]
    eq8 = f"{leg.mean():.3f} +- {leg.std(ddof=1) if len(leg) > 1 else 0:.3f}" if len(leg) else "-"
    acc = "-" if s["goal_accuracy"] is None else f"{s['goal_accuracy']:.3f}"
    print("\n| policy | rollouts | success | commanded cube lifted | Eq. 8 (successful, mean +- sd) "
          "| lifted per cube |")
    print("|---|---|---|---|---|---|")
    print(f"| goal-conditioned BC (MLP {'x'.join(map(str, args.hidden))}) | {s['n_rollouts']} | "
          f"{s['success_rate']:.3f} | {acc} | {eq8} | {counts} |")
    print(f"demos' Eq. 8 range (normaliser): raw {min(raw):.4f} .. {max(raw):.4f}")
    if args.out:
        with open(args.out + ".tmp", "w") as f:
            summary = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in s.items()}
            json.dump({"args": vars(args), "losses": losses, "summary": summary,
                       "lifted_per_cube": counts}, f, indent=1)
        os.replace(args.out + ".tmp", args.out)
        print(f"wrote {args.out}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
