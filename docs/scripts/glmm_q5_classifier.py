#!/usr/bin/env python3
"""Issue 14, question 5: the legibility classifier on the held-out demos (mask/valid), over seeds.

Reads a finished sweep folder (or its `sweep export` records): the table (mean ± 95 % t interval over
seeds) comes from the sweep's `sweep_summary.json` (`training.classifier.held_out.*`); the reliability
diagram pools the bins of every seed's `runs/<id>/summary.json` (window counts added, confidence and
accuracy weighted by them).

The classifier trains on the demos alone (its checkpoint is the last epoch's), so question 5's runs are
question 2's (`configs/sweeps/glmm_q5_classifier.toml` reuses them): the committed records are
`docs/sweeps/glmm_q2_kl`, configuration "vae_model.kl_weight=1.0".

usage: python3 docs/scripts/glmm_q5_classifier.py SWEEP_DIR CONFIG_ID [FIGURE_STEM]
  (FIGURE_STEM default: SWEEP_DIR/q5_classifier_reliability; a bare name goes into SWEEP_DIR)
"""
import sys

from common import cell, configuration, figure_stem, metric, print_table, pyplot, run_summaries, save_figure
from common import sweep_summary

P = "training.classifier.held_out."


def main():
    sweep_dir, config_id = sys.argv[1], sys.argv[2]
    stem = figure_stem(sweep_dir, sys.argv[3] if len(sys.argv) > 3 else None, "q5_classifier_reliability")
    c = configuration(sweep_summary(sweep_dir), config_id)
    m = c["metrics"]
    print(f"held-out classifier, configuration {config_id}, seeds {c['seeds']}")
    print()
    rows = [["all", m[P + "overall"]["n"]] + [cell(metric(c, P + k)) for k in
                                               ["overall", "ece", "mean_log_loss", "early_mean_p_target"]]]
    for third in ["early", "middle", "late"]:
        rows.append([f"{third} third of the demo", m[P + third]["n"], cell(metric(c, P + third)), "", "", ""])
    modes = sorted({k[len(P + "by_mode."):].split(".")[0] for k in m if k.startswith(P + "by_mode.")})
    for mode in modes:
        a = f"{P}by_mode.{mode}.accuracy"
        w = m[f"{P}by_mode.{mode}.n_windows"]
        rows.append([f"mode {mode} ({w['mean']:.0f} windows per seed)", m[a]["n"], cell(metric(c, a)), "", "", ""])
    print_table(["windows", "seeds", "accuracy", "ECE", "mean log-loss (nats)", "early mean P(target)"], rows)

    bins = None
    for _, summ in run_summaries(sweep_dir, config_id):
        clf = next(t for t in summ["training"] if t["model"] == "classifier")
        rel = clf["held_out"]["reliability"]
        if bins is None:
            bins = [{"lo": b["lo"], "hi": b["hi"], "n": 0, "conf": 0.0, "acc": 0.0} for b in rel]
        for acc, b in zip(bins, rel):
            if b["n"]:
                acc["n"] += b["n"]
                acc["conf"] += b["n"] * b["mean_confidence"]
                acc["acc"] += b["n"] * b["accuracy"]
    total = sum(b["n"] for b in bins)
    ece = sum(abs(b["acc"] - b["conf"]) for b in bins if b["n"]) / total
    print()
    print_table(
        ["predicted-class probability", "windows (all seeds)", "mean confidence", "accuracy"],
        [[f"{b['lo']:.1f}–{b['hi']:.1f}", b["n"], f"{b['conf'] / b['n']:.3f}", f"{b['acc'] / b['n']:.3f}"]
         for b in bins if b["n"]],
    )
    print()
    print(f"pooled ECE over the seeds' {total} held-out windows: {ece:.4f}")

    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(5.5, 5))
    full = [b for b in bins if b["n"]]
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--", label="perfect calibration")
    ax.plot([b["conf"] / b["n"] for b in full], [b["acc"] / b["n"] for b in full], "o-",
            label=f"classifier, held-out demos ({len(c['seeds'])} seeds)")
    for b in full:
        ax.annotate(str(b["n"]), (b["conf"] / b["n"], b["acc"] / b["n"]), textcoords="offset points",
                    xytext=(4, -10), fontsize=7)
    ax.set_xlabel("predicted probability of the predicted cube")
    ax.set_ylabel("fraction correct")
    ax.set_xlim(0.45, 1.0)
    ax.set_ylim(0.0, 1.02)
    ax.set_title(f"Reliability, pooled ECE {ece:.3f}")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    save_figure(fig, stem)


if __name__ == "__main__":
    main()
