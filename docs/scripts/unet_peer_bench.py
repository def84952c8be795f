#!/usr/bin/env python3
"""Peer-side speed benchmark for issue 31: diffusion_policy's ``ConditionalUnet1D`` in PyTorch.

What it measures, on CPU with ONE thread (intra- and inter-op), for each width preset:

  (a) training steps per second: one DDPM step (cosine ``squaredcos_cap_v2`` schedule,
      K = 20, epsilon prediction, batch 100) = forward, MSE loss, backward, Adam (lr 1e-3)
      and an EMA update (decay 0.999) of a copy of the weights;
  (b) milliseconds per action: one DDIM-10 plan (timesteps 18, 16, ..., 0; eta = 0;
      x0 clipped to [-1, 1], epsilon recomputed from the clipped x0 as our Rust sampler
      does) for N = 1 sample, unguided and with classifier guidance (w = 1) by a
      noise-aware classifier built from the same architecture's encoder half
      (step encoder + down + mid modules, mean over time, a Linear head).

Dims are ours, not the peer's defaults: action_dim A = 4, observation 29 per step,
obs horizon To = 2, horizon H = 16, 2 goals; the denoiser's global cond is the 58-wide
observation history plus a 3-wide goal one-hot (2 goals + a "no goal" token) = 61; the
classifier's global cond is the observation history alone (58).

The peer's code is NOT vendored. Point the script at it:

  * ``--peer-git GITDIR [--peer-rev REV]``: a (bare) git clone of
    real-stanford/diffusion_policy; the three files are read with ``git show`` into a
    temporary package tree at run time and deleted at exit; or
  * ``--peer-src DIR``: a checkout root (with ``diffusion_policy/model/diffusion/``) or a
    flat directory holding ``conditional_unet1d.py``, ``conv1d_components.py`` and
    ``positional_embedding.py`` (add ``--peer-sha`` to record which commit it is).

Only those three files are needed (they import torch and einops, and each other under
``diffusion_policy.model.diffusion``); they are copied under a temporary
``diffusion_policy/model/diffusion/`` tree with empty ``__init__.py`` files, so the peer
package's own ``__init__`` (and its heavier dependencies) is never imported.

Dependencies: Python >= 3.9, torch, einops (the peer's code imports it); nothing else.

Run (from any directory):

  python unet_peer_bench.py --peer-git /path/to/diffusion_policy/.git > peer_run.json
  python unet_peer_bench.py --peer-git REPO --widths 32-64 --sanity   # one width + checks

Width presets (``--widths``, comma-separated; default all three): ``32-64`` (D = [32, 64],
E = 32, our default), ``32-64-128`` (E = 32), ``64-128-256`` (E = 64); any other
``a-b-c`` is accepted with ``@E`` for the step-embedding width (e.g. ``16-32-64@32``).

Output: one JSON object on stdout (progress goes to stderr): CPU model and ISA flags,
torch version and thread settings, the peer commit, the load average before and after
(and around each timed block), and per width: parameter counts (denoiser, classifier),
train steps/s (median, IQR, n), ms per plan unguided and guided (median, IQR, n) and
plans/s.  Keep the machine otherwise idle; each timed block is short (seconds to a
minute at the defaults).
"""

from __future__ import annotations

import argparse
import copy
import importlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

# ---------------------------------------------------------------------------------------
# Problem dimensions (ours)
# ---------------------------------------------------------------------------------------
ACTION_DIM = 4  # A
OBS_DIM = 29  # per observation step
OBS_STEPS = 2  # To
HORIZON = 16  # H
N_GOALS = 2
OBS_HIST = OBS_STEPS * OBS_DIM  # 58: the classifier's global cond
GLOBAL_COND = OBS_HIST + N_GOALS + 1  # 61: obs history + goal one-hot with a "no goal" token
K_TRAIN = 20  # diffusion train steps
BATCH = 100
DDIM_STEPS = 10
KERNEL = 5
N_GROUPS = 8
LR = 1e-3
EMA_DECAY = 0.999
CG_WEIGHT = 1.0

PRESETS = {
    "32-64": ([32, 64], 32),
    "32-64-128": ([32, 64, 128], 32),
    "64-128-256": ([64, 128, 256], 64),
}
PEER_FILES = ("conditional_unet1d.py", "conv1d_components.py", "positional_embedding.py")
PEER_PKG = ("diffusion_policy", "model", "diffusion")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def load():
    return [round(x, 2) for x in os.getloadavg()]


