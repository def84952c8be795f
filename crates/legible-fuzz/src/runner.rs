//! Running a target: inputs generated from the corpus, each fed to the parser on a worker thread
//! under `catch_unwind` and a per-input time limit; panics and hangs are findings, saved (and
//! shrunk) under `findings/<target>/` with a sidecar `.txt` naming the panic location and the
//! workspace frame that called into it.

use std::cell::{Cell, RefCell};
use std::collections::{BTreeMap, HashMap};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::mutate::mutate;
use crate::targets::{Outcome, Target, extension};

/// The corpus folder of the repository (`crates/legible-fuzz/corpus`).
pub fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

/// The findings folder of the repository (`crates/legible-fuzz/findings`).
pub fn findings_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("findings")
}

/// The workspace root (where `cargo run` is typed).
fn workspace_root() -> &'static Path {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    crate_dir
        .parent()
        .and_then(Path::parent)
        .unwrap_or(crate_dir)
}

/// The seed files of `target`: (file name, bytes), sorted by name.
pub fn load_corpus(corpus: &Path, target: &str) -> Result<Vec<(String, Vec<u8>)>> {
    let dir = corpus.join(target);
    let io = |source| Error::Io {
        path: dir.clone(),
        source,
    };
    let mut seeds = Vec::new();
    for entry in std::fs::read_dir(&dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name.ends_with(".md") {
            continue;
        }
        let bytes = std::fs::read(entry.path()).map_err(io)?;
        seeds.push((name, bytes));
    }
    seeds.sort();
    if seeds.is_empty() {
        return Err(Error::EmptyCorpus { path: dir });
    }
    Ok(seeds)
}

/// How a run goes.
#[derive(Debug, Clone)]
pub struct Options {
    /// Master seed: input `i` of target `t` comes from its own ChaCha8 stream of it.
    pub seed: u64,
    /// Inputs per target (the unmutated seeds first).
    pub iterations: u64,
    /// Stop a target after this much wall time, even before `iterations`.
    pub budget: Option<Duration>,
    /// Per-input time limit: an input running longer is a hang (the run stops).
    pub time_limit: Duration,
    /// Where findings are saved.
    pub findings: PathBuf,
    /// The seed corpus.
    pub corpus: PathBuf,
    /// Print progress to stderr every few seconds.
    pub progress: bool,
    /// Shrink each new panic's input (byte-range removal keeping the panic location).
    pub shrink: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            seed: 0,
            iterations: 300,
            budget: None,
            time_limit: Duration::from_secs(2),
            findings: findings_dir(),
            corpus: corpus_dir(),
            progress: false,
            shrink: true,
        }
    }
}

/// What went wrong with an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FindingKind {
    /// The parser panicked.
    Panic,
    /// The parser ran past the time limit.
    Hang,
}

/// One distinct finding (panics are distinct by panic location).
#[derive(Debug, Clone)]
pub struct Finding {
    /// Panic or hang.
    pub kind: FindingKind,
    /// The panic message (or "exceeded the time limit of …").
    pub message: String,
    /// `file:line:col` of the panic (workspace paths relative, registry paths as
    /// `registry/<crate>-<version>/...`).
    pub location: String,
    /// The innermost workspace frame on the panicking stack, outside this crate.
    pub workspace_frame: Option<String>,
    /// Which input first showed it (`(seed, index)` reproduces it with the same build).
    pub index: u64,
    /// The corpus file the input was mutated from.
    pub seed_name: String,
    /// The saved (shrunk) reproducer.
    pub saved: PathBuf,
    /// Its size in bytes.
    pub size: usize,
    /// How many inputs showed this finding.
    pub hits: u64,
    /// Already recorded in the findings folder before this run (an open issue, not new).
    pub known: bool,
}

/// The result of fuzzing one target.
#[derive(Debug, Clone)]
pub struct TargetReport {
    /// The target.
    pub target: &'static str,
    /// The crate owning its parser.
    pub owner: &'static str,
    /// Inputs tried.
    pub inputs: u64,
    /// Inputs the parser accepted.
    pub accepted: u64,
    /// Inputs refused with a typed error.
    pub rejected: u64,
    /// Distinct findings.
    pub findings: Vec<Finding>,
    /// A hang stopped the run (the worker thread is abandoned).
    pub stopped_by_hang: bool,
    /// Wall time.
    pub elapsed: Duration,
    /// Peak live heap during the run (0 without the counting allocator).
    pub peak_bytes: usize,
}

