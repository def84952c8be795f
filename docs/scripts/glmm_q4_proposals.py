#!/usr/bin/env python3
"""Issue 14, question 4: GLMM's number of proposals N, from a finished sweep's `sweep_summary.json`
(`configs/sweeps/glmm_q4_proposals.toml`: one configuration whose runs roll GLMM out at the default
N = 64 and at every `other_proposal_counts` N, on the same trained models and start states).

Prints, per N: success, Eq. 8 and Dragan legibility (mean ± half width of the 95 % t interval over
seeds), and GLMM(N) − VAE / − G-VAE on both measures with the Wilcoxon p over seeds and the pooled
Welch p (the sweep's own tests); the VAE and G-VAE rows for reference. Draws success and both
legibility measures against N (FIGURE_STEM.svg / .png).

usage: python3 docs/scripts/glmm_q4_proposals.py SWEEP_DIR [FIGURE_STEM] [DEFAULT_N]
  (FIGURE_STEM default SWEEP_DIR/q4_proposals; DEFAULT_N default 64, the study's n_proposals)
"""
import sys

from common import cell, figure_stem, print_table, pyplot, save_figure, sweep_summary
from common import metric as sweep_metric


def metric(c, name, m):
    return sweep_metric(c, f"algorithms.{name}.{m}")


def test_cell(tests, a, b, metric_name):
    t = tests.get((a, b, metric_name))
    if not t:
        return "n/a"
    md = t["mean_difference"]
    h = md["ci"]["half_width"] if md.get("ci") else None
    w = t["wilcoxon"]["p_value"] if t.get("wilcoxon") else None
    pw = t["pooled_welch"]["p_value"] if t.get("pooled_welch") else None
    d = f"{md['mean']:+.3f}" + ("" if h is None else f" ± {h:.3f}")
    ws = "n/a" if w is None else f"{w:.3g}"
    ps = "n/a" if pw is None else f"{pw:.2g}"
    return f"{d} (W {ws}, Welch {ps})"


def main():
    sweep_dir = sys.argv[1]
    stem = figure_stem(sweep_dir, sys.argv[2] if len(sys.argv) > 2 else None, "q4_proposals")
    default_n = int(sys.argv[3]) if len(sys.argv) > 3 else 64
    s = sweep_summary(sweep_dir)
    (c,) = s["configurations"]
    tests = {(t["a"], t["b"], t["metric"]): t for t in s["tests"] if t["config_id"] == c["id"]}
    names = {default_n: "GLMM"}
    for k in c["metrics"]:
        if k.startswith("algorithms.GLMM (N=") and k.endswith(".success_rate"):
            name = k[len("algorithms."):-len(".success_rate")]
            names[int(name[len("GLMM (N="):-1])] = name
    ns = sorted(names)
    print(f"configuration {c['id']}, seeds {c['seeds']}")
    print()
    rows = []
    for ref in ["VAE", "G-VAE"]:
        rows.append(
            [ref, cell(metric(c, ref, "success_rate")), cell(metric(c, ref, "legibility_mean")),
             cell(metric(c, ref, "posterior_legibility_mean")), "", "", "", ""]
        )
    for n in ns:
        a = names[n]
        label = f"GLMM, N = {n}" + (" (default)" if n == default_n else "")
        rows.append(
            [label, cell(metric(c, a, "success_rate")), cell(metric(c, a, "legibility_mean")),
             cell(metric(c, a, "posterior_legibility_mean")),
             test_cell(tests, a, "VAE", "legibility_mean"), test_cell(tests, a, "G-VAE", "legibility_mean"),
             test_cell(tests, a, "VAE", "posterior_legibility_mean"),
             test_cell(tests, a, "G-VAE", "posterior_legibility_mean")]
        )
    print_table(
        ["algorithm", "success", "Eq. 8", "Dragan P(g*|ξ)", "Eq. 8: − VAE", "Eq. 8: − G-VAE", "Dragan: − VAE",
         "Dragan: − G-VAE"],
        rows,
    )
    print()
    print("mean ± half width of the 95 % t interval over seeds; differences are per-seed means ± CI with the "
          "Wilcoxon signed-rank p over seeds (W, exact) and the pooled Welch p over every successful rollout.")

    plt = pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, (m, label) in zip(
        axes,
        [("success_rate", "success rate"), ("legibility_mean", "Eq. 8 legibility"),
         ("posterior_legibility_mean", "Dragan legibility")],
    ):
        ys = [metric(c, names[n], m) for n in ns]
        ax.errorbar(ns, [y[0] for y in ys], yerr=[y[1] or 0 for y in ys], fmt="o-", color="tab:blue",
                    capsize=4, label="GLMM")
        for ref, col in [("VAE", "tab:red"), ("G-VAE", "tab:green")]:
            mv, hv = metric(c, ref, m)
            if mv is not None:
                ax.axhline(mv, color=col, lw=1, label=ref)
                if hv:
                    ax.axhspan(mv - hv, mv + hv, color=col, alpha=0.12)
        ax.set_xscale("log", base=2)
        ax.set_xticks(ns)
        ax.set_xticklabels([str(n) for n in ns])
        ax.set_xlabel("proposals per step N")
        ax.set_ylabel(f"{label} (mean ± 95 % CI over seeds)")
        ax.legend(fontsize=8)
    fig.suptitle(f"GLMM against the number of proposals ({len(c['seeds'])} seeds; baselines as bands)")
    fig.tight_layout()
    save_figure(fig, stem)


if __name__ == "__main__":
    main()