# ---------------------------------------------------------------------------------------
# Loading the peer's code without vendoring it
# ---------------------------------------------------------------------------------------
def git(gitdir, *args):
    return subprocess.run(
        ["git", "--git-dir", gitdir, *args], check=True, capture_output=True
    ).stdout


def stage_peer(args, tmp):
    """Copies the three peer files into tmp/diffusion_policy/model/diffusion/ and returns
    (the commit SHA or None, a source description)."""
    pkg = os.path.join(tmp, *PEER_PKG)
    os.makedirs(pkg)
    for i in range(1, len(PEER_PKG) + 1):
        open(os.path.join(tmp, *PEER_PKG[:i], "__init__.py"), "w").close()
    if args.peer_git:
        sha = git(args.peer_git, "rev-parse", args.peer_rev + "^{commit}").decode().strip()
        for f in PEER_FILES:
            blob = git(args.peer_git, "show", f"{sha}:{'/'.join(PEER_PKG)}/{f}")
            with open(os.path.join(pkg, f), "wb") as fh:
                fh.write(blob)
        return sha, f"git {args.peer_git} @ {sha}"
    src = args.peer_src
    nested = os.path.join(src, *PEER_PKG)
    base = nested if os.path.isfile(os.path.join(nested, PEER_FILES[0])) else src
    for f in PEER_FILES:
        shutil.copyfile(os.path.join(base, f), os.path.join(pkg, f))
    sha = args.peer_sha
    if sha is None:
        try:
            sha = subprocess.run(
                ["git", "-C", src, "rev-parse", "HEAD"], check=True, capture_output=True
            ).stdout.decode().strip()
        except (OSError, subprocess.CalledProcessError):
            sha = None
    return sha, f"dir {base}"


def import_peer(tmp):
    sys.path.insert(0, tmp)
    mod = importlib.import_module(".".join(PEER_PKG) + ".conditional_unet1d")
    # The three modules must come from the staged copies, not from an installed package.
    assert os.path.realpath(mod.__file__).startswith(os.path.realpath(tmp)), mod.__file__
    return mod


# ---------------------------------------------------------------------------------------
# Schedule, classifier, DDIM
# ---------------------------------------------------------------------------------------
def cosine_alpha_bar(k_train, s=0.008, max_beta=0.999):
    """squaredcos_cap_v2 (Nichol & Dhariwal 2021): f(t) = cos^2(((t/K + s)/(1 + s)) pi/2),
    beta_i = min(1 - f(i+1)/f(i), max_beta), alpha_bar_k = prod_{i<=k} (1 - beta_i).
    Computed in float64, returned as float64 (cast where used)."""
    f = lambda t: math.cos((t / k_train + s) / (1 + s) * math.pi / 2) ** 2
    betas = torch.tensor(
        [min(1 - f(i + 1) / f(i), max_beta) for i in range(k_train)], dtype=torch.float64
    )
    return torch.cumprod(1 - betas, 0)


def ddim_timesteps(k_train, steps):
    """diffusers' "leading" spacing, high to low: r = K // S, k = (S-1) r, ..., r, 0."""
    r = k_train // steps
    return [i * r for i in range(steps)][::-1]


class NoiseAwareClassifier(nn.Module):
    """Our design (the peer has none): the encoder half of a ConditionalUnet1D whose global
    cond is the observation history (58), i.e. its step encoder, down and mid modules
    (FiLM cond = step feature (+) obs history), then a mean over time and a Linear to the
    goal logits. The U-Net's up modules and final conv are dropped (not counted)."""

    def __init__(self, unet_cls, down_dims, embed_dim):
        super().__init__()
        net = unet_cls(
            input_dim=ACTION_DIM,
            global_cond_dim=OBS_HIST,
            diffusion_step_embed_dim=embed_dim,
            down_dims=down_dims,
            kernel_size=KERNEL,
            n_groups=N_GROUPS,
            cond_predict_scale=True,
        )
        self.diffusion_step_encoder = net.diffusion_step_encoder
        self.down_modules = net.down_modules
        self.mid_modules = net.mid_modules
        self.head = nn.Linear(down_dims[-1], N_GOALS)

    def forward(self, x, k, obs_hist):
        # x: (B, H, A), k: (B,) long, obs_hist: (B, 58) -> logits (B, n_goals)
        x = x.transpose(1, 2)
        cond = torch.cat([self.diffusion_step_encoder(k), obs_hist], dim=-1)
        for resnet, resnet2, downsample in self.down_modules:
            x = downsample(resnet2(resnet(x, cond), cond))
        for mid in self.mid_modules:
            x = mid(x, cond)
        return self.head(x.mean(dim=-1))


