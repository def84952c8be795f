//! `aggregate` reads each run's `provenance.json` and says when the runs differ (issue 27, item 3):
//! identical records give one line, runs with different instruction sets are named with their
//! counts, runs without a record (old records) are counted, and `export` carries the file along
//! (or leaves it out for a run that has none).

mod common;

use serde_json::json;
use study_kit::Provenance;

/// A tiny sweep (2 configurations × seeds 0, 1) with hand-written GLMM summaries and, per run,
/// the provenance `prov(index)` gives (None: no file).
fn records(dir: &std::path::Path, prov: impl Fn(usize) -> Option<Provenance>) -> sweep::Plan {
    let file = common::tiny_sweep(dir, "t", &[0, 1]);
    let plan = sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &dir.join("out")).unwrap();
    for (k, run) in plan.runs().iter().enumerate() {
        let algo = |l: f64| json!({ "success_rate": 0.5, "legibility_mean": l, "legibility": [l, l + 0.1] });
        let summary = json!({
            "algorithms": { "GLMM": algo(0.4 + 0.01 * k as f64), "VAE": algo(0.3), "G-VAE": algo(0.2) },
            "seed": run.seed,
        });
        std::fs::write(plan.run_dir(run).join("summary.json"), summary.to_string()).unwrap();
        if let Some(p) = prov(k) {
            p.write(&plan.run_dir(run)).unwrap();
        }
        std::fs::write(plan.marker(run), "{}").unwrap();
    }
    plan
}

fn base() -> Provenance {
    let mut p = Provenance::collect(1, 10.0);
    p.isa = "avx2".into();
    p
}

#[test]
fn identical_records_give_the_single_line_and_no_wall_time() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = records(tmp.path(), |k| {
        let mut p = base();
        p.wall_s = 10.0 + k as f64; // differs, is not compared
        p.finished_unix_s += k as u64;
        Some(p)
    });
    let w = sweep::aggregate::aggregate(&plan).unwrap();
    let p = w.summary.provenance.as_ref().unwrap();
    assert!(p.differ_in.is_empty(), "{p:?}");
    assert_eq!((p.runs, p.without_record), (4, 0));
    let md = std::fs::read_to_string(plan.dir.join("tables.md")).unwrap();
    let first = md.lines().next().unwrap();
    let commit = &base().commit[..7.min(base().commit.len())];
    assert!(
        first.starts_with("provenance: all 4 runs: version ")
            && first.contains(&format!("commit {commit}"))
            && first.contains("isa avx2"),
        "{first}"
    );
    assert!(!md.contains("no provenance record"), "{md}");
    let txt = std::fs::read_to_string(plan.dir.join("tables.txt")).unwrap();
    assert_eq!(txt.lines().next(), Some(first));
    // deterministic: no wall or finishing times, the same bytes again
    let bytes = std::fs::read(plan.dir.join("sweep_summary.json")).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        text.contains("\"provenance\"")
            && !text.contains("wall_s")
            && !text.contains("finished_unix_s")
    );
    sweep::aggregate::aggregate(&plan).unwrap();
    assert!(bytes == std::fs::read(plan.dir.join("sweep_summary.json")).unwrap());
}

#[test]
fn runs_with_another_isa_and_runs_without_a_record_are_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = records(tmp.path(), |k| match k {
        0 | 2 => Some(base()),
        1 => Some(Provenance {
            isa: "avx512".into(),
            ..base()
        }),
        _ => None,
    });
    let ids: Vec<String> = plan.runs().iter().map(|r| r.id.clone()).collect();
    let s = sweep::aggregate::summarise(&plan).unwrap();
    let p = s.provenance.as_ref().unwrap();
    assert_eq!(p.differ_in, ["isa"]);
    assert_eq!((p.runs, p.without_record), (4, 1));
    assert_eq!(p.missing, [ids[3].clone()]);
    let isa = p.fields.iter().find(|f| f.field == "isa").unwrap();
    assert_eq!(isa.values[0].value, json!("avx2"));
    assert_eq!(isa.values[0].runs, [ids[0].clone(), ids[2].clone()]);
    assert_eq!(isa.values[1].value, json!("avx512"));
    assert_eq!(isa.values[1].runs, [ids[1].clone()]);
    let md = sweep::aggregate::tables_md(&s);
    assert!(
        md.starts_with("provenance: runs differ in: isa (avx2: 2 runs, avx512: 1 run)\n"),
        "{md}"
    );
    assert!(
        md.contains("provenance: shared by all 3 runs: version"),
        "{md}"
    );
    assert!(
        md.contains(&format!(
            "provenance: 1 run has no provenance record ({})",
            ids[3]
        )),
        "{md}"
    );
}

#[test]
fn export_copies_provenance_where_there_is_one_and_old_records_still_aggregate() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = records(tmp.path(), |k| (k < 2).then(base));
    let dest = tmp.path().join("records");
    assert_eq!(plan.export_records(&dest).unwrap(), 4);
    let runs = plan.runs();
    for (k, r) in runs.iter().enumerate() {
        let f = dest.join("runs").join(&r.id).join("provenance.json");
        assert_eq!(f.is_file(), k < 2, "{}", f.display());
    }
    let copy = sweep::Plan::open(&dest).unwrap();
    let w = sweep::aggregate::aggregate(&copy).unwrap();
    let p = w.summary.provenance.unwrap();
    assert_eq!((p.runs, p.without_record), (4, 2));
    let md = std::fs::read_to_string(dest.join("tables.md")).unwrap();
    assert!(
        md.contains("provenance: 2 runs have no provenance record"),
        "{md}"
    );
    // the same records with none at all (as in docs/sweeps/ before provenance existed)
    for r in runs {
        let _ = std::fs::remove_file(dest.join("runs").join(&r.id).join("provenance.json"));
    }
    let s = sweep::aggregate::summarise(&copy).unwrap();
    assert!(
        sweep::aggregate::tables_md(&s)
            .starts_with("provenance: no run has a provenance record (4 runs")
    );
}
