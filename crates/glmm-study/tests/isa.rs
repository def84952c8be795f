//! The same bits on any CPU (issue 27): the tiny study with the diffusion actor (its classifier
//! guidance, free guidance and best-of-N included), run with the float kernels forced to the
//! portable path and again at the best instruction set this CPU has, writes byte-identical
//! files, `summary.json` first; only `timings.json` and `provenance.json` (which names the
//! instruction set) differ. One test in this binary: it sets the process-wide level.

mod common;

use std::path::Path;

use common::{require_one_compute_thread, tiny, tiny_diffusion};
use glmm_study::{RunOptions, StudyConfig};
use kernels::isa::Isa;

#[test]
fn portable_and_best_instruction_sets_write_identical_files() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let run = |isa: Isa| {
        kernels::isa::force(isa).unwrap();
        let cfg = StudyConfig {
            diffusion: Some(tiny_diffusion()),
            ..tiny(&out)
        };
        glmm_study::run_with(&cfg, &RunOptions { jobs: 2 }, &|_| Box::new(())).unwrap();
        let p = study_kit::Provenance::read(&out)
            .unwrap()
            .expect("provenance.json");
        assert_eq!(p.isa, isa.name());
        assert_eq!(p.jobs, 2);
        let kept = tmp.path().join(isa.name());
        std::fs::rename(&out, &kept).unwrap();
        kept
    };
    let best = Isa::best_available();
    let low = run(Isa::Scalar);
    let high = run(best);
    eprintln!("compared {} with {}", Isa::Scalar, best);
    let keep = |rel: &Path| rel != Path::new("timings.json") && rel != Path::new("provenance.json");
    let (a, b) = (common::files(&low), common::files(&high));
    let names = |m: &std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>| {
        m.keys().filter(|k| keep(k)).cloned().collect::<Vec<_>>()
    };
    assert_eq!(names(&a), names(&b));
    assert!(
        a.contains_key(Path::new("summary.json")) && a.contains_key(Path::new("rollouts.json"))
    );
    for (rel, bytes) in a.iter().filter(|(k, _)| keep(k)) {
        assert!(
            b[rel] == *bytes,
            "{} differs between {} and {best}",
            rel.display(),
            Isa::Scalar
        );
    }
}
