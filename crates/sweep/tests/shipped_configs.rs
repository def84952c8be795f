//! The sweep files under configs/sweeps/ parse and expand (their paths name real config fields).

#[test]
fn shipped_sweep_files_expand() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/sweeps");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let s = sweep::Sweep::load(&p).unwrap_or_else(|e| panic!("{e}"));
            let runs = s
                .expand(std::path::Path::new("/tmp/x"))
                .unwrap_or_else(|e| panic!("{e}"));
            // at least one run (configs/sweeps/glmm_paper.toml is the paper profile on seed 0 alone)
            assert!(!runs.is_empty(), "{}: no runs", p.display());
            n += 1;
        }
    }
    assert!(n >= 3, "found {n} sweep files in {}", dir.display());
}
