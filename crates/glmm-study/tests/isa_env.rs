//! A bad `LEGIBLE_ISA` is a typed error before any work (issue 27). One test in this binary: it
//! sets the process environment.

mod common;

#[test]
fn an_unknown_instruction_set_stops_the_run_before_anything_is_written() {
    // SAFETY: the only test of this binary; no other thread reads or writes the environment.
    unsafe { std::env::set_var("LEGIBLE_ISA", "sse9") };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let err = glmm_study::run(&common::tiny(&out)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("LEGIBLE_ISA = \"sse9\""), "{msg}");
    assert!(matches!(err, glmm_study::Error::Isa(_)), "{err:?}");
    assert!(!out.exists(), "the run wrote {out:?} before refusing");
}