impl TargetReport {
    /// Findings not already recorded in the findings folder.
    pub fn new_findings(&self) -> impl Iterator<Item = &Finding> {
        self.findings.iter().filter(|f| !f.known)
    }
}

// ---- panic capture -------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct PanicRecord {
    message: String,
    location: String,
    frame: Option<String>,
}

thread_local! {
    static IN_TARGET: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<PanicRecord>> = const { RefCell::new(None) };
}

/// Workspace frame per panic location (a backtrace is captured once per location).
static FRAMES: Mutex<BTreeMap<String, Option<String>>> = Mutex::new(BTreeMap::new());

fn shorten(path: &str) -> String {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    if let Some(rest) = path.strip_prefix(&crates) {
        return format!("crates{rest}");
    }
    if let Some(rest) = path.strip_prefix("./crates/") {
        return format!("crates/{rest}");
    }
    if let Some(i) = path.find("/registry/src/") {
        let rest = &path[i + "/registry/src/".len()..];
        // Skip the index folder (index.crates.io-...).
        if let Some(j) = rest.find('/') {
            return format!("registry/{}", &rest[j + 1..]);
        }
    }
    path.to_string()
}

/// The backtrace's frames in workspace crates (other than this one) or registry dependencies,
/// innermost first: (function, `file:line:col` shortened by [`shorten`]).
fn frames(bt: &str) -> Vec<(String, String)> {
    let lines: Vec<&str> = bt.lines().collect();
    let mut out = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        let Some(at) = l.trim().strip_prefix("at ") else {
            continue;
        };
        let at = shorten(at);
        let ours = at.starts_with("crates/legible-fuzz/");
        if !ours && (at.starts_with("crates/") || at.starts_with("registry/")) {
            let func = lines[..k]
                .iter()
                .rev()
                .find_map(|p| p.trim().split_once(": ").map(|(_, f)| f.to_string()))
                .unwrap_or_default();
            out.push((func, at));
        }
    }
    out
}

/// The innermost frame in a workspace crate other than this one: `function at file:line`.
fn workspace_frame(bt: &str) -> Option<String> {
    frames(bt)
        .into_iter()
        .find(|(_, at)| at.starts_with("crates/"))
        .map(|(func, at)| format!("{func} at {at}"))
}

/// [`frames`], one `function` / `at file:line` pair of lines each.
fn relevant_frames(bt: &str) -> String {
    frames(bt)
        .into_iter()
        .map(|(func, at)| format!("  {func}\n      at {at}\n"))
        .collect()
}

fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_TARGET.with(Cell::get) {
                return default(info);
            }
            let message = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(non-string panic payload)".into());
            let location = info
                .location()
                .map(|l| format!("{}:{}:{}", shorten(l.file()), l.line(), l.column()))
                .unwrap_or_default();
            let known = FRAMES.lock().ok().and_then(|m| m.get(&location).cloned());
            let frame = match known {
                Some(f) => f,
                None => {
                    let bt = std::backtrace::Backtrace::force_capture().to_string();
                    let f = workspace_frame(&bt);
                    if let Ok(mut m) = FRAMES.lock() {
                        m.insert(location.clone(), f.clone());
                    }
                    f
                }
            };
            LAST_PANIC.with(|p| {
                *p.borrow_mut() = Some(PanicRecord {
                    message,
                    location,
                    frame,
                })
            });
        }));
    });
}

// ---- the input being run, for the allocation cap's report -----------------------------------

struct Current {
    target: &'static str,
    ext: &'static str,
    index: u64,
    seed: u64,
    input: Arc<Vec<u8>>,
    findings: PathBuf,
}

static CURRENT: Mutex<Option<Current>> = Mutex::new(None);

