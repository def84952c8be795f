//! Busch et al.'s button-press study with real participants, in the browser.
//!
//! ```text
//! cargo run --release --example busch_study_server -- --db study.sqlite [--addr 127.0.0.1:8080]
//!     [--token TOKEN] [--export export] [--seed 2016]
//! ```
//!
//! Prints the experimenter URL (create participants there; each gets its own link).

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use legible::busch_study::StudyConfig;
use legible::busch_web::{App, ServerHandle, WebConfig, random_token};

/// The browser experiment's server.
#[derive(Parser, Debug)]
struct Args {
    /// SQLite database (created if missing).
    #[arg(long, default_value = "study.sqlite")]
    db: PathBuf,
    /// Address to listen on; anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// Experimenter token (>= 16 characters of [A-Za-z0-9_-]); generated if absent.
    #[arg(long)]
    token: Option<String>,
    /// Folder of the experimenter's export.
    #[arg(long, default_value = "export")]
    export: PathBuf,
    /// Master seed (button orders and PI^BB samples of the participants).
    #[arg(long, default_value_t = StudyConfig::default().seed)]
    seed: u64,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let cfg = WebConfig {
        addr: args.addr,
        db: args.db.clone(),
        token: args.token.clone(),
        export_dir: args.export,
        study: StudyConfig {
            seed: args.seed,
            ..StudyConfig::default()
        },
        ..WebConfig::default()
    };
    let token = match &args.token {
        Some(t) => t.clone(),
        None => random_token()?,
    };
    let server = ServerHandle::start(App::new(cfg, token.clone())?)?;
    let base = format!("http://{}", server.addr());
    println!("database:       {}", args.db.display());
    println!("experimenter:   {base}/experimenter?token={token}");
    println!("participants:   {base}/p/<id>?key=<key> (links are shown on the experimenter page)");
    println!("Ctrl-C stops the server; a restart resumes every participant.");
    server.wait();
    Ok(())
}
