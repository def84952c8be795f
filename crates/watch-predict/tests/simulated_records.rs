//! The committed simulated-participant records (`docs/watch_predict/simulated_*`, written by
//! `cargo run --release --example watch_predict_simulate -- --stimuli
//! crates/watch-predict/tests/fixtures/seed0_trimmed --participants 24 --observer OBSERVER --out
//! docs/watch_predict/simulated_OBSERVER --figures`) are what this code computes: the same
//! `summary.json` and `tables.txt`, byte for byte.

use std::path::Path;

use busch_study::{ObserverModel, ObserverParams};
use watch_predict::{
    AnalysisConfig, Design, StimulusSet, analyse, dragan_posterior_observer, simulate_participants,
    write_outputs,
};

#[test]
fn the_committed_simulated_records_are_this_codes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let set = StimulusSet::load(&root.join("tests/fixtures/seed0_trimmed")).unwrap();
    let beta = set
        .posterior_beta
        .expect("the fixture records the study's β");
    let dt = set.stimuli[0].dt;
    for (name, params) in [
        ("dragan", dragan_posterior_observer(beta, dt)),
        (
            "dragan_memory",
            ObserverParams {
                model: ObserverModel::DraganMemory,
                frame_dt: dt,
                beta,
                ..ObserverParams::default()
            },
        ),
    ] {
        let answers = simulate_participants(&Design::default(), &set, 24, &params).unwrap();
        let summary = analyse(&answers, &set, &AnalysisConfig::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write_outputs(dir.path(), &summary, false).unwrap();
        let committed = root.join(format!("../../docs/watch_predict/simulated_{name}"));
        for f in ["summary.json", "tables.txt"] {
            let want = std::fs::read(committed.join(f)).unwrap();
            let got = std::fs::read(dir.path().join(f)).unwrap();
            assert!(
                got == want,
                "{name}/{f} differs from the committed record: regenerate it"
            );
        }
    }
}
