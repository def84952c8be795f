//! The Slurm backend: one `sbatch` job-array script (array index → run id through `runs.json`),
//! submitted with `sbatch --parsable`; state through `squeue` and `scontrol` plus the runs'
//! completion markers (no `sacct`: clusters without accounting storage have none).
//!
//! ```text
//! <sweep dir>/slurm/sweep.sbatch        the array script: `<sweep binary> exec <dir> --index $SLURM_ARRAY_TASK_ID`
//! <sweep dir>/slurm/submissions.json    every submission: job id and its array indices
//! <sweep dir>/slurm/logs/<job>_<index>.out   each task's stdout + stderr
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, io};
use crate::plan::Plan;
use crate::spec::{Run, SlurmConfig};

/// One `sbatch` call.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
pub struct Submission {
    /// The job id `sbatch --parsable` printed.
    pub job_id: String,
    /// The array indices submitted (= manifest indices).
    pub indices: Vec<usize>,
}

/// Where a run stands.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Its completion marker exists.
    Done,
    /// Never submitted (and not done).
    NotSubmitted,
    /// Queued or running: the `squeue` state (`PENDING`, `RUNNING`, `COMPLETING`, …).
    Active(String),
    /// Its task left the queue without a completion marker: the `scontrol` state and exit
    /// code where Slurm still has the record, and the task's log.
    Failed(String),
}

/// A run's state with the task that ran it last.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
pub struct RunStatus {
    /// The run's manifest index.
    pub index: usize,
    /// The run id.
    pub id: String,
    /// `<job>_<index>` of its latest submission.
    pub task: Option<String>,
    /// The state.
    pub state: RunState,
}

fn slurm_dir(plan: &Plan) -> PathBuf {
    plan.dir.join("slurm")
}

/// `slurm/submissions.json` (empty when nothing was submitted).
pub fn submissions(plan: &Plan) -> Result<Vec<Submission>> {
    let p = slurm_dir(plan).join("submissions.json");
    if !p.exists() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&p).map_err(io(&p, "read"))?;
    serde_json::from_slice(&bytes).map_err(|source| Error::Json { file: p, source })
}

/// `s` as one word of the shell (bash): in single quotes, each `'` written `'\''`, so spaces,
/// `$`, `"`, `\\`, `#` and the like reach the command as they are.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `s` as one value of an `#SBATCH` line, or `None` for a line break (which no directive can
/// hold). sbatch reads a directive line as a command line of its own (`_get_argument` in
/// Slurm's `src/sbatch/opt.c`): whitespace separates arguments, `"…"` or `'…'` group characters,
/// a backslash makes the next character literal (inside quotes too) and an unquoted `#` ends the
/// line. So the value goes in double quotes with `\\` and `"` escaped by a backslash.
fn directive_value(s: &str) -> Option<String> {
    if s.contains(['\n', '\r']) {
        return None;
    }
    Some(format!(
        "\"{}\"",
        s.replace('\\', r"\\").replace('"', "\\\"")
    ))
}

/// The `--output` value for the task logs in `logs`: `<logs>/%A_%a.out`, as a directive value.
/// A `%` of the folder is written `%%` (Slurm's filename pattern); a backslash would switch the
/// pattern's `%A_%a` off and a line break cannot be written, so both are an error.
fn output_directive(logs: &Path) -> Result<String> {
    let dir = logs.to_string_lossy();
    let bad = |what: &str| Error::Io {
        file: logs.to_path_buf(),
        action: "write the #SBATCH --output line for",
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "the path contains {what}, which Slurm's --output pattern cannot hold; use a sweep folder without it"
            ),
        ),
    };
    if dir.contains('\\') {
        return Err(bad("a backslash"));
    }
    let pattern = format!("{}/%A_%a.out", dir.replace('%', "%%"));
    directive_value(&pattern).ok_or_else(|| bad("a line break"))
}

