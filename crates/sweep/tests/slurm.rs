//! Against a real Slurm (start it with `.ci/slurm-up`; `bash scripts/test` does): a tiny GLMM
//! sweep (2 values × 2 seeds) is submitted as one job array, one array task is cancelled, `wait`
//! lists it failed, `resubmit` submits it alone, and the aggregate equals the local backend's
//! sweep_summary.json (its provenance aside: the job counts differ). Every path of the sweep
//! contains a space. Without a cluster this test FAILS with the reason and the daemons' log tails
//! (at once when Slurm is not installed).

mod common;

use std::process::Command;
use std::time::Duration;

use common::{stdout, sweep, tiny_sweep};

fn log_tails() -> String {
    let mut s = String::new();
    for f in [
        "/var/log/slurm/slurmctld.log",
        "/var/log/slurm/slurmd.log",
        "/var/log/munge/munged.log",
    ] {
        let text = std::fs::read_to_string(f).unwrap_or_else(|e| format!("({e})"));
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(20)..].join("\n");
        s += &format!("---- tail {f}\n{tail}\n");
    }
    s
}

/// The node answers `sinfo` as usable within 30 s, or the test fails saying why; at once when
/// Slurm is not installed (no `sinfo` to ask).
fn require_cluster() {
    let start_up = "Start one with `.ci/slurm-up` (as root), or run `bash scripts/test` (as root: \
                    installs slurm-wlm and munge and starts the cluster)";
    if let Err(e) = Command::new("sinfo").arg("--version").output() {
        panic!(
            "no usable Slurm cluster on this machine: cannot run sinfo ({e}): Slurm is not installed. {start_up}."
        );
    }
    let start = std::time::Instant::now();
    let mut last;
    loop {
        match Command::new("timeout")
            .args(["5", "sinfo", "-h", "-N", "-o", "%T"])
            .output()
        {
            Ok(o) if o.status.success() => {
                let state = String::from_utf8_lossy(&o.stdout).trim().to_string();
                if ["idle", "mixed", "allocated"]
                    .iter()
                    .any(|s| state.starts_with(s))
                {
                    return;
                }
                last = format!("sinfo says the node is {state:?}");
            }
            Ok(o) => {
                last = format!(
                    "sinfo failed ({}): {}",
                    o.status,
                    String::from_utf8_lossy(&o.stderr).trim()
                )
            }
            Err(e) => last = format!("cannot run `timeout 5 sinfo` ({e})"),
        }
        if start.elapsed() > Duration::from_secs(30) {
            break;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    panic!(
        "no usable Slurm cluster on this machine: {last} (waited 30 s). {start_up}.\n{}",
        log_tails()
    );
}

#[test]
fn slurm_array_cancel_resubmit_aggregate_equals_local() {
    require_cluster();
    // Spaces in every path (regression: an unquoted `#SBATCH --output=` split at the space and
    // sbatch refused the script, "Invalid directive found in batch script").
    let tmp = tempfile::Builder::new()
        .prefix("sweep slurm ")
        .tempdir()
        .unwrap();
    let file = tiny_sweep(tmp.path(), "tiny", &[0, 1]);
    let file_s = file.to_str().unwrap();
    let dir = tmp.path().join("slurm sweep");
    let dir_s = dir.to_str().unwrap();

    let o = sweep(&["run", file_s, "--out", dir_s, "--backend", "slurm"], true);
    let text = stdout(&o);
    let job = text
        .lines()
        .find_map(|l| l.strip_prefix("submitted job "))
        .and_then(|l| l.split(',').next())
        .unwrap_or_else(|| panic!("no job id in {text}"))
        .to_string();
    assert!(text.contains("array 0-3"), "{text}");
    let script = std::fs::read_to_string(dir.join("slurm/sweep.sbatch")).unwrap();
    let logs = std::fs::canonicalize(&dir).unwrap().join("slurm/logs");
    let output = format!("--output=\"{}/%A_%a.out\"", logs.display());
    for want in [
        "--cpus-per-task=1",
        "--mem=\"1000M\"",
        "--time=\"00:10:00\"",
        output.as_str(),
        "RAYON_NUM_THREADS=1",
        "--index \"$SLURM_ARRAY_TASK_ID\"",
    ] {
        assert!(script.contains(want), "{want} not in\n{script}");
    }

    // Cancel the last array task (still pending: the node runs at most two at a time).
    let c = Command::new("scancel")
        .arg(format!("{job}_3"))
        .status()
        .unwrap();
    assert!(c.success(), "scancel failed");

    let o = sweep(&["wait", dir_s, "--timeout", "600", "--poll", "0.5"], false);
    assert_eq!(
        o.status.code(),
        Some(2),
        "wait reports unfinished runs: {}",
        stdout(&o)
    );
    let st = stdout(&sweep(&["status", dir_s], true));
    let failed: Vec<&str> = st.lines().filter(|l| l.contains("FAILED")).collect();
    assert_eq!(failed.len(), 1, "{st}");
    // Slurm drops the record of an array task cancelled while pending; one cancelled while
    // running says CANCELLED
    assert!(
        failed[0].contains("n_proposals=8,seed=1")
            && (failed[0].contains("CANCELLED") || failed[0].contains("cancelled while pending")),
        "{st}"
    );
    assert_eq!(
        st.lines().filter(|l| l.ends_with("  done")).count(),
        3,
        "{st}"
    );
    assert!(st.contains("1 of 4 runs not done"), "{st}");
    // sbatch read the quoted --output: each task's log in the spaced folder, %A_%a expanded
    for i in 0..3 {
        let log = logs.join(format!("{job}_{i}.out"));
        assert!(log.exists(), "no log {}", log.display());
    }

    let o = sweep(&["resubmit", dir_s], true);
    assert!(stdout(&o).contains(", array 3"), "{}", stdout(&o));
    sweep(&["wait", dir_s, "--timeout", "600", "--poll", "0.5"], true);
    let o = sweep(&["resubmit", dir_s], true);
    assert!(stdout(&o).contains("no failed runs"));
    sweep(&["aggregate", dir_s], true);
    let subs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("slurm/submissions.json")).unwrap())
            .unwrap();
    assert_eq!(subs.as_array().unwrap().len(), 2);
    assert_eq!(subs[1]["indices"], serde_json::json!([3]));

    // The same sweep on the local backend.
    let local = tmp.path().join("local");
    sweep(
        &[
            "run",
            file_s,
            "--out",
            local.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        true,
    );
    // The results equal, bit for bit; how they were made (`provenance`: the job count, one per
    // Slurm task against `--jobs 2`) may differ.
    let results = |d: &std::path::Path| {
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("sweep_summary.json")).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("provenance");
        v
    };
    assert!(
        results(&dir) == results(&local),
        "Slurm and local sweep_summary.json differ (provenance aside)"
    );
}
