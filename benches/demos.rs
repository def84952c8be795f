//! Demonstration benches (issue 4): `make_demos_280` — the scripted demonstrator generating the
//! GLMM stand-in set of 280 successful two-block demos in the simulator (target: well under 10 s).
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench demos`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use legible::demonstrator::make_demos;
use legible::robomimic::Dataset;

fn bench_make_demos(c: &mut Criterion) {
    let mut g = c.benchmark_group("demos");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(30))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("make_demos_280", |b| {
        b.iter(|| make_demos(black_box(280), black_box(0)).unwrap())
    });
    g.finish();

    // Writing and reading the 280-demo file (robomimic layout).
    let demos = make_demos(280, 0).unwrap();
    let ds = Dataset::new(demos, serde_json::json!({"env_name": "TwoBlockPick"}));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("demos.hdf5");
    // Written once up front so `read_280` also runs on its own (`cargo bench --bench demos -- read_280`).
    ds.write_atomic(&path).unwrap();
    let mut g = c.benchmark_group("dataset");
    g.sample_size(10);
    g.bench_function("write_atomic_280", |b| {
        b.iter(|| ds.write_atomic(&path).unwrap())
    });
    g.bench_function("read_280", |b| {
        b.iter(|| Dataset::read(black_box(&path)).unwrap())
    });
    g.finish();
}

/// criterion draws its HTML plots with plotters, whose text backend (`ab_glyph`) has no system
/// fonts: register glmm-sim's bundled font first.
fn config() -> Criterion {
    legible::figures::register_fonts();
    Criterion::default()
}

criterion_group! {
    name = benches;
    config = config();
    targets = bench_make_demos
}
criterion_main!(benches);