/// The text of `slurm/sweep.sbatch` (see [`write_script`]); `script` names the file in errors.
fn script_text(plan: &Plan, cfg: &SlurmConfig, exe: &Path, script: &Path) -> Result<String> {
    let logs = slurm_dir(plan).join("logs");
    let name: String = plan
        .dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into())
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    // the sweep file's strings, each one quoted value (an unquoted `#` or space would cut it)
    let value = |entry: &str, v: &str| {
        directive_value(v).ok_or_else(|| Error::InvalidEntry {
            file: script.to_path_buf(),
            entry: format!("slurm.{entry}"),
            reason: "contains a line break, which an #SBATCH line cannot hold".into(),
        })
    };
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name=sweep-{name}\n");
    s += &format!("#SBATCH --cpus-per-task={}\n", cfg.cpus_per_task);
    s += &format!("#SBATCH --mem={}\n", value("mem", &cfg.mem)?);
    s += &format!("#SBATCH --time={}\n", value("time", &cfg.time)?);
    if let Some(p) = &cfg.partition {
        s += &format!("#SBATCH --partition={}\n", value("partition", p)?);
    }
    // the one path among the directives, quoted: a sweep folder may contain spaces
    s += &format!("#SBATCH --output={}\n", output_directive(&logs)?);
    s += "# Array index -> run id through runs.json; written by `sweep run --backend slurm`.\n";
    s += "set -eu\nexport RAYON_NUM_THREADS=1\n";
    // the body's paths as single-quoted shell words
    s += &format!(
        "exec {} exec {} --index \"$SLURM_ARRAY_TASK_ID\" --jobs {}\n",
        quote(&exe.to_string_lossy()),
        quote(&plan.dir.to_string_lossy()),
        cfg.cpus_per_task.max(1)
    );
    Ok(s)
}

/// Write `slurm/sweep.sbatch`: resources from `cfg`, one task per array index, each running
/// `exe exec <dir> --index $SLURM_ARRAY_TASK_ID --jobs <cpus_per_task>` with
/// `RAYON_NUM_THREADS=1` (one candle thread per job, as many jobs as the task has cores).
pub fn write_script(plan: &Plan, cfg: &SlurmConfig, exe: &Path) -> Result<PathBuf> {
    let dir = slurm_dir(plan);
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(io(&logs, "create folder"))?;
    let path = dir.join("sweep.sbatch");
    let s = script_text(plan, cfg, exe, &path)?;
    study_kit::fs::write_atomic(&path, s.as_bytes())?;
    Ok(path)
}

/// How long one `sbatch`/`squeue`/`scontrol` call may take (a controller that does not answer
/// makes them retry for minutes).
const COMMAND_TIMEOUT: Duration = Duration::from_secs(60);

fn command(program: &str, args: &[&str]) -> Result<String> {
    use std::io::Read;
    let line = format!("{program} {}", args.join(" "));
    let fail = |reason: String| Error::Command {
        command: line.clone(),
        reason,
    };
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            fail(format!(
                "cannot start: {e} (is Slurm installed? see .ci/slurm-up)"
            ))
        })?;
    // read both pipes while waiting, so a large output cannot block the child
    let reader = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = reader(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let err = reader(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if start.elapsed() > COMMAND_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(fail(format!(
                    "no answer within {} s (is slurmctld running? see .ci/slurm-up)",
                    COMMAND_TIMEOUT.as_secs()
                )));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(fail(format!("cannot wait: {e}"))),
        }
    };
    let out = out.join().unwrap_or_default();
    let err = err.join().unwrap_or_default();
    if !status.success() {
        return Err(fail(format!(
            "{status}: {}",
            String::from_utf8_lossy(&err).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out).into_owned())
}

/// Slurm's `--array` syntax for `indices` (`0-3,7,9-10`).
pub fn array_spec(indices: &[usize]) -> String {
    let mut v = indices.to_vec();
    v.sort_unstable();
    v.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// Submit the array tasks `indices` of the script written by [`write_script`] and record the
/// submission. Returns the job id.
pub fn submit(plan: &Plan, indices: &[usize]) -> Result<String> {
    let script = slurm_dir(plan).join("sweep.sbatch");
    let array = format!("--array={}", array_spec(indices));
    let out = command("sbatch", &["--parsable", &array, &script.to_string_lossy()])?;
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let job_id = out.trim().split(';').next().unwrap_or("").to_string();
    if job_id.is_empty() || !job_id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(Error::Command {
            command: format!("sbatch --parsable {array}"),
            reason: format!("unexpected output {:?}", out.trim()),
        });
    }
    let mut subs = submissions(plan)?;
    subs.push(Submission {
        job_id: job_id.clone(),
        indices: indices.to_vec(),
    });
    study_kit::fs::write_json_atomic(&slurm_dir(plan).join("submissions.json"), &subs)?;
    Ok(job_id)
}

/// `squeue` array tasks (`<job>_<index>` → state) of the user's jobs.
fn active_tasks() -> Result<BTreeMap<String, String>> {
    let out = command("squeue", &["-h", "-r", "-o", "%i %T"])?;
    Ok(out
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            Some((it.next()?.to_string(), it.next()?.to_string()))
        })
        .collect())
}