/// Saves the input being run as an allocation finding (called by [`crate::alloc`] before it
/// exits the process).
fn report_allocation(what: &str) {
    let guard = CURRENT.try_lock();
    let Some(cur) = guard.as_ref().ok().and_then(|g| g.as_ref()) else {
        eprintln!("legible-fuzz: allocation cap exceeded outside a target: {what}");
        return;
    };
    if !IN_TARGET.with(Cell::get) {
        eprintln!(
            "legible-fuzz: allocation cap exceeded in the harness itself (thread {:?}), not in a \
             target: {what}\n{}",
            std::thread::current().name(),
            std::backtrace::Backtrace::force_capture()
        );
        return;
    }
    let bt = std::backtrace::Backtrace::force_capture().to_string();
    let frames = relevant_frames(&bt);
    let dir = cur.findings.join(cur.target);
    let _ = std::fs::create_dir_all(&dir);
    let file = dir.join(format!(
        "alloc-seed{}-input{}.{}",
        cur.seed, cur.index, cur.ext
    ));
    let _ = std::fs::write(&file, cur.input.as_slice());
    let _ = std::fs::write(
        file.with_extension(format!("{}.txt", cur.ext)),
        format!(
            "target: {}\nkind: allocation\nmessage: {what}\nfound with: --target {} --seed {} (input {})\n\
             stack (workspace and dependency frames):\n{frames}",
            cur.target, cur.target, cur.seed, cur.index
        ),
    );
    eprintln!(
        "legible-fuzz: {}: input {} (seed {}) exceeded the allocation cap: {what}\n  saved: {}\n{frames}",
        cur.target,
        cur.index,
        cur.seed,
        file.display()
    );
}

// ---- the worker ------------------------------------------------------------------------------

struct Job {
    seed_name: String,
    input: Arc<Vec<u8>>,
}

type Done = std::result::Result<Outcome, PanicRecord>;

struct Worker {
    jobs: Sender<Job>,
    done: Receiver<Done>,
}

impl Worker {
    fn spawn(target: Arc<dyn Target>) -> Result<Self> {
        let (jobs, job_rx) = mpsc::channel::<Job>();
        let (done_tx, done) = mpsc::channel::<Done>();
        let scratch = tempfile::tempdir().map_err(|source| Error::Io {
            path: std::env::temp_dir(),
            source,
        })?;
        std::thread::Builder::new()
            .name(format!("fuzz-{}", target.name()))
            .stack_size(16 << 20)
            .spawn(move || {
                for job in job_rx {
                    IN_TARGET.with(|c| c.set(true));
                    let r = catch_unwind(AssertUnwindSafe(|| {
                        target.run(&job.seed_name, &job.input, scratch.path())
                    }));
                    IN_TARGET.with(|c| c.set(false));
                    let r = r.map_err(|_| {
                        LAST_PANIC
                            .with(|p| p.borrow_mut().take())
                            .unwrap_or(PanicRecord {
                                message: "(panic without record)".into(),
                                location: String::new(),
                                frame: None,
                            })
                    });
                    if done_tx.send(r).is_err() {
                        break;
                    }
                }
            })
            .map_err(|source| Error::Io {
                path: PathBuf::from("<worker thread>"),
                source,
            })?;
        Ok(Self { jobs, done })
    }

    /// Runs one input; `None` on a hang.
    fn run(&self, seed_name: &str, input: Arc<Vec<u8>>, limit: Duration) -> Option<Done> {
        self.jobs
            .send(Job {
                seed_name: seed_name.to_string(),
                input,
            })
            .ok()?;
        // Timeout (a hang) or a dead worker.
        self.done.recv_timeout(limit).ok()
    }
}

// ---- inputs ----------------------------------------------------------------------------------

#[derive(Clone, Copy)]
struct FuzzStream;

impl study_kit::seeds::Stream for FuzzStream {
    fn id(self) -> u64 {
        0xF2
    }
}

