//! The local backend end to end: a tiny GLMM sweep (2 values × 2 seeds) is killed mid-run (the
//! whole process group, as Ctrl-C would); the rerun does only the missing runs and its
//! sweep_summary.json equals an uninterrupted sweep's byte for byte.

mod common;

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

use common::{stdout, sweep, sweep_bin, tiny_glmm_with, tiny_sweep, tiny_sweep_of};

fn markers(dir: &Path) -> BTreeMap<String, SystemTime> {
    let mut m = BTreeMap::new();
    let Ok(rd) = std::fs::read_dir(dir.join("runs")) else {
        return m;
    };
    for e in rd.flatten() {
        let marker = e.path().join("sweep_done.json");
        if let Ok(meta) = std::fs::metadata(&marker) {
            m.insert(
                e.file_name().to_string_lossy().into_owned(),
                meta.modified().unwrap(),
            );
        }
    }
    m
}

#[test]
fn killed_sweep_resumes_only_missing_runs_and_matches_uninterrupted() {
    let tmp = tempfile::tempdir().unwrap();
    // 4 epochs x 40 steps per model, a checkpoint after each epoch: a run lasts a few seconds, so
    // the kill lands in the middle of one.
    let file = tiny_sweep_of(tmp.path(), "tiny", &[0, 1], &tiny_glmm_with(4, 40));
    let file_s = file.to_str().unwrap();

    // The uninterrupted sweep.
    let full = tmp.path().join("full");
    let o = sweep(
        &[
            "run",
            file_s,
            "--out",
            full.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        true,
    );
    assert!(
        stdout(&o).contains("4 runs, 0 already done, 4 to run"),
        "{}",
        stdout(&o)
    );
    let want = std::fs::read(full.join("sweep_summary.json")).unwrap();
    // (no successes on this budget: no legibility figure; the numbers are tests/aggregate_numbers.rs)
    for f in [
        "tables.txt",
        "tables.md",
        "sweep_success_rate.svg",
        "sweep_success_rate.png",
    ] {
        assert!(full.join(f).is_file(), "{f} missing");
    }

    // The same sweep, one run at a time, killed (whole process group, as Ctrl-C would) once one
    // run has finished and the next has written a checkpoint: that run is interrupted mid-training.
    let cut = tmp.path().join("cut");
    let mut child = sweep_bin()
        .args([
            "run",
            file_s,
            "--out",
            cut.to_str().unwrap(),
            "--jobs",
            "1",
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let interrupted = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no run checkpointed within 300 s"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it was killed"
        );
        let done = markers(&cut);
        if !done.is_empty() {
            let busy = std::fs::read_dir(cut.join("runs"))
                .unwrap()
                .flatten()
                .find(|e| {
                    let id = e.file_name().to_string_lossy().into_owned();
                    !done.contains_key(&id)
                        && std::fs::read_dir(e.path().join("checkpoints"))
                            .map(|mut d| {
                                d.any(|f| {
                                    f.is_ok_and(|f| {
                                        f.file_name().to_string_lossy().ends_with(".safetensors")
                                    })
                                })
                            })
                            .unwrap_or(false)
                });
            if let Some(b) = busy {
                break b.file_name().to_string_lossy().into_owned();
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let pgid = child.id().to_string();
    let k = Command::new("kill")
        .args(["-KILL", "--", &format!("-{pgid}")])
        .status()
        .unwrap();
    assert!(k.success());
    child.wait().unwrap();
    // The group's members are gone once their locks can be taken (bounded wait).
    for _ in 0..100 {
        if sweep::Lock::try_take(&cut.join("runs").join(&interrupted).join("sweep.lock")).is_ok() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let before = markers(&cut);
    assert!(
        !before.is_empty() && before.len() < 4,
        "killed with {} of 4 runs done",
        before.len()
    );
    assert!(
        !before.contains_key(&interrupted),
        "{interrupted} finished after all"
    );
    let logs_before: BTreeMap<String, u64> = before
        .keys()
        .map(|id| {
            let l = cut.join("runs").join(id).join("sweep_exec.log");
            (
                id.clone(),
                std::fs::metadata(l).map(|m| m.len()).unwrap_or(0),
            )
        })
        .collect();

    // The rerun does only the missing runs.
    let o = sweep(
        &[
            "run",
            file_s,
            "--out",
            cut.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        true,
    );
    let text = stdout(&o);
    let done = before.len();
    assert!(
        text.contains(&format!("4 runs, {done} already done, {} to run", 4 - done)),
        "{text}"
    );
    assert!(
        text.contains(&format!(
            "ran {} runs, skipped {done} finished ones",
            4 - done
        )),
        "{text}"
    );
    let after = markers(&cut);
    assert_eq!(after.len(), 4);
    for (id, t) in &before {
        assert_eq!(
            after[id], *t,
            "{id}'s marker was rewritten: the run was redone"
        );
        let l = cut.join("runs").join(id).join("sweep_exec.log");
        assert_eq!(
            std::fs::metadata(l).map(|m| m.len()).unwrap_or(0),
            logs_before[id],
            "{id} ran again"
        );
    }
    let got = std::fs::read(cut.join("sweep_summary.json")).unwrap();
    assert!(
        got == want,
        "sweep_summary.json differs from the uninterrupted sweep's"
    );

    // A third run has nothing to do, and aggregate again writes the same bytes.
    let o = sweep(
        &["run", file_s, "--out", cut.to_str().unwrap(), "--quiet"],
        true,
    );
    assert!(
        stdout(&o).contains("4 runs, 4 already done, 0 to run"),
        "{}",
        stdout(&o)
    );
    sweep(&["aggregate", cut.to_str().unwrap()], true);
    assert!(std::fs::read(cut.join("sweep_summary.json")).unwrap() == want);

    // The summary has the tests across seeds and the per-configuration metrics.
    let s: serde_json::Value = serde_json::from_slice(&want).unwrap();
    let cfgs = s["configurations"].as_array().unwrap();
    assert_eq!(cfgs.len(), 2);
    assert_eq!(cfgs[0]["id"], "n_proposals=4");
    assert_eq!(cfgs[0]["seeds"], serde_json::json!([0, 1]));
    let m = &cfgs[1]["metrics"]["algorithms.GLMM.success_rate"];
    assert_eq!(m["values"].as_array().unwrap().len(), 2);
    assert!(
        s["tests"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["a"] == "GLMM" && t["b"] == "VAE")
    );
    assert_eq!(s["skipped"]["config"], "input or timing, not a result");
}

#[test]
fn a_folder_of_another_sweep_is_refused_and_bad_files_fail_with_the_entry() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tiny_sweep(tmp.path(), "a", &[0]);
    let out = tmp.path().join("out");
    sweep(&["plan", file.to_str().unwrap()], true);
    // Plan only (no runs): an unknown backend value is refused by clap, before anything is written.
    sweep(
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cloud",
        ],
        false,
    );
    assert!(!out.exists());
    // A different sweep into a planned folder.
    let planned = sweep::Plan::create(&sweep::Sweep::load(&file).unwrap(), &out).unwrap();
    assert_eq!(planned.runs().len(), 2);
    let other = tiny_sweep(tmp.path(), "b", &[0, 1]);
    let o = sweep(
        &[
            "run",
            other.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        false,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("holds a different sweep"), "{err}");
    // A bad entry: the error names it.
    std::fs::write(
        tmp.path().join("bad.toml"),
        "study = \"glmm\"\nseeds = [0]\n[grid]\n\"vae.train.n_epoch\" = [1]\n",
    )
    .unwrap();
    let o = sweep(
        &["plan", tmp.path().join("bad.toml").to_str().unwrap()],
        false,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("grid.\"vae.train.n_epoch\"") && err.contains("no `n_epoch` in `vae.train`"),
        "{err}"
    );
    // aggregate before the runs finished
    let o = sweep(&["aggregate", out.to_str().unwrap()], false);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("not finished"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // exec of a run that another process holds
    let run = planned.runs()[0].clone();
    let _lock = sweep::Lock::try_take(&planned.run_dir(&run).join("sweep.lock")).unwrap();
    match sweep::exec::exec(&planned, &run, 1) {
        Err(sweep::Error::Busy { file }) => assert!(file.ends_with("sweep.lock")),
        other => panic!("expected Busy, got {other:?}"),
    }
    let o = sweep(&["exec", out.to_str().unwrap(), "--index", "7"], false);
    assert!(String::from_utf8_lossy(&o.stderr).contains("has no run 7"));
}

#[test]
fn a_failing_run_is_listed_with_its_log_and_the_others_finish() {
    let tmp = tempfile::tempdir().unwrap();
    common::tiny_sweep(tmp.path(), "unused", &[0]); // writes base.json
    let file = tmp.path().join("fail.toml");
    std::fs::write(
        &file,
        "study = \"glmm\"\nbase = \"base.json\"\nseeds = [0]\nlist = [{ n_proposals = 4 }, { demos_path = \"/nonexistent/demos.hdf5\" }]\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let args = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    let o = sweep(&args, false);
    let err = String::from_utf8_lossy(&o.stderr);
    let bad = "demos_path=_nonexistent_demos.hdf5,seed=0-";
    assert!(
        err.contains("1 of 2 runs failed") && err.contains(bad) && err.contains("sweep_exec.log"),
        "{err}"
    );
    assert!(
        out.join("runs/n_proposals=4,seed=0/sweep_done.json")
            .is_file(),
        "the good run finished"
    );
    let bad_dir = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().starts_with(bad))
        .unwrap()
        .path();
    let log = std::fs::read_to_string(bad_dir.join("sweep_exec.log")).unwrap();
    assert!(
        log.contains("/nonexistent/demos.hdf5"),
        "the log has the study's error: {log}"
    );
    assert!(!bad_dir.join("sweep_done.json").exists());
    // the rerun skips the finished run and fails again on the bad one
    let o = sweep(&args, false);
    assert!(
        stdout(&o).contains("2 runs, 1 already done, 1 to run"),
        "{}",
        stdout(&o)
    );
}