/// `JobState` and `ExitCode` of a finished task, if Slurm still has its record.
fn finished_state(task: &str) -> Option<String> {
    let out = command("scontrol", &["-o", "show", "job", task]).ok()?;
    let field = |k: &str| {
        out.split_whitespace()
            .find_map(|w| w.strip_prefix(k))
            .map(str::to_string)
    };
    Some(format!(
        "{} (exit code {})",
        field("JobState=")?,
        field("ExitCode=").unwrap_or_else(|| "?".into())
    ))
}

/// Every run's state: done by its marker, else by the latest submission of its index.
pub fn status(plan: &Plan) -> Result<Vec<RunStatus>> {
    let subs = submissions(plan)?;
    let active = if subs.is_empty() {
        BTreeMap::new()
    } else {
        active_tasks()?
    };
    let mut latest: BTreeMap<usize, &str> = BTreeMap::new();
    for s in &subs {
        for &i in &s.indices {
            latest.insert(i, &s.job_id);
        }
    }
    Ok(plan
        .runs()
        .iter()
        .map(|run: &Run| {
            let task = latest.get(&run.index).map(|j| format!("{j}_{}", run.index));
            let state = if plan.is_done(run) {
                RunState::Done
            } else if let Some(t) = &task {
                if let Some(s) = active.get(t) {
                    RunState::Active(s.clone())
                } else {
                    let job = t.split('_').next().unwrap_or("");
                    let log = slurm_dir(plan).join("logs").join(format!("{job}_{}.out", run.index));
                    let why = match (finished_state(t), log.exists()) {
                        (Some(state), true) => format!("{state}, no completion marker; log {}", log.display()),
                        (Some(state), false) => format!("{state}, never started (no log)"),
                        // a task cancelled while pending leaves no record and no log
                        (None, false) => "left the queue without starting (no Slurm record, no log: cancelled while pending?)".into(),
                        (None, true) => format!("left the queue without a completion marker (no Slurm record); log {}", log.display()),
                    };
                    RunState::Failed(why)
                }
            } else {
                RunState::NotSubmitted
            };
            RunStatus {
                index: run.index,
                id: run.id.clone(),
                task,
                state,
            }
        })
        .collect())
}

/// Poll [`status`] every `poll` until no run is queued or running (bounded by `timeout`).
pub fn wait(plan: &Plan, timeout: Duration, poll: Duration) -> Result<Vec<RunStatus>> {
    let start = Instant::now();
    loop {
        let st = status(plan)?;
        let active = st
            .iter()
            .filter(|s| matches!(s.state, RunState::Active(_)))
            .count();
        if active == 0 {
            return Ok(st);
        }
        if start.elapsed() >= timeout {
            return Err(Error::Timeout {
                seconds: timeout.as_secs(),
                active,
            });
        }
        std::thread::sleep(poll);
    }
}