def ddim_plan(net, clf, alpha_bar, timesteps, global_cond, obs_hist, goal, x, weight):
    """One DDIM plan (eta = 0) from x = x_K ~ N(0, I) (N, H, A). With clf: classifier
    guidance, eps <- eps - sqrt(1 - alpha_bar_k) w grad_x log softmax(clf(x, k, obs))[goal]."""
    n = x.shape[0]
    for i, k in enumerate(timesteps):
        a = alpha_bar[k]
        a_prev = alpha_bar[timesteps[i + 1]] if i + 1 < len(timesteps) else 1.0
        sa, s1a = math.sqrt(a), math.sqrt(1 - a)
        kk = torch.full((n,), k, dtype=torch.long)
        with torch.no_grad():
            eps = net(x, kk, global_cond=global_cond)
        if clf is not None:
            with torch.enable_grad():
                xg = x.detach().requires_grad_(True)
                lp = F.log_softmax(clf(xg, kk, obs_hist), dim=-1)[:, goal].sum()
                (grad,) = torch.autograd.grad(lp, xg)
            eps = eps - s1a * weight * grad
        with torch.no_grad():
            x0 = (x - s1a * eps) / sa
            x0c = x0.clamp(-1.0, 1.0)
            eps = (x - sa * x0c) / s1a  # recomputed from the clipped x0 (as our sampler)
            x = math.sqrt(a_prev) * x0c + math.sqrt(1 - a_prev) * eps
    return x


# ---------------------------------------------------------------------------------------
# Timing helpers
# ---------------------------------------------------------------------------------------
def summary(times_s):
    """Median and inter-quartile range of per-iteration times (s) as rates and ms."""
    rates = [1.0 / t for t in times_s]
    ms = [1e3 * t for t in times_s]
    q_r = statistics.quantiles(rates, n=4)
    q_m = statistics.quantiles(ms, n=4)
    return {
        "n": len(times_s),
        "median_per_s": round(statistics.median(rates), 3),
        "iqr_per_s": [round(q_r[0], 3), round(q_r[2], 3)],
        "median_ms": round(statistics.median(ms), 3),
        "iqr_ms": [round(q_m[0], 3), round(q_m[2], 3)],
        "mean_ms": round(statistics.fmean(ms), 3),
        "min_ms": round(min(ms), 3),  # the least-disturbed iteration (shared machines)
    }


def n_params(m):
    return sum(p.numel() for p in m.parameters())


def make_net(unet_cls, down_dims, embed_dim):
    return unet_cls(
        input_dim=ACTION_DIM,
        global_cond_dim=GLOBAL_COND,
        diffusion_step_embed_dim=embed_dim,
        down_dims=down_dims,
        kernel_size=KERNEL,
        n_groups=N_GROUPS,
        cond_predict_scale=True,
    )


