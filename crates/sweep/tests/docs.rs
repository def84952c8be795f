//! `sweep docs` end to end (issue 27, item 4): a root with a README and a doc holding generated
//! blocks over a tiny committed records folder. Regenerating writes the blocks; `--check` passes
//! after it, fails (non-zero, naming the file, line and block) after a hand edit, and names a
//! block whose generator does not exist.

mod common;

use std::path::Path;

use serde_json::json;

/// `root/docs/sweeps/s`: a tiny GLMM sweep's records (2 configurations × seeds 0–2) with known
/// numbers: GLMM − VAE on Eq. 8 per seed [.2, .15, .13] (mean .16; stats.t.interval(0.95, 2,
/// loc=.16, scale=stats.sem(d)) -> half width .0896; stats.wilcoxon -> p .25).
fn records(root: &Path) {
    let file = common::tiny_sweep(&root.join("sweepfile"), "s", &[0, 1, 2]);
    let plan = sweep::Plan::create(
        &sweep::Sweep::load(&file).unwrap(),
        &root.join("docs/sweeps/s"),
    )
    .unwrap();
    let g = [0.40, 0.45, 0.38];
    let v = [0.20, 0.30, 0.25];
    for (k, run) in plan.runs().iter().enumerate() {
        let i = k % 3;
        let algo = |sr: f64, l: f64, p: f64| {
            json!({ "success_rate": sr, "n_successes": (sr * 10.0).round(), "n_rollouts": 10,
                    "legibility_mean": l, "legibility": [l - 0.05, l + 0.05],
                    "posterior_legibility_mean": p, "posterior_legibility": [p, p + 0.01] })
        };
        let summary = json!({
            "algorithms": {
                "VAE": algo(0.9, v[i], 0.6),
                "G-VAE": algo(0.8, 0.3, 0.55 + 0.01 * i as f64),
                "GLMM": algo(0.8, g[i], 0.7 + 0.01 * i as f64),
            },
            "seed": run.seed,
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    std::fs::write(
        root.join("docs/sweeps/s/extra.md"),
        "| a | b |\n|---|---|\n| 1 | 2 |\n",
    )
    .unwrap();
}

const README: &str = "# A study\n\nWhat it gives:\n<!-- generated: glmm-headline sweep=docs/sweeps/s config=n_proposals=4 -->\n- typed by hand: GLMM .99\n<!-- /generated -->\n\nInline: <!-- generated: file path=docs/sweeps/s/one.txt -->x<!-- /generated --> seeds.\nEq. 8 GLMM <!-- generated: value sweep=docs/sweeps/s config=n_proposals=4 metric=algorithms.GLMM.legibility_mean -->?<!-- /generated -->, above the VAE on <!-- generated: test sweep=docs/sweeps/s config=n_proposals=4 a=GLMM b=VAE metric=legibility_mean show=positive -->?<!-- /generated --> seeds (Wilcoxon p <!-- generated: test sweep=docs/sweeps/s config=n_proposals=4 a=GLMM b=VAE metric=legibility_mean show=wilcoxon -->?<!-- /generated -->).\nPaired: <!-- generated: value sweep=docs/sweeps/s config=n_proposals=4 metric=algorithms.GLMM.legibility_mean minus=algorithms.VAE.legibility_mean -->?<!-- /generated --> on <!-- generated: value sweep=docs/sweeps/s config=n_proposals=4 metric=algorithms.VAE.legibility_mean minus=algorithms.GLMM.legibility_mean show=positive -->?<!-- /generated -->.\n";

const STUDY: &str = "# Details\n\n<!-- generated: table sweep=docs/sweeps/s part=tests -->\n<!-- /generated -->\n\nPasted:\n\n<!-- generated: file path=docs/sweeps/s/extra.md -->\n<!-- /generated -->\n";

fn docs(root: &Path, check: bool, ok: bool) -> String {
    let r = root.to_str().unwrap();
    let mut args = vec!["docs", "--root", r];
    if check {
        args.push("--check");
    }
    common::stdout(&common::sweep(&args, ok))
}

#[test]
fn docs_regenerate_check_and_name_the_block_that_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    records(root);
    std::fs::write(root.join("docs/sweeps/s/one.txt"), "3\n").unwrap();
    std::fs::write(root.join("README.md"), README).unwrap();
    std::fs::write(root.join("docs/STUDY.md"), STUDY).unwrap();

    // the hand-typed bodies differ from the records
    let out = docs(root, true, false);
    assert!(
        out.contains(
            "README.md:4: block `glmm-headline sweep=docs/sweeps/s config=n_proposals=4` differs"
        ),
        "{out}"
    );
    assert!(
        out.contains("committed: - typed by hand: GLMM .99"),
        "{out}"
    );
    assert!(
        out.contains("docs/STUDY.md:3: block `table sweep=docs/sweeps/s part=tests` differs"),
        "{out}"
    );
    assert_eq!(
        std::fs::read_to_string(root.join("README.md")).unwrap(),
        README,
        "--check writes nothing"
    );

    // regenerate: the blocks get the records' numbers, the text around them stays
    let out = docs(root, false, true);
    assert!(
        out.contains("9 generated blocks in 2 docs, 9 rewritten"),
        "{out}"
    );
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(
        readme.starts_with("# A study\n\nWhat it gives:\n<!-- generated: glmm-headline"),
        "{readme}"
    );
    assert!(!readme.contains("typed by hand"), "{readme}");
    for want in [
        "- from the 6 committed runs of `docs/sweeps/s`, configuration `n_proposals=4`, seeds 0–2 (3 seeds;",
        "- Eq. 8 legibility: VAE .250 ± .124, G-VAE .300 ± .000, GLMM .410 ± .090 (GLMM the most legible: yes on the means)",
        "  - GLMM − VAE +.160 ± .090, positive on 3 of 3 seeds: Wilcoxon signed-rank across seeds p = .25 (exact; Holm",
        "the paper's test (pooled rollouts; treats rollouts as independent): Welch p = ",
        "- success: VAE .900 ± .000, G-VAE .800 ± .000, GLMM .800 ± .000 (the paper's VAE ≥ GLMM: holds on the means)",
        "- provenance: no run has a provenance record (6 runs,",
        "Inline: <!-- generated: file path=docs/sweeps/s/one.txt -->3<!-- /generated --> seeds.\n",
        "metric=algorithms.GLMM.legibility_mean -->.410 ± .090<!-- /generated -->, above the VAE on",
        "show=positive -->3 of 3<!-- /generated --> seeds (Wilcoxon p",
        "show=wilcoxon -->.25<!-- /generated -->).\n",
        // value … minus=: the per-seed paired difference (the same numbers as the test's)
        "minus=algorithms.VAE.legibility_mean -->+.160 ± .090<!-- /generated --> on ",
        "minus=algorithms.GLMM.legibility_mean show=positive -->0 of 3<!-- /generated -->.\n",
    ] {
        assert!(readme.contains(want), "missing {want:?} in\n{readme}");
    }
    let study = std::fs::read_to_string(root.join("docs/STUDY.md")).unwrap();
    assert!(study.contains("| n_proposals=4 | GLMM − VAE (legibility_mean) | 0.1600 ± 0.0896 | 3/3 | 2.500e-1 (3) |"), "{study}");
    assert!(study.contains("<!-- generated: file path=docs/sweeps/s/extra.md -->\n| a | b |\n|---|---|\n| 1 | 2 |\n<!-- /generated -->"), "{study}");

    // now the docs are what the records give
    let out = docs(root, true, true);
    assert!(
        out.contains("9 generated blocks in 2 docs, 0 differ"),
        "{out}"
    );
    docs(root, false, true);
    assert_eq!(
        std::fs::read_to_string(root.join("README.md")).unwrap(),
        readme,
        "idempotent"
    );

    // a hand edit inside a block is caught and named
    std::fs::write(
        root.join("docs/STUDY.md"),
        study.replace("0.1600 ± 0.0896", "0.1700 ± 0.0896"),
    )
    .unwrap();
    let out = docs(root, true, false);
    assert!(out.contains("docs/STUDY.md:3: block `table sweep=docs/sweeps/s part=tests` differs from what the records give"), "{out}");
    assert!(
        out.contains("0.1700 ± 0.0896") && out.contains("1 differ"),
        "{out}"
    );
    assert!(!out.contains("README.md:"), "{out}");
    // an edit outside the blocks is not the check's business
    std::fs::write(
        root.join("docs/STUDY.md"),
        study.replace("Pasted:", "Pasted here:"),
    )
    .unwrap();
    docs(root, true, true);

    // a block naming no generator fails with the file, line and block
    std::fs::write(
        root.join("docs/BAD.md"),
        "x\n\n<!-- generated: tabel sweep=docs/sweeps/s -->\n<!-- /generated -->\n",
    )
    .unwrap();
    let out = common::sweep(
        &["docs", "--root", root.to_str().unwrap(), "--check"],
        false,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("docs/BAD.md")
            && err.contains("tabel sweep=docs/sweeps/s")
            && err.contains("no generator `tabel`"),
        "{err}"
    );
}