/// Submit every run that is neither done nor queued/running (first submission, or failed ones);
/// `None` when there is nothing to submit.
pub fn submit_pending(plan: &Plan, only_failed: bool) -> Result<Option<(String, Vec<usize>)>> {
    let st = status(plan)?;
    let indices: Vec<usize> = st
        .iter()
        .filter(|s| match &s.state {
            RunState::Failed(_) => true,
            RunState::NotSubmitted => !only_failed,
            RunState::Done | RunState::Active(_) => false,
        })
        .map(|s| s.index)
        .collect();
    if indices.is_empty() {
        return Ok(None);
    }
    let job = submit(plan, &indices)?;
    Ok(Some((job, indices)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_ranges() {
        assert_eq!(array_spec(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_spec(&[3, 1, 0, 7, 9, 10]), "0-1,3,7,9-10");
        assert_eq!(array_spec(&[5]), "5");
        assert_eq!(quote("a'b"), r"'a'\''b'");
    }

    /// sbatch's reading of one `#SBATCH` line's arguments, after `_get_argument` in Slurm's
    /// `src/sbatch/opt.c` (22.05, Debian's): quotes group, a backslash escapes the next
    /// character, an unquoted `#` ends the line.
    fn sbatch_arguments(line: &str) -> Vec<String> {
        let mut args = Vec::new();
        let mut chars = line.chars().peekable();
        loop {
            while chars.next_if(|c| c.is_whitespace()).is_some() {}
            if chars.peek().is_none_or(|&c| c == '#') {
                return args;
            }
            let (mut arg, mut quote, mut escape) = (String::new(), None, false);
            while let Some(&c) = chars.peek() {
                if quote.is_none() && !escape && (c.is_whitespace() || c == '#') {
                    break;
                }
                chars.next();
                if escape {
                    escape = false;
                    arg.push(c);
                } else if c == '\\' {
                    escape = true;
                } else if Some(c) == quote {
                    quote = None;
                } else if quote.is_none() && (c == '"' || c == '\'') {
                    quote = Some(c);
                } else {
                    arg.push(c);
                }
            }
            args.push(arg);
        }
    }

    fn plan_in(dir: &str) -> Plan {
        Plan {
            dir: PathBuf::from(dir),
            manifest: crate::plan::Manifest {
                study: crate::spec::StudyKind::Glmm,
                runs: Vec::new(),
            },
        }
    }

    /// Regression: `--output=<dir>/…` unquoted split at the space of a sweep folder and sbatch
    /// refused the script ("Invalid directive found in batch script").
    #[test]
    fn script_quotes_every_path_for_sbatch_and_bash() {
        let dir = r#"/tmp/my sweeps/it's "100%" $HOME #1"#;
        let exe = Path::new("/opt/sweep bin/sweep's");
        let cfg = SlurmConfig {
            partition: Some("debug".into()),
            ..SlurmConfig::default()
        };
        let script = Path::new("sweep.sbatch");
        let text = script_text(&plan_in(dir), &cfg, exe, script).unwrap();
        let directives: Vec<Vec<String>> = text
            .lines()
            .filter_map(|l| l.strip_prefix("#SBATCH"))
            .map(sbatch_arguments)
            .collect();
        let want = [
            "--job-name=sweep-it_s__100____HOME__1",
            "--cpus-per-task=1",
            "--mem=4G",
            "--time=01:00:00",
            "--partition=debug",
            r#"--output=/tmp/my sweeps/it's "100%%" $HOME #1/slurm/logs/%A_%a.out"#,
        ];
        assert_eq!(
            directives,
            want.map(|w| vec![w.to_string()]).to_vec(),
            "{text}"
        );
        assert!(
            text.contains(
                r#"--output="/tmp/my sweeps/it's \"100%%\" $HOME #1/slurm/logs/%A_%a.out""#
            ),
            "{text}"
        );
        // the exec line, as bash splits it: each path one word, as it is
        let exec = text.lines().find(|l| l.starts_with("exec ")).unwrap();
        let echo = exec.replacen("exec ", "printf '%s\\n' ", 1);
        let out = std::process::Command::new("bash")
            .args(["-c", &echo])
            .env("SLURM_ARRAY_TASK_ID", "3")
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        assert_eq!(
            String::from_utf8(out.stdout).unwrap(),
            format!("{}\nexec\n{dir}\n--index\n3\n--jobs\n1\n", exe.display()),
            "{exec}"
        );
    }

    #[test]
    fn script_refuses_what_an_sbatch_line_cannot_hold() {
        let cfg = SlurmConfig::default();
        let script = Path::new("sweep.sbatch");
        let exe = Path::new("/bin/sweep");
        for dir in [r"/tmp/a\b", "/tmp/a\nb"] {
            let e = script_text(&plan_in(dir), &cfg, exe, script).unwrap_err();
            assert!(e.to_string().contains("--output"), "{e}");
        }
        let cfg = SlurmConfig {
            partition: Some("debug\n#SBATCH --mem=1T".into()),
            ..SlurmConfig::default()
        };
        let e = script_text(&plan_in("/tmp/a"), &cfg, exe, script).unwrap_err();
        assert!(e.to_string().contains("slurm.partition"), "{e}");
    }
}
