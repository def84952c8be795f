#!/usr/bin/env python3
"""Issue 31: the U-Net candidates' checkpoint evaluations, from their runs' `summary.json` (the
records `sweep export` commits): what the rule's reading is made of, and whether the budget ended
while the U-Net was still improving. A description beside the gate, not a reading of it: the
gate is read from `sweep docs` values in docs/GLMM_STUDY.md.

Prints two tables, each cell the mean ± half width of the 95 % t interval over the candidate's
seeds (the seed is the unit):
  * per candidate, the unguided U-Net's evaluation success (40 evaluation rollouts) at every
    checkpoint epoch, and the paired change from the first checkpoint to the last and from the
    third from the end (epoch 1000 of 1500) to the last, with the number of seeds it rose on;
  * per candidate, the reading (success at the selected checkpoint, the best of the evaluations)
    beside the test success of the same checkpoint (100 test rollouts), for the U-Net and the VAE,
    and the paired selected − test: how much choosing the best evaluation flatters each.
Draws the first table as curves (FIGURE_STEM.svg / .png), with the VAE's reading and the gate
(VAE − .05) as bands.

usage: python3 docs/scripts/unet_evaluations.py FIGURE_STEM SWEEP_DIR...
  (each SWEEP_DIR a candidate's records, e.g. docs/sweeps/glmm_unet_a; its label is the name's
  last letter, upper case)
"""
import os
import sys

from common import cell, load_json, mean_ci, print_table, pyplot, save_figure

UNET = "U-Net denoiser"
GATE = 0.05


def runs(sweep_dir):
    """[(seed, summary)] of every finished run of a sweep's records, by seed (from each run's
    `sweep_run.json`, whatever its folder is called)."""
    root = os.path.join(sweep_dir, "runs")
    out = []
    for name in sorted(os.listdir(root)):
        run, summary = os.path.join(root, name, "sweep_run.json"), os.path.join(root, name, "summary.json")
        if os.path.isfile(run) and os.path.isfile(summary):
            out.append((load_json(run)["run"]["seed"], load_json(summary)))
    if not out:
        sys.exit(f"no finished runs under {root}")
    return sorted(out, key=lambda x: x[0])


def training(summary, model):
    return next(t for t in summary["training"] if t["model"] == model)


def label(sweep_dir):
    return os.path.basename(os.path.normpath(sweep_dir))[-1].upper()


def paired(xs, ys):
    """(mean, half width) of the per-seed y − x, and the number of seeds where it is > 0."""
    d = [y - x for x, y in zip(xs, ys)]
    m, h, _ = mean_ci(d)
    return (m, h), sum(1 for v in d if v > 0)