def bench_width(unet_cls, name, down_dims, embed_dim, args):
    torch.manual_seed(args.seed)
    net = make_net(unet_cls, down_dims, embed_dim)
    clf = NoiseAwareClassifier(unet_cls, down_dims, embed_dim)
    ab = cosine_alpha_bar(K_TRAIN)
    ab32 = ab.to(torch.float32)
    out = {
        "down_dims": down_dims,
        "diffusion_step_embed_dim": embed_dim,
        "params": n_params(net),
        "clf_params": n_params(clf),
    }
    # Structure facts our Rust port must reproduce (see the report of issue 31): every up
    # level upsamples, only len(D) - 1 skips are concatenated (h[0] is never used), and the
    # final Conv1dBlock's GroupNorm uses its default 8 groups whatever n_groups is.
    out["structure"] = {
        "down_levels": len(net.down_modules),
        "up_levels": len(net.up_modules),
        "up_levels_that_upsample": sum(not isinstance(m[2], nn.Identity) for m in net.up_modules),
        "final_groupnorm_groups": net.final_conv[0].block[1].num_groups,
    }
    log(f"[{name}] params {out['params']}  clf params {out['clf_params']}  {out['structure']}")

    # Shape check (always): (B, H, A) in and out.
    with torch.no_grad():
        y = net(torch.zeros(3, HORIZON, ACTION_DIM), torch.zeros(3, dtype=torch.long),
                global_cond=torch.zeros(3, GLOBAL_COND))
        assert tuple(y.shape) == (3, HORIZON, ACTION_DIM), y.shape
        lg = clf(torch.zeros(3, HORIZON, ACTION_DIM), torch.zeros(3, dtype=torch.long),
                 torch.zeros(3, OBS_HIST))
        assert tuple(lg.shape) == (3, N_GOALS), lg.shape

    # ---- (a) training steps --------------------------------------------------------------
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=LR)
    ema = copy.deepcopy(net).requires_grad_(False)
    ema_p, net_p = list(ema.parameters()), list(net.parameters())

    def batch():
        x0 = torch.rand(BATCH, HORIZON, ACTION_DIM) * 2 - 1
        gc = torch.randn(BATCH, GLOBAL_COND)
        k = torch.randint(0, K_TRAIN, (BATCH,))
        eps = torch.randn_like(x0)
        return x0, gc, k, eps

    def train_step(x0, gc, k, eps):
        a = ab32[k].view(-1, 1, 1)
        xk = a.sqrt() * x0 + (1 - a).sqrt() * eps
        loss = F.mse_loss(net(xk, k, global_cond=gc), eps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(ema_p, net_p, 1.0 - EMA_DECAY)
        return loss.item()

    if args.sanity:
        fixed = batch()
        losses = [train_step(*fixed) for _ in range(args.sanity_steps)]
        first, last = statistics.fmean(losses[:10]), statistics.fmean(losses[-10:])
        out["sanity"] = {
            "fixed_batch_steps": args.sanity_steps,
            "loss_first10_mean": round(first, 5),
            "loss_last10_mean": round(last, 5),
            "decreased": last < first,
        }
        log(f"[{name}] sanity: loss {first:.4f} -> {last:.4f} over {args.sanity_steps} steps")
        assert last < first, "loss did not decrease on a fixed batch"
        # Fresh weights and optimiser for the timing, so it starts from the same state.
        torch.manual_seed(args.seed)
        net = make_net(unet_cls, down_dims, embed_dim)
        net.train()
        opt = torch.optim.Adam(net.parameters(), lr=LR)
        ema = copy.deepcopy(net).requires_grad_(False)
        ema_p, net_p = list(ema.parameters()), list(net.parameters())

    for _ in range(args.warmup):
        train_step(*batch())
    load0 = load()
    times = []
    for _ in range(args.train_steps):
        b = batch()  # data drawn outside the timed region
        t0 = time.perf_counter()
        train_step(*b)
        times.append(time.perf_counter() - t0)
    out["train"] = {**summary(times), "load_before": load0, "load_after": load()}
    log(f"[{name}] train {out['train']['median_per_s']:.2f} steps/s "
        f"(IQR {out['train']['iqr_per_s']}), load {load0} -> {out['train']['load_after']}")

    # ---- (b) acting: one DDIM-10 plan per action, N = 1 ---------------------------------
    net.eval()
    clf.eval()
    clf.requires_grad_(False)  # only the gradient w.r.t. x is needed
    ts = ddim_timesteps(K_TRAIN, DDIM_STEPS)
    abl = ab.tolist()
    obs_hist = torch.randn(1, OBS_HIST)
    goal = 1
    onehot = torch.zeros(1, N_GOALS + 1)
    onehot[0, goal] = 1.0
    gcond = torch.cat([obs_hist, onehot], dim=-1)

    for label, c in (("unguided", None), ("cg", clf)):
        for _ in range(args.act_warmup):
            ddim_plan(net, c, abl, ts, gcond, obs_hist, goal,
                      torch.randn(1, HORIZON, ACTION_DIM), CG_WEIGHT)
        load0 = load()
        times = []
        for _ in range(args.acts):
            x = torch.randn(1, HORIZON, ACTION_DIM)
            t0 = time.perf_counter()
            a = ddim_plan(net, c, abl, ts, gcond, obs_hist, goal, x, CG_WEIGHT)
            times.append(time.perf_counter() - t0)
        assert tuple(a.shape) == (1, HORIZON, ACTION_DIM) and bool(a.abs().le(1.0 + 1e-5).all())
        s = summary(times)
        out[f"act_{label}"] = {
            "ms_per_plan_median": s["median_ms"],
            "ms_per_plan_iqr": s["iqr_ms"],
            "ms_per_plan_mean": s["mean_ms"],
            "ms_per_plan_min": s["min_ms"],
            "plans_per_s_median": s["median_per_s"],
            "n": s["n"],
            "load_before": load0,
            "load_after": load(),
        }
        log(f"[{name}] act {label}: {s['median_ms']:.3f} ms/plan (IQR {s['iqr_ms']}), "
            f"load {load0} -> {out[f'act_{label}']['load_after']}")
    return out


# ---------------------------------------------------------------------------------------
# Machine description
# ---------------------------------------------------------------------------------------
def cpu_info():
    model, flags = platform.processor() or "unknown", set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                key, _, val = line.partition(":")
                key = key.strip()
                if key == "model name" and model in ("unknown", "", "x86_64"):
                    model = val.strip()
                elif key == "flags" and not flags:
                    flags = set(val.split())
    except OSError:
        pass
    isa = {f: f in flags for f in ("avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl",
                                   "avx512_vnni", "avx512_bf16", "amx_tile")}
    return model, isa


def parse_widths(spec):
    res = []
    for w in spec.split(","):
        w = w.strip()
        if w in PRESETS:
            res.append((w, *PRESETS[w]))
            continue
        dims, _, e = w.partition("@")
        d = [int(v) for v in dims.split("-")]
        res.append((w, d, int(e) if e else 32))
    return res


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--peer-git", metavar="GITDIR",
                     help="git dir of real-stanford/diffusion_policy (bare is fine)")
    src.add_argument("--peer-src", metavar="DIR",
                     help="checkout root or a flat directory with the three peer files")
    p.add_argument("--peer-rev", default="HEAD", help="revision for --peer-git (HEAD)")
    p.add_argument("--peer-sha", default=None, help="commit to record for --peer-src")
    p.add_argument("--widths", default=",".join(PRESETS),
                   help="comma-separated presets, default: " + ",".join(PRESETS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--warmup", type=int, default=10, help="untimed train steps (10)")
    p.add_argument("--train-steps", type=int, default=100, help="timed train steps (100)")
    p.add_argument("--act-warmup", type=int, default=10, help="untimed plans (10)")
    p.add_argument("--acts", type=int, default=200, help="timed plans per mode (200)")
    p.add_argument("--sanity", action="store_true",
                   help="also check that the loss decreases on a fixed batch")
    p.add_argument("--sanity-steps", type=int, default=200)
    args = p.parse_args()
    if args.train_steps < 4 or args.acts < 4:
        p.error("need at least 4 timed iterations for quartiles")

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    torch.manual_seed(args.seed)

    load_start = load()
    tmp = tempfile.mkdtemp(prefix="unet_peer_")
    try:
        sha, where = stage_peer(args, tmp)
        peer = import_peer(tmp)
        model, isa = cpu_info()
        par = torch.__config__.parallel_info()
        def par_line(key):  # e.g. "\tat::get_num_threads() : 1"
            return next((ln.rsplit(":", 1)[1].strip() for ln in par.splitlines()
                         if key in ln), None)

        threads = par_line("at::get_num_threads()")
        interop = par_line("at::get_num_interop_threads()")
        result = {
            "bench": "unet_peer_bench",
            "cpu_model": model,
            "isa": isa,
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "logical_cpus": os.cpu_count(),
            "nice": os.nice(0),
            "python": platform.python_version(),
            "torch": torch.__version__,
            "einops": importlib.import_module("einops").__version__,
            "torch_num_threads": threads,
            "torch_num_interop_threads": interop,
            "torch_parallel_backend": par_line("ATen parallel backend"),
            "torch_omp_max_threads": par_line("omp_get_max_threads()"),
            "peer": {"repo": "real-stanford/diffusion_policy", "commit": sha, "source": where},
            "dims": {"action_dim": ACTION_DIM, "obs_dim": OBS_DIM, "obs_steps": OBS_STEPS,
                     "horizon": HORIZON, "n_goals": N_GOALS, "global_cond_dim": GLOBAL_COND,
                     "clf_global_cond_dim": OBS_HIST, "k_train": K_TRAIN, "batch": BATCH,
                     "ddim_steps": DDIM_STEPS,
                     "ddim_timesteps": ddim_timesteps(K_TRAIN, DDIM_STEPS),
                     "kernel_size": KERNEL, "n_groups": N_GROUPS, "cond_predict_scale": True,
                     "lr": LR, "ema_decay": EMA_DECAY, "cg_weight": CG_WEIGHT,
                     "act_samples": 1},
            "load_before": load_start,
            "widths": {},
        }
        for name, d, e in parse_widths(args.widths):
            result["widths"][name] = bench_width(peer.ConditionalUnet1D, name, d, e, args)
        result["load_after"] = load()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
