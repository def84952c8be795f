//! The browser studies with real participants: Busch et al.'s button-press study and, with
//! `--watch`, the watch-and-predict experiment over a GLMM study's recorded rollouts.
//!
//! ```text
//! cargo run --release --example busch_study_server -- --db study.sqlite [--addr 127.0.0.1:8080]
//!     [--token TOKEN] [--export export] [--seed 2016]
//!     [--watch results/glmm_two_blocks [--design design.json]] [--config server.json]
//! ```
//!
//! Prints the experimenter URL (create participants there; each gets its own link) and the
//! recruitment links (Prolific's and a generic `?pid=`).

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use legible::busch_web::{App, ServerHandle, WatchConfig, WebConfig, random_token};

/// The browser experiments' server.
#[derive(Parser, Debug)]
struct Args {
    /// The whole server configuration (`WebConfig` as JSON: addr, db, token, study, watch,
    /// online: trusted_proxy, tls, max_sessions_per_client, join_experiment); the other flags
    /// override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// SQLite database (created if missing) [default: study.sqlite, or the config's].
    #[arg(long)]
    db: Option<PathBuf>,
    /// Address to listen on; anything but loopback needs --token [default: 127.0.0.1:8080].
    #[arg(long)]
    addr: Option<SocketAddr>,
    /// Experimenter token (>= 16 characters of [A-Za-z0-9_-]); generated if absent.
    #[arg(long)]
    token: Option<String>,
    /// Folder of the experimenter's export [default: export].
    #[arg(long)]
    export: Option<PathBuf>,
    /// Master seed of the Busch study (button orders and PI^BB samples of the participants).
    #[arg(long)]
    seed: Option<u64>,
    /// Run the watch-and-predict experiment on this `glmm_two_blocks` (or sweep) output folder.
    #[arg(long)]
    watch: Option<PathBuf>,
    /// The watch-and-predict design (`Design` as JSON) [default: the config's, or Design::default].
    #[arg(long, requires = "watch")]
    design: Option<PathBuf>,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &PathBuf) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("parsing {}", path.display()))
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut cfg: WebConfig = match &args.config {
        Some(p) => read_json(p)?,
        None => WebConfig::default(),
    };
    if let Some(v) = args.db {
        cfg.db = v;
    }
    if let Some(v) = args.addr {
        cfg.addr = v;
    }
    if let Some(v) = &args.token {
        cfg.token = Some(v.clone());
    }
    if let Some(v) = args.export {
        cfg.export_dir = v;
    }
    if let Some(v) = args.seed {
        cfg.study.seed = v;
    }
    if let Some(stimuli) = args.watch {
        let design = match &args.design {
            Some(p) => read_json(p)?,
            None => cfg
                .watch
                .as_ref()
                .map(|w| w.design.clone())
                .unwrap_or_default(),
        };
        let analysis = cfg
            .watch
            .as_ref()
            .map(|w| w.analysis.clone())
            .unwrap_or_default();
        cfg.watch = Some(WatchConfig {
            stimuli,
            design,
            analysis,
        });
    }
    let token = match &cfg.token {
        Some(t) => t.clone(),
        None => random_token()?,
    };
    let db = cfg.db.clone();
    let scheme = if cfg.online.tls.is_some() {
        "https"
    } else {
        "http"
    };
    let server = ServerHandle::start(App::new(cfg, token.clone())?)?;
    let app = server.app();
    let base = format!("{scheme}://{}", server.addr());
    println!("database:       {}", db.display());
    println!("experimenter:   {base}/experimenter?token={token}");
    println!("participants:   links are shown on the experimenter page");
    println!(
        "recruitment:    {base}/join/{}?pid=<id> ({} participants)",
        app.entry_key(),
        app.config().online.join_experiment
    );
    println!("Prolific:       {base}{}", app.prolific_link());
    println!("Ctrl-C stops the server; a restart resumes every participant.");
    server.wait();
    Ok(())
}