def signed(mh):
    m, h = mh
    return "n/a" if m is None else f"{m:+.3f}" + ("" if h is None else f" ± {h:.3f}")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    stem, sweeps = sys.argv[1], sys.argv[2:]
    cands = []
    for d in sweeps:
        rs = runs(d)
        epochs = [e["epoch"] for e in training(rs[0][1], UNET)["evaluations"]]
        for seed, s in rs:
            got = [e["epoch"] for e in training(s, UNET)["evaluations"]]
            if got != epochs:
                sys.exit(f"{d}: seed {seed} evaluated the U-Net at epochs {got}, seed {rs[0][0]} at {epochs}")
        curve = [[training(s, UNET)["evaluations"][i]["success_rate"] for _, s in rs] for i in range(len(epochs))]
        cands.append((label(d), [seed for seed, _ in rs], epochs, curve, rs))

    all_epochs = sorted({e for c in cands for e in c[2]})
    print("The unguided U-Net's evaluation success at each checkpoint (40 evaluation rollouts):")
    print()
    rows = []
    for name, seeds, epochs, curve, rs in cands:
        by_epoch = dict(zip(epochs, curve))
        first_last, up = paired(curve[0], curve[-1])
        k = len(epochs) - 3 if len(epochs) >= 3 else 0
        late, late_up = paired(curve[k], curve[-1])
        sel = mean_ci([training(s, UNET)["selected_epoch"] for _, s in rs])
        rows.append(
            [name, str(len(seeds))]
            + [cell(mean_ci(by_epoch[e])) if e in by_epoch else "n/a" for e in all_epochs]
            + [f"{signed(first_last)} ({up} of {len(seeds)})", f"{signed(late)} ({late_up} of {len(seeds)})",
               cell(sel, 0)]
        )
    k_epoch = cands[0][2][len(cands[0][2]) - 3] if len(cands[0][2]) >= 3 else cands[0][2][0]
    print_table(
        ["candidate", "seeds"] + [f"epoch {e}" for e in all_epochs]
        + [f"{all_epochs[-1]} − {all_epochs[0]} (rose on)", f"{all_epochs[-1]} − {k_epoch} (rose on)",
           "selected epoch"],
        rows,
    )
    print()
    print("The reading beside the test rollouts of the same checkpoint (100 test rollouts):")
    print()
    rows = []
    for name, seeds, _, _, rs in cands:
        r = []
        for model, alg in [(UNET, "Diffusion"), ("VAE", "VAE")]:
            sel = [training(s, model)["selected_success_rate"] for _, s in rs]
            test = [s["algorithms"][alg]["success_rate"] for _, s in rs]
            gap, _ = paired(test, sel)
            r += [cell(mean_ci(sel)), cell(mean_ci(test)), signed(gap)]
        u_test = [s["algorithms"]["Diffusion"]["success_rate"] for _, s in rs]
        v_test = [s["algorithms"]["VAE"]["success_rate"] for _, s in rs]
        test_gap, ahead = paired(v_test, u_test)
        rows.append([name] + r + [f"{signed(test_gap)} ({ahead} of {len(seeds)})"])
    print_table(
        ["candidate", "U-Net: the reading", "U-Net: test", "U-Net: reading − test", "VAE: the reading",
         "VAE: test", "VAE: reading − test", "test: U-Net − VAE (U-Net ahead on)"],
        rows,
    )
    print()
    print("mean ± half width of the 95 % t interval over seeds; differences are paired per seed.")

    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colours = ["tab:blue", "tab:orange", "tab:purple", "tab:brown"]
    step = (all_epochs[1] - all_epochs[0]) if len(all_epochs) > 1 else 1
    for i, ((name, seeds, epochs, curve, _), col) in enumerate(zip(cands, colours)):
        ys = [mean_ci(c) for c in curve]
        shift = (i - (len(cands) - 1) / 2) * step * 0.06  # side by side, so that the whiskers do not overlap
        ax.errorbar([e + shift for e in epochs], [y[0] for y in ys], yerr=[y[1] or 0 for y in ys], fmt="o-", color=col, capsize=4,
                    label=f"U-Net, candidate {name}")
    vae = [training(s, "VAE")["selected_success_rate"] for _, s in cands[0][4]]
    for name, _, _, _, rs in cands[1:]:
        if [training(s, "VAE")["selected_success_rate"] for _, s in rs] != vae:
            sys.exit(f"candidate {name}'s VAE readings differ from candidate {cands[0][0]}'s: one band cannot show both")
    mv, hv, _ = mean_ci(vae)
    ax.axhline(mv, color="tab:red", lw=1, label="VAE: the reading")
    if hv:
        ax.axhspan(mv - hv, mv + hv, color="tab:red", alpha=0.12)
    ax.axhline(mv - GATE, color="tab:red", lw=1, ls="--", label="the gate (VAE − .05)")
    ax.set_xticks(all_epochs)
    ax.set_xlabel("U-Net denoiser epoch")
    ax.set_ylabel("evaluation success (mean ± 95 % CI over seeds)")
    ax.set_ylim(0.4, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("The U-Net's checkpoint evaluations, per candidate")
    fig.tight_layout()
    save_figure(fig, stem)


if __name__ == "__main__":
    main()