/// Input `index` of `target` for master `seed`: (corpus file it came from, bytes). Inputs
/// `0..seeds.len()` are the seeds themselves.
pub fn input(
    target: &dyn Target,
    seeds: &[(String, Vec<u8>)],
    seed: u64,
    index: u64,
) -> (String, Vec<u8>) {
    if let Some((n, b)) = usize::try_from(index).ok().and_then(|i| seeds.get(i)) {
        return (n.clone(), b.clone());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(study_kit::seeds::derive(
        seed,
        FuzzStream,
        target.id(),
        index,
    ));
    let k = rng.random_range(0..seeds.len());
    let all: Vec<&[u8]> = seeds.iter().map(|(_, b)| b.as_slice()).collect();
    (
        seeds[k].0.clone(),
        mutate(&mut rng, &seeds[k].1, &all, target.format()),
    )
}

// ---- findings on disk ------------------------------------------------------------------------

fn short_hash(s: &str) -> String {
    // FNV-1a, stable across builds.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    format!("{:08x}", h >> 32)
}

/// Panic locations already recorded for `target` (sidecar lines `location: ...`).
pub fn known_locations(findings: &Path, target: &str) -> Vec<String> {
    let Ok(rd) = std::fs::read_dir(findings.join(target)) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in rd.flatten() {
        if e.path().extension().is_some_and(|x| x == "txt")
            && let Ok(t) = std::fs::read_to_string(e.path())
        {
            out.extend(
                t.lines()
                    .filter_map(|l| l.strip_prefix("location: "))
                    .map(str::to_string),
            );
        }
    }
    out
}

fn save_finding(
    opts: &Options,
    target: &dyn Target,
    f: &Finding,
    input: &[u8],
    original_len: usize,
) -> Result<PathBuf> {
    let dir = opts.findings.join(target.name());
    let io = |source| Error::Io {
        path: dir.clone(),
        source,
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let kind = match f.kind {
        FindingKind::Panic => "panic",
        FindingKind::Hang => "hang",
    };
    let ext = extension(target.format());
    let path = dir.join(format!("{kind}-{}.{ext}", short_hash(&f.location)));
    std::fs::write(&path, input).map_err(io)?;
    let side = format!(
        "target: {}\nowner: {}\nkind: {kind}\nlocation: {}\nmessage: {}\nworkspace frame: {}\n\
         found with: --target {} --seed {} (input {}, mutated from {}, {} bytes, shrunk to {})\n\
         replay: cargo run --release -p legible-fuzz -- --replay {}\n",
        target.name(),
        target.owner(),
        f.location,
        f.message.replace('\n', " "),
        f.workspace_frame.as_deref().unwrap_or("-"),
        target.name(),
        opts.seed,
        f.index,
        f.seed_name,
        original_len,
        input.len(),
        path.strip_prefix(workspace_root())
            .unwrap_or(&path)
            .display(),
    );
    std::fs::write(path.with_extension(format!("{ext}.txt")), side).map_err(io)?;
    Ok(path)
}

/// Shrinks `input` by removing byte ranges (halving sizes) while it still panics at `location`.
fn shrink(
    worker: &Worker,
    seed_name: &str,
    input: Vec<u8>,
    location: &str,
    limit: Duration,
) -> Vec<u8> {
    let start = Instant::now();
    let mut best = input;
    let mut chunk = best.len() / 2;
    let mut tries = 0;
    while chunk >= 1 && tries < 600 && start.elapsed() < Duration::from_secs(20) {
        let mut off = 0;
        let mut progressed = false;
        while off < best.len() && tries < 600 {
            let end = (off + chunk).min(best.len());
            let mut cand = best[..off].to_vec();
            cand.extend_from_slice(&best[end..]);
            tries += 1;
            match worker.run(seed_name, Arc::new(cand.clone()), limit) {
                Some(Err(p)) if p.location == location => {
                    best = cand;
                    progressed = true;
                }
                Some(_) => off += chunk,
                None => return best,
            }
        }
        if !progressed {
            chunk /= 2;
        }
    }
    best
}

// ---- the run ---------------------------------------------------------------------------------

/// Fuzzes `target` with `opts`.
pub fn run_target(target: Arc<dyn Target>, opts: &Options) -> Result<TargetReport> {
    install_panic_hook();
    crate::alloc::set_reporter(report_allocation);
    let seeds = load_corpus(&opts.corpus, target.name())?;
    let known = known_locations(&opts.findings, target.name());
    let worker = Worker::spawn(target.clone())?;
    let start = Instant::now();
    let mut last_progress = Instant::now();
    crate::alloc::reset_peak();
    let mut report = TargetReport {
        target: target.name(),
        owner: target.owner(),
        inputs: 0,
        accepted: 0,
        rejected: 0,
        findings: Vec::new(),
        stopped_by_hang: false,
        elapsed: Duration::ZERO,
        peak_bytes: 0,
    };
    let mut by_location: HashMap<String, usize> = HashMap::new();
    for index in 0..opts.iterations {
        if opts.budget.is_some_and(|b| start.elapsed() >= b) {
            break;
        }
        let (seed_name, bytes) = input(target.as_ref(), &seeds, opts.seed, index);
        let bytes = Arc::new(bytes);
        if let Ok(mut c) = CURRENT.lock() {
            *c = Some(Current {
                target: target.name(),
                ext: extension(target.format()),
                index,
                seed: opts.seed,
                input: bytes.clone(),
                findings: opts.findings.clone(),
            });
        }
        report.inputs += 1;
        match worker.run(&seed_name, bytes.clone(), opts.time_limit) {
            Some(Ok(Outcome::Accepted)) => report.accepted += 1,
            Some(Ok(Outcome::Rejected(_))) => report.rejected += 1,
            Some(Err(p)) => {
                if let Some(&k) = by_location.get(&p.location) {
                    report.findings[k].hits += 1;
                    continue;
                }
                let small = if opts.shrink {
                    shrink(
                        &worker,
                        &seed_name,
                        bytes.to_vec(),
                        &p.location,
                        opts.time_limit,
                    )
                } else {
                    bytes.to_vec()
                };
                let mut f = Finding {
                    kind: FindingKind::Panic,
                    known: known.contains(&p.location),
                    message: p.message,
                    location: p.location.clone(),
                    workspace_frame: p.frame,
                    index,
                    seed_name: seed_name.clone(),
                    saved: PathBuf::new(),
                    size: small.len(),
                    hits: 1,
                };
                if !f.known {
                    f.saved = save_finding(opts, target.as_ref(), &f, &small, bytes.len())?;
                }
                if opts.progress {
                    eprintln!(
                        "  {}: {} panic at {} ({}): {}",
                        target.name(),
                        if f.known { "known" } else { "NEW" },
                        f.location,
                        f.workspace_frame.as_deref().unwrap_or("-"),
                        f.message
                    );
                }
                by_location.insert(p.location, report.findings.len());
                report.findings.push(f);
            }
            None => {
                let mut f = Finding {
                    kind: FindingKind::Hang,
                    message: format!("exceeded the time limit of {:?}", opts.time_limit),
                    location: format!("hang in {}", target.name()),
                    workspace_frame: None,
                    index,
                    seed_name: seed_name.clone(),
                    saved: PathBuf::new(),
                    size: bytes.len(),
                    hits: 1,
                    known: false,
                };
                f.saved = save_finding(opts, target.as_ref(), &f, &bytes, bytes.len())?;
                eprintln!(
                    "  {}: HANG on input {index} (saved {}); stopping this target",
                    target.name(),
                    f.saved.display()
                );
                report.findings.push(f);
                report.stopped_by_hang = true;
                break;
            }
        }
        if opts.progress && last_progress.elapsed() >= Duration::from_secs(10) {
            last_progress = Instant::now();
            let secs = start.elapsed().as_secs_f64();
            eprintln!(
                "  {}: {} inputs ({:.0}/s), {} accepted, {} rejected, {} findings, peak heap {} MiB",
                target.name(),
                report.inputs,
                report.inputs as f64 / secs,
                report.accepted,
                report.rejected,
                report.findings.len(),
                crate::alloc::peak_bytes() >> 20
            );
        }
    }
    if let Ok(mut c) = CURRENT.lock() {
        *c = None;
    }
    report.elapsed = start.elapsed();
    report.peak_bytes = crate::alloc::peak_bytes();
    if report.stopped_by_hang {
        // The worker is stuck: leave it (its channel is dropped with `worker`).
        std::mem::forget(worker);
    }
    Ok(report)
}

/// Runs one file through `target` (replaying a finding): the outcome, or the panic's message and
/// location as an error string.
pub fn replay(
    target: Arc<dyn Target>,
    file: &Path,
    limit: Duration,
) -> Result<std::result::Result<Outcome, String>> {
    install_panic_hook();
    let bytes = std::fs::read(file).map_err(|source| Error::Io {
        path: file.to_path_buf(),
        source,
    })?;
    // The seed name decides the config type / model kind: take it from the sidecar or the name.
    let side = std::fs::read_to_string(format!("{}.txt", file.display())).unwrap_or_default();
    let seed_name = side
        .split("mutated from ")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .map(str::to_string)
        .unwrap_or_else(|| {
            file.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into()
        });
    let worker = Worker::spawn(target)?;
    Ok(match worker.run(&seed_name, Arc::new(bytes), limit) {
        Some(Ok(o)) => Ok(o),
        Some(Err(p)) => Err(format!(
            "panic at {} ({}): {}",
            p.location,
            p.frame.as_deref().unwrap_or("-"),
            p.message
        )),
        None => Err(format!("hang: exceeded {limit:?}")),
    })
}
