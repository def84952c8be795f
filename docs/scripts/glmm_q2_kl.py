#!/usr/bin/env python3
"""Issue 14, question 2: the KL-weight sweep's table and figure, and the rule that picks the default
KL weight, from the sweep's own `sweep_summary.json` (no hand copying).

The rule (docs/GLMM_STUDY.md, fixed before the sweep ran) reads success and proposal diversity only,
never a legibility number:
  S(w) = mean over seeds of the mean success rate of VAE, G-VAE and GLMM;
  D(w) = mean over seeds of diagnostics.proposals.mean_pairwise_path_distance_m;
  collapsed(w) <=> D(w) < 0.5 * max_w D(w);
  default = the non-collapsed w with the highest S(w); within 0.01 in S, the larger w.

usage: python3 docs/scripts/glmm_q2_kl.py SWEEP_DIR [FIGURE_STEM]
  prints the markdown table and the rule's choice; writes FIGURE_STEM.svg and .png
  (default SWEEP_DIR/q2_gap_vs_diversity)
"""
import sys

from common import ALGS, cell, figure_stem, mean_ci, metric, print_table, pyplot, save_figure, sweep_summary

PATH = "vae_model.kl_weight"


def nan(x):
    return float("nan") if x is None else x


def main():
    sweep_dir = sys.argv[1]
    stem = figure_stem(sweep_dir, sys.argv[2] if len(sys.argv) > 2 else None, "q2_gap_vs_diversity")
    s = sweep_summary(sweep_dir)
    rows = []
    for c in s["configurations"]:
        w = c["overrides"][PATH]
        per_seed = []
        for i in range(len(c["seeds"])):
            vals = [c["metrics"][f"algorithms.{a}.success_rate"]["values"][i] for a in ALGS]
            per_seed.append(None if any(v is None for v in vals) else sum(vals) / len(vals))
        tests = {
            (t["metric"], t["b"]): t for t in s["tests"] if t["config_id"] == c["id"]
        }

        def gap(measure):
            t = tests.get((measure, "VAE"))
            if not t:
                return (None, None), None
            md = t["mean_difference"]
            h = md["ci"]["half_width"] if md.get("ci") else None
            p = t["wilcoxon"]["p_value"] if t.get("wilcoxon") else None
            return (md["mean"], h), p

        rows.append(
            {
                "w": w,
                "S": mean_ci(per_seed)[:2],
                "D": metric(c, "diagnostics.proposals.mean_pairwise_path_distance_m"),
                "kl": metric(c, "final_losses.VAE.kl"),
                "success": {a: metric(c, f"algorithms.{a}.success_rate") for a in ALGS},
                "eq8": gap("legibility_mean"),
                "post": gap("posterior_legibility_mean"),
                "n": len(c["seeds"]),
            }
        )
    rows.sort(key=lambda r: -r["w"])

    # the rule: success and diversity only
    d_max = max(r["D"][0] for r in rows)
    for r in rows:
        r["collapsed"] = r["D"][0] < 0.5 * d_max
    ok = [r for r in rows if not r["collapsed"]]
    best = max(r["S"][0] for r in ok)
    chosen = max((r for r in ok if r["S"][0] >= best - 0.01), key=lambda r: r["w"])

    rows_md = []
    for r in rows:
        succ = " / ".join(f"{r['success'][a][0]:.3f}" for a in ALGS)
        pe = "n/a" if r["eq8"][1] is None else f"{r['eq8'][1]:.3g}"
        pp = "n/a" if r["post"][1] is None else f"{r['post'][1]:.3g}"
        rows_md.append(
            [f"{r['w']:g}", r["n"], cell(r["S"]), succ, cell(r["D"], 4), "yes" if r["collapsed"] else "no",
             cell(r["kl"], 4), f"{cell(r['eq8'][0])} ({pe})", f"{cell(r['post'][0])} ({pp})"]
        )
    print_table(
        ["KL weight", "seeds", "success S (mean of 3)", "VAE / G-VAE / GLMM success", "proposal diversity D (m)",
         "collapsed", "VAE KL (nats)", "GLMM − VAE Eq. 8 (Wilcoxon p)", "GLMM − VAE posterior (Wilcoxon p)"],
        rows_md,
    )
    print()
    print(
        f"Rule: collapsed below D = {0.5 * d_max:.4f} m (half the largest, {d_max:.4f} m); highest S "
        f"among the rest {best:.3f}; chosen KL weight {chosen['w']:g} (S {chosen['S'][0]:.3f}, "
        f"D {chosen['D'][0]:.4f} m)."
    )

    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    xs = [r["D"][0] for r in rows]
    xe = [r["D"][1] or 0 for r in rows]
    for key, label, col in [("eq8", "Eq. 8", "tab:blue"), ("post", "Dragan posterior", "tab:orange")]:
        ys = [nan(r[key][0][0]) for r in rows]
        ye = [r[key][0][1] or 0 for r in rows]
        ax[0].errorbar(xs, ys, xerr=xe, yerr=ye, fmt="o", color=col, capsize=3, label=label)
    ax[0].axhline(0, color="grey", lw=0.8)
    ax[0].set_xlabel("proposal diversity D (m, mean pairwise TCP-path distance)")
    ax[0].set_ylabel("GLMM − VAE legibility (per-seed mean ± 95 % CI)")
    ax[0].legend()
    ax[1].errorbar(xs, [r["S"][0] for r in rows], xerr=xe, yerr=[r["S"][1] or 0 for r in rows],
                   fmt="o", color="tab:green", capsize=3)
    ax[1].axvline(0.5 * d_max, color="red", ls="--", lw=0.8, label="collapse threshold")
    ax[1].set_xlabel("proposal diversity D (m)")
    ax[1].set_ylabel("success S (mean of VAE, G-VAE, GLMM)")
    ax[1].legend()
    kx = [max(r["kl"][0] or 1e-6, 1e-6) for r in rows]
    ax[2].errorbar(kx, [nan(r["eq8"][0][0]) for r in rows], yerr=[r["eq8"][0][1] or 0 for r in rows],
                   fmt="o", color="tab:blue", capsize=3)
    ax[2].axhline(0, color="grey", lw=0.8)
    ax[2].set_xscale("log")
    ax[2].set_xlabel("VAE KL term (nats per window, last epoch)")
    ax[2].set_ylabel("GLMM − VAE Eq. 8 legibility")
    for a in ax[:2]:
        for r, x in zip(rows, xs):
            y = r["eq8"][0][0] if a is ax[0] else r["S"][0]
            a.annotate(f"w={r['w']:g}", (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    for r, x in zip(rows, kx):
        ax[2].annotate(f"w={r['w']:g}", (x, r["eq8"][0][0]), textcoords="offset points",
                       xytext=(5, 5), fontsize=8)
    fig.suptitle("GLMM KL-weight sweep (5 seeds each): selection gain and success against diversity")
    fig.tight_layout()
    save_figure(fig, stem)


if __name__ == "__main__":
    main()
