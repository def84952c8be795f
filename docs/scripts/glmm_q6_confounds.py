#!/usr/bin/env python3
"""Issue 14, question 6: Eq. 8 beside its confounds, over seeds.

For one configuration of a finished sweep (or its exported records), reads every seed's
`summary.json` and reports, per comparison (GLMM − VAE, GLMM − G-VAE):
  * Eq. 8 as the paper computes it: difference of the algorithms' mean normalised legibility;
  * the paired comparison (same start state, same cube): mean paired difference and its pairs;
  * the same pairs regressed on their difference in episode length: the difference at equal length
    (the intercept) and the legibility each extra step adds (the slope);
  * Dragan's P(g* | xi) integral (`posterior_legibility_mean`), the second legibility measure.
Each as mean ± half width of the 95 % t interval over seeds, with the Wilcoxon signed-rank p over
seeds (exact, two-sided) of the per-seed values against 0. A second table gives, per algorithm, its
success rate and what Eq. 8 grows with: the correlation of episode length with Eq. 8, the successful episodes' length, the
share that went for the nearer cube and Eq. 8's start and path terms (`diagnostics.target_choice`).

usage: python3 docs/scripts/glmm_q6_confounds.py SWEEP_DIR CONFIG_ID [FIGURE_STEM]
  SWEEP_DIR holds runs/<CONFIG_ID>,seed=<s>[-<hash>]/summary.json (a sweep folder or its `sweep
  export` records; CONFIG_ID as in the folder names, e.g. "scene.cube_xy=__0.0,0.18_,_0.0,-0.18__");
  FIGURE_STEM default SWEEP_DIR/q6_confounds (.svg and .png; a bare name goes into SWEEP_DIR)
"""
import sys

from common import ALGS, figure_stem, mean_ci, print_table, pyplot, run_summaries, save_figure, wilcoxon_p
from common import cell as mh_cell


def cell(xs, digits=3):
    """Mean ± half width of the 95 % t interval of the per-seed values."""
    return mh_cell(mean_ci(xs), digits)


def row_of(rows, name, baseline=None):
    for r in rows:
        if r.get("name") == name and (baseline is None or r.get("baseline") == baseline):
            return r
    return None


def main():
    sweep_dir, config_id = sys.argv[1], sys.argv[2]
    stem = figure_stem(sweep_dir, sys.argv[3] if len(sys.argv) > 3 else None, "q6_confounds")
    runs = run_summaries(sweep_dir, config_id)
    seeds = [s for s, _ in runs]
    print(f"configuration {config_id}, seeds {seeds}")
    print()
    fig_data = {}
    rows = []
    for base in ["VAE", "G-VAE"]:
        eq8, pairs, paired, inter, slope, post = [], [], [], [], [], []
        for _, s in runs:
            a, b = s["algorithms"]["GLMM"], s["algorithms"][base]
            la, lb = a.get("legibility_mean"), b.get("legibility_mean")
            eq8.append(None if la is None or lb is None else la - lb)
            pa, pb = a.get("posterior_legibility_mean"), b.get("posterior_legibility_mean")
            post.append(None if pa is None or pb is None else pa - pb)
            p = row_of(s["diagnostics"]["paired"], "GLMM", base)
            pairs.append(p["n_pairs"] if p else None)
            paired.append(p.get("mean_difference") if p else None)
            la_ = (p or {}).get("length_adjusted") or {}
            inter.append(la_.get("intercept"))
            slope.append(la_.get("slope"))
        cols = [eq8, paired, inter, slope, post]
        fig_data[base] = {"Eq. 8": eq8, "paired": paired, "equal length": inter, "Dragan": post}
        cells = [f"{cell(x, 4 if x is slope else 3)} (p {wilcoxon_p(x)})" for x in cols]
        rows.append([f"GLMM − {base}", cells[0], cell(pairs, 1), cells[1], cells[2], cells[3], cells[4]])
    print_table(
        ["comparison", "Eq. 8 (difference of means)", "paired: pairs per seed", "paired difference",
         "at equal length (intercept)", "per extra step (slope)", "Dragan P(g*|ξ) difference"],
        rows,
    )
    print()
    print("mean ± half width of the 95 % t interval over seeds; p: Wilcoxon signed-rank over seeds "
          "(exact, two-sided) against 0.")
    print()
    rows = []
    for alg in ALGS:
        cols = {k: [] for k in ["success", "eq8", "post", "r", "steps", "near", "start", "path"]}
        for _, s in runs:
            a = s["algorithms"][alg]
            d = s["diagnostics"]
            cols["success"].append(a.get("success_rate"))
            cols["eq8"].append(a.get("legibility_mean"))
            cols["post"].append(a.get("posterior_legibility_mean"))
            cols["steps"].append(a.get("mean_steps_success"))
            lc = row_of(d["length_confound"], alg) or {}
            cols["r"].append(lc.get("r_steps_legibility"))
            tc = row_of(d["target_choice"], alg) or {}
            cols["near"].append(tc.get("nearer_cube_fraction"))
            cols["start"].append(tc.get("start_term_normalised"))
            cols["path"].append(tc.get("path_term_normalised"))
        rows.append(
            [alg, cell(cols["success"]), cell(cols["eq8"]), cell(cols["post"]), cell(cols["r"]), cell(cols["steps"], 1),
             cell(cols["near"]), cell(cols["start"]), cell(cols["path"])]
        )
    print_table(
        ["algorithm", "success", "Eq. 8", "Dragan P(g*|ξ)", "r(length, Eq. 8)", "steps of a success",
         "went for the nearer cube", "Eq. 8 start term", "Eq. 8 path term"],
        rows,
    )

    plt = pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, base in zip(axes, ["VAE", "G-VAE"]):
        for k, (label, xs) in enumerate(fig_data[base].items()):
            vals = [x for x in xs if x is not None]
            ax.scatter([k] * len(vals), vals, color="grey", s=14, zorder=2, label="per seed" if k == 0 else None)
            m, h, _ = mean_ci(vals)
            if m is not None:
                ax.errorbar([k + 0.15], [m], yerr=[h or 0], fmt="o", color="tab:blue", capsize=4, zorder=3,
                            label="mean ± 95 % CI" if k == 0 else None)
        ax.axhline(0, color="black", lw=0.8)
        ax.set_xticks(range(4))
        ax.set_xticklabels(list(fig_data[base].keys()))
        ax.set_title(f"GLMM − {base} ({len(runs)} seeds)")
    axes[0].set_ylabel("legibility difference")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"Eq. 8 beside its confounds: {config_id}")
    fig.tight_layout()
    save_figure(fig, stem)


if __name__ == "__main__":
    main()
