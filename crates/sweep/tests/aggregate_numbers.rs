//! `aggregate` on hand-written GLMM-shaped summaries with known numbers: mean ± 95 % CI over
//! seeds, the per-seed differences, the Wilcoxon test over seeds and the pooled Welch test against
//! scipy; a run without a number for a metric; what is skipped. (The end-to-end path with real
//! study runs is tests/local_resume.rs.)

mod common;

use approx::assert_relative_eq;
use serde_json::json;

fn algo(leg_mean: Option<f64>, rollouts: &[f64]) -> serde_json::Value {
    json!({ "success_rate": 0.5, "legibility_mean": leg_mean, "legibility": rollouts, "failures": { "timeout": 1 } })
}

/// `algo` with the second (Dragan posterior) measure: its per-seed mean and rollout values.
fn with_posterior(mut v: serde_json::Value, mean: f64, values: &[f64]) -> serde_json::Value {
    v["posterior_legibility_mean"] = json!(mean);
    v["posterior_legibility"] = json!(values);
    v
}

#[test]
fn means_cis_and_tests_match_scipy() {
    let tmp = tempfile::tempdir().unwrap();
    let file = common::tiny_sweep(tmp.path(), "t", &[0, 1, 2]);
    let plan =
        sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &tmp.path().join("out")).unwrap();
    assert_eq!(plan.runs().len(), 6);
    let g = [0.40, 0.45, 0.38];
    let v = [0.20, 0.30, 0.25];
    let gv = [0.22, 0.41, 0.30];
    let g_roll: [&[f64]; 3] = [&[0.3, 0.5], &[0.4, 0.5], &[0.38]];
    let v_roll: [&[f64]; 3] = [&[0.2, 0.2], &[0.3, 0.3], &[0.25, 0.1]];
    // the second measure (G-VAE has none: its tests have no pooled items and no seeds)
    let gp = [0.8, 0.7, 0.9];
    let gp_roll: [&[f64]; 3] = [&[0.8, 0.9], &[0.7], &[0.9]];
    let vp_roll: [&[f64]; 3] = [&[0.6, 0.5], &[0.6, 0.7], &[0.55]];
    for (k, run) in plan.runs().iter().enumerate() {
        let i = k % 3; // seed position
        let second = k >= 3;
        let summary = json!({
            "algorithms": {
                "GLMM": with_posterior(algo(Some(g[i]), g_roll[i]), gp[i], gp_roll[i]),
                "VAE": with_posterior(algo(Some(v[i]), v_roll[i]), 0.6, vp_roll[i]),
                // a name with a dot in it (the GLMM OOD variants: "q=0.5")
                "GLMM OOD latent (q=0.5)": algo(Some(0.5), &[0.5, 0.5]),
                // the second configuration's G-VAE has no successes in seed 1
                "G-VAE": algo(if second && i == 1 { None } else { Some(gv[i]) }, &[gv[i], gv[i] + 0.01]),
            },
            // rows named by a key: flattened under their names; pairs and unnamed rows: arrays
            "training": [
                { "model": "VAE", "epochs": 2, "final_losses": [["kl", 0.25]] },
                { "model": "classifier", "epochs": 3, "held_out": { "early": 0.5 + 0.1 * i as f64 } },
            ],
            "rows": [{ "name": "a", "x": 1 }, { "name": "a", "x": 2 }],
            "orderings": { "glmm_most_legible": true },
            "order": ["VAE", "G-VAE", "GLMM"],
            "config": { "n_rollouts": 4, "out_dir": plan.run_dir(run).to_string_lossy() },
            "seed": run.seed,
            "paper": { "x": 1.0 },
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    let s = sweep::aggregate::summarise(&plan).unwrap();
    assert_eq!(s.configurations.len(), 2);
    let c = &s.configurations[0];
    assert_eq!(c.id, "n_proposals=4");
    assert_eq!(c.seeds, [0, 1, 2]);
    // stats.t.interval(0.95, 2, loc=np.mean(g), scale=stats.sem(g)) with g = [0.40, 0.45, 0.38]
    // -> (0.320433141049704, 0.49956685895029596), mean 0.41
    let m = &c.metrics["algorithms.GLMM.legibility_mean"];
    let ci = m.ci.unwrap();
    assert_eq!(m.n, 3);
    assert_relative_eq!(ci.mean, 0.41, max_relative = 1e-14);
    assert_relative_eq!(ci.low, 0.320433141049704, max_relative = 1e-12);
    assert_relative_eq!(ci.high, 0.49956685895029596, max_relative = 1e-12);
    assert_eq!(c.metrics["algorithms.VAE.failures.timeout"].mean, Some(1.0));
    assert_eq!(c.metrics["training.VAE.epochs"].mean, Some(2.0));
    assert_eq!(
        c.metrics["training.classifier.held_out.early"].values,
        [Some(0.5), Some(0.6), Some(0.7)]
    );
    assert!(
        !c.metrics
            .keys()
            .any(|k| k.starts_with("training.VAE.model"))
    );
    // skipped: inputs and arrays and booleans
    for (p, why) in [
        ("config", "input or timing, not a result"),
        ("algorithms.GLMM.legibility", "array"),
        ("orderings.glmm_most_legible", "boolean"),
        ("training.VAE.final_losses", "array"),
        ("rows", "array"),
        ("order", "array"),
    ] {
        assert_eq!(s.skipped.get(p).map(String::as_str), Some(why), "{p}");
    }
    assert!(
        !c.metrics
            .keys()
            .any(|k| k.starts_with("config") || k.starts_with("paper") || k == "seed")
    );
    // the second configuration: G-VAE legibility missing in seed 1
    let m = &s.configurations[1].metrics["algorithms.G-VAE.legibility_mean"];
    assert_eq!(m.values, [Some(0.22), None, Some(0.30)]);
    assert_eq!(m.n, 2);

    // per configuration: Eq. 8 vs VAE, vs G-VAE, then the posterior measure vs VAE (the
    // G-VAE has no posterior measure in these summaries), then success vs VAE and vs G-VAE
    assert_eq!(s.tests.len(), 10);
    let t = &s.tests[0];
    assert_eq!(
        (t.config_id.as_str(), t.a.as_str(), t.b.as_str()),
        ("n_proposals=4", "GLMM", "VAE")
    );
    // d = g - v = [0.2, 0.15, 0.13]; stats.wilcoxon(g, v) -> statistic 0.0, pvalue 0.25 (exact);
    // stats.t.interval(0.95, 2, loc=d.mean(), scale=stats.sem(d)) -> (0.07043314104970401, 0.249566858950296)
    assert_eq!(t.seeds, [0, 1, 2]);
    assert_eq!(t.n_positive, 3);
    assert_relative_eq!(
        t.wilcoxon.as_ref().unwrap().p_value,
        0.25,
        max_relative = 1e-12
    );
    let dci = t.mean_difference.ci.unwrap();
    assert_relative_eq!(dci.mean, 0.16, max_relative = 1e-12);
    assert_relative_eq!(dci.low, 0.07043314104970401, max_relative = 1e-10);
    assert_relative_eq!(dci.high, 0.249566858950296, max_relative = 1e-10);
    // pooled: stats.ttest_ind([0.3,0.5,0.4,0.5,0.38], [0.2,0.2,0.3,0.3,0.25,0.1], equal_var=False)
    // -> statistic 3.8871808990204255, pvalue 0.004445946785046956, df 8.167710444729634
    assert_eq!(t.pooled_n, [5, 6]);
    let w = t.pooled_welch.as_ref().unwrap();
    assert_relative_eq!(w.statistic, 3.8871808990204255, max_relative = 1e-10);
    assert_relative_eq!(w.p_value, 0.004445946785046956, max_relative = 1e-8);
    // the posterior measure, GLMM vs VAE: d = [0.8, 0.7, 0.9] - 0.6 = [0.2, 0.1, 0.3];
    // stats.t.interval(0.95, 2, loc=d.mean(), scale=stats.sem(d)) -> (-0.048413771175033066,
    // 0.4484137711750331); stats.wilcoxon(gp, [0.6]*3) -> p 0.25; pooled
    // stats.ttest_ind([0.8,0.9,0.7,0.9], [0.6,0.5,0.6,0.7,0.55], equal_var=False)
    // -> statistic 4.035164839576604, pvalue 0.00788373488487628
    let t = &s.tests[2];
    assert_eq!(
        (t.metric.as_str(), t.b.as_str(), t.pooled_metric.as_str()),
        ("posterior_legibility_mean", "VAE", "posterior_legibility")
    );
    let dci = t.mean_difference.ci.unwrap();
    assert_relative_eq!(dci.mean, 0.2, max_relative = 1e-12);
    assert_relative_eq!(dci.low, -0.048413771175033066, max_relative = 1e-10);
    assert_relative_eq!(dci.high, 0.4484137711750331, max_relative = 1e-10);
    assert_relative_eq!(
        t.wilcoxon.as_ref().unwrap().p_value,
        0.25,
        max_relative = 1e-12
    );
    assert_eq!(t.pooled_n, [4, 5]);
    let w = t.pooled_welch.as_ref().unwrap();
    assert_relative_eq!(w.statistic, 4.035164839576604, max_relative = 1e-10);
    assert_relative_eq!(w.p_value, 0.00788373488487628, max_relative = 1e-8);
    // G-VAE has no posterior measure in these summaries: no test for that pair
    assert!(
        !s.tests
            .iter()
            .any(|t| t.metric == "posterior_legibility_mean" && t.b == "G-VAE")
    );
    // success: every algorithm .5 on every seed, so no seed is positive and the Wilcoxon test of
    // all-zero differences gives p = 1 (stats.wilcoxon([.5]*3, [.5]*3) -> pvalue 1.0); no run has
    // n_successes, so there is no pooled test
    let t = &s.tests[3];
    assert_eq!((t.metric.as_str(), t.b.as_str()), ("success_rate", "VAE"));
    assert_eq!(t.n_positive, 0);
    assert_eq!(t.wilcoxon.as_ref().unwrap().p_value, 1.0);
    assert_eq!(t.pooled_n, [0, 0]);
    assert!(t.pooled_welch.is_none() && t.pooled_note.is_some());
    // Holm over the configuration's tests: the Wilcoxon p's [.25, .25, .25, 1, 1] (family of 5)
    // and the pooled Welch p's of the three tests that have one. The Eq. 8 GLMM vs G-VAE pooled
    // p: stats.ttest_ind([0.3,0.5,0.4,0.5,0.38], [0.22,0.23,0.41,0.42,0.30,0.31],
    // equal_var=False).pvalue -> 0.0838637547232946; then
    // multipletests([0.004445946785046956, 0.0838637547232946, 0.00788373488487628],
    // method='holm')[1] -> [0.013337840355140868, 0.0838637547232946, 0.01576746976975256]
    // (statsmodels 0.15.0, scipy 1.17.1)
    for t in &s.tests[..5] {
        assert_eq!(t.wilcoxon_family, 5);
        assert_eq!(t.wilcoxon_holm, Some(1.0));
        assert_eq!(t.pooled_family, 3);
    }
    for (i, want) in [
        (0, Some(0.013337840355140868)),
        (1, Some(0.0838637547232946)),
        (2, Some(0.01576746976975256)),
        (3, None),
        (4, None),
    ] {
        match (s.tests[i].pooled_welch_holm, want) {
            (Some(got), Some(want)) => assert_relative_eq!(got, want, max_relative = 1e-8),
            (got, want) => assert_eq!(got, want, "test {i}"),
        }
    }
    assert_relative_eq!(
        s.tests[1].pooled_welch.as_ref().unwrap().p_value,
        0.0838637547232946,
        max_relative = 1e-8
    );
    // the second configuration's GLMM vs G-VAE pairs only seeds 0 and 2
    let t = &s.tests[5 + 1];
    assert_eq!(
        (t.config_id.as_str(), t.b.as_str()),
        ("n_proposals=8", "G-VAE")
    );
    assert_eq!(t.seeds, [0, 2]);

    // written files; the tables carry the numbers; the same input gives the same bytes
    let w = sweep::aggregate::aggregate(&plan).unwrap();
    let bytes = std::fs::read(plan.dir.join("sweep_summary.json")).unwrap();
    sweep::aggregate::aggregate(&plan).unwrap();
    assert!(bytes == std::fs::read(plan.dir.join("sweep_summary.json")).unwrap());
    // no diffusion actor, no goal: the key is left out, so such summaries keep their bytes
    assert!(w.summary.goal.is_empty());
    assert!(!String::from_utf8_lossy(&bytes).contains("\"goal\""));
    assert!(
        !String::from_utf8_lossy(&bytes).contains(tmp.path().to_str().unwrap()),
        "no paths in the summary"
    );
    let md = std::fs::read_to_string(plan.dir.join("tables.md")).unwrap();
    assert!(
        md.contains("| n_proposals=4 | 3 | GLMM | 0.5000 ± 0.0000 | 0.4100 ± 0.0896 |"),
        "{md}"
    );
    assert!(
        md.contains(
            "| n_proposals=8 | 3 | GLMM OOD latent (q=0.5) | 0.5000 ± 0.0000 | 0.5000 ± 0.0000 |"
        ),
        "{md}"
    );
    assert!(
        md.contains("| n_proposals=4 | GLMM − VAE (legibility_mean) | 0.1600 ± 0.0896 | 3/3 | 2.500e-1 (3) | 1.000e0 | 4.446e-3 (5 vs 6) | 1.334e-2 |"),
        "{md}"
    );
    assert!(
        md.contains("Tests across seeds (the seed is the unit; 5 tests per configuration)")
            && md.contains("the paper's test (pooled rollouts; treats rollouts as independent)"),
        "{md}"
    );
    // no run has a provenance.json: said in the first line, and in the summary
    assert!(
        md.starts_with("provenance: no run has a provenance record (6 runs"),
        "{md}"
    );
    let p = s.provenance.as_ref().unwrap();
    assert_eq!((p.runs, p.without_record), (6, 6));
    let txt = std::fs::read_to_string(plan.dir.join("tables.txt")).unwrap();
    assert!(
        txt.contains("Wilcoxon p = 2.500e-1 (Holm 1.000e0)"),
        "{txt}"
    );
    assert!(
        txt.starts_with("provenance: no run has a provenance record"),
        "{txt}"
    );
    // no diffusion algorithm, no frontier figure
    assert!(
        !w.files
            .iter()
            .any(|f| f.to_string_lossy().contains("frontier"))
    );
    let svg = std::fs::read_to_string(plan.dir.join("sweep_legibility_mean.svg")).unwrap();
    assert!(
        svg.contains("GLMM") && svg.contains("G-VAE") && svg.contains("n_proposals"),
        "numeric axis named after the path"
    );
    assert!(
        w.files
            .iter()
            .any(|f| f.ends_with("sweep_success_rate.png"))
    );
}

#[test]
fn glmm_at_other_proposal_counts_is_tested_against_both_baselines() {
    // Issue 14, question 4: a run with `other_proposal_counts` has rows "GLMM (N=…)"; each gets
    // GLMM's four tests, after GLMM's and ordered by N (not by the names' text order). The §7
    // variants (n-th best, OOD) stay untested across seeds, as before.
    let tmp = tempfile::tempdir().unwrap();
    let file = common::tiny_sweep(tmp.path(), "t", &[0, 1, 2]);
    let plan =
        sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &tmp.path().join("out")).unwrap();
    let g = [0.40, 0.45, 0.38];
    let v = [0.20, 0.30, 0.25];
    for (k, run) in plan.runs().iter().enumerate() {
        let i = k % 3;
        let summary = json!({
            "algorithms": {
                "GLMM": with_posterior(algo(Some(0.3), &[0.3, 0.3]), 0.7, &[0.7, 0.7]),
                "GLMM (N=16)": with_posterior(algo(Some(0.3), &[0.3, 0.3]), 0.7, &[0.7, 0.7]),
                "GLMM (N=8)": with_posterior(algo(Some(g[i]), &[0.3, 0.5]), 0.7, &[0.7, 0.7]),
                "GLMM n-th best (n=2)": algo(Some(0.5), &[0.5, 0.5]),
                "VAE": with_posterior(algo(Some(v[i]), &[0.2, 0.2]), 0.6, &[0.6, 0.6]),
                "G-VAE": with_posterior(algo(Some(0.2), &[0.2, 0.1]), 0.6, &[0.6, 0.5]),
            },
            "seed": run.seed,
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    let s = sweep::aggregate::summarise(&plan).unwrap();
    // 2 configurations × 3 GLMM sides × (2 measures + success) × 2 baselines
    assert_eq!(s.tests.len(), 36);
    let sides: Vec<&str> = s.tests[..18].iter().map(|t| t.a.as_str()).collect();
    assert_eq!(
        sides,
        [
            ["GLMM"; 6].as_slice(),
            &["GLMM (N=8)"; 6],
            &["GLMM (N=16)"; 6]
        ]
        .concat()
    );
    // one family per configuration: its 18 tests
    assert!(s.tests.iter().all(|t| t.wilcoxon_family == 18));
    assert!(!s.tests.iter().any(|t| t.a.contains("n-th best")));
    // GLMM (N=8) − VAE on Eq. 8: the same numbers as `means_cis_and_tests_match_scipy`'s GLMM
    // (d = [0.2, 0.15, 0.13]; stats.wilcoxon -> p 0.25; mean 0.16)
    let t = &s.tests[6];
    assert_eq!(
        (t.metric.as_str(), t.b.as_str()),
        ("legibility_mean", "VAE")
    );
    assert_relative_eq!(
        t.mean_difference.ci.unwrap().mean,
        0.16,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        t.wilcoxon.as_ref().unwrap().p_value,
        0.25,
        max_relative = 1e-12
    );
}

#[test]
fn a_sweep_with_the_diffusion_actor_draws_the_frontier() {
    // Issue 15: legibility against success, every algorithm and weight a point with CI bars,
    // per configuration (the tiny sweep has two: files `_0` and `_1`), for both measures.
    let tmp = tempfile::tempdir().unwrap();
    let file = common::tiny_sweep(tmp.path(), "t", &[0, 1, 2]);
    let plan =
        sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &tmp.path().join("out")).unwrap();
    for (k, run) in plan.runs().iter().enumerate() {
        let x = 0.01 * (k % 3) as f64;
        let row = |sr: f64, leg: f64| {
            let mut v = with_posterior(algo(Some(leg + x), &[leg]), 0.7 + x, &[0.7]);
            v["success_rate"] = json!(sr - x);
            v
        };
        let summary = json!({
            "algorithms": {
                "VAE": row(0.95, 0.5),
                "GLMM": row(0.9, 0.55),
                "Diffusion": row(0.93, 0.45),
                "Diffusion CG (w=2)": row(0.8, 0.7),
                "Diffusion CG (w=0.5)": row(0.9, 0.6),
                "Diffusion CFG (scale=1)": row(0.91, 0.58),
                "Diffusion best-of-N (N=64)": row(0.9, 0.62),
            },
            "seed": run.seed,
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    let w = sweep::aggregate::aggregate(&plan).unwrap();
    for stem in ["sweep_frontier_eq8_0", "sweep_frontier_posterior_1"] {
        let svg = plan.dir.join(format!("{stem}.svg"));
        assert!(w.files.contains(&svg), "{stem} not listed");
        let text = std::fs::read_to_string(&svg).unwrap();
        for label in [
            "w=0.5",
            "w=2",
            "γ=1",
            "GLMM",
            "VAE",
            "Diffusion best-of-N (N=64)",
        ] {
            assert!(text.contains(label), "{label} missing from {stem}");
        }
        assert!(plan.dir.join(format!("{stem}.png")).is_file());
    }
}

#[test]
fn the_goal_of_issue_15_is_read_per_diffusion_setting_on_means_and_on_paired_intervals() {
    // VAE success .95 − x and GLMM Eq. 8 legibility .55 + x per seed (x = 0, .01, .02), so a
    // setting built with the same x has constant paired differences (zero-width intervals).
    let tmp = tempfile::tempdir().unwrap();
    let file = common::tiny_sweep(tmp.path(), "t", &[0, 1, 2]);
    let plan =
        sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &tmp.path().join("out")).unwrap();
    for (k, run) in plan.runs().iter().enumerate() {
        let i = k % 3;
        let x = 0.01 * i as f64;
        let row = |sr: f64, leg: f64| {
            let mut v = with_posterior(algo(Some(leg + x), &[leg]), 0.7 + x, &[0.7]);
            v["success_rate"] = json!(sr - x);
            v
        };
        // success .95 / .94 / .84 against the VAE's .95 / .94 / .93: mean difference exactly
        // −.03 (meets on the means), interval well below −.03 (not shown)
        let mut noisy = row(0.95, 0.60);
        noisy["success_rate"] = json!([0.95, 0.94, 0.84][i]);
        let summary = json!({
            "algorithms": {
                "VAE": row(0.95, 0.5),
                "GLMM": row(0.9, 0.55),
                "Diffusion": row(0.93, 0.45),           // close in success, less legible
                "Diffusion CG (w=1)": row(0.93, 0.6),   // no trade-off, on every seed
                "Diffusion CFG (scale=1)": row(0.91, 0.58), // legible, .04 less success
                "Diffusion best-of-N (N=64)": noisy,
            },
            "seed": run.seed,
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    let w = sweep::aggregate::aggregate(&plan).unwrap();
    let goal = &w.summary.goal;
    // 2 configurations × 2 measures × 4 settings
    assert_eq!(goal.len(), 16);
    let eq8 = |setting: &str| {
        goal.iter()
            .find(|r| {
                r.config_id == w.summary.configurations[0].id
                    && r.setting == setting
                    && r.measure == "legibility_mean"
            })
            .unwrap_or_else(|| panic!("no row for {setting}"))
    };
    let d = eq8("Diffusion");
    assert_relative_eq!(d.success_vs_vae.mean.unwrap(), -0.02, epsilon = 1e-12);
    assert_relative_eq!(d.legibility_vs_glmm.mean.unwrap(), -0.10, epsilon = 1e-12);
    assert_eq!((d.meets_on_means, d.shown), (Some(false), Some(false)));
    let cg = eq8("Diffusion CG (w=1)");
    assert_eq!((cg.meets_on_means, cg.shown), (Some(true), Some(true)));
    let cfg = eq8("Diffusion CFG (scale=1)");
    assert_relative_eq!(cfg.success_vs_vae.mean.unwrap(), -0.04, epsilon = 1e-12);
    assert_eq!((cfg.meets_on_means, cfg.shown), (Some(false), Some(false)));
    let bon = eq8("Diffusion best-of-N (N=64)");
    assert_relative_eq!(bon.success_vs_vae.mean.unwrap(), -0.03, epsilon = 1e-12);
    // the differences 0, 0, −.09: t_{.975,2} · sd / √3 = 4.3027 · .05196 / 1.7321 = .1291
    // (scipy.stats.t.ppf(0.975, 2) = 4.302652729911275)
    assert_relative_eq!(
        bon.success_vs_vae.ci.unwrap().half_width,
        4.302652729911275 * 0.09 / 3.0,
        max_relative = 1e-9
    );
    assert_eq!((bon.meets_on_means, bon.shown), (Some(true), Some(false)));
    // the posterior measure: GLMM .7 + x, every setting the same → legibility ties meet
    let post = goal
        .iter()
        .find(|r| r.setting == "Diffusion CG (w=1)" && r.measure == "posterior_legibility_mean")
        .unwrap();
    assert_eq!(post.meets_on_means, Some(true));
    let md = std::fs::read_to_string(plan.dir.join("tables.md")).unwrap();
    assert!(md.contains("| Eq. 8 | Diffusion CG (w=1) |"), "{md}");
    assert!(md.contains("| yes | no |"), "the best-of-N row: {md}");
    let json = std::fs::read_to_string(plan.dir.join("sweep_summary.json")).unwrap();
    assert!(json.contains("\"meets_on_means\""));
}
