//! legible-stats benches: the study statistics at the papers' sample sizes (moved from
//! glmm-metrics' `metrics` bench with the statistics; same names and inputs).
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench -p legible-stats --bench stats`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use legible_stats::{mann_whitney_u, welch_t_test, wilcoxon_signed_rank};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Busch's sample sizes: 9 subjects paired (Wilcoxon), 9 vs 9 (Mann–Whitney U exact rule does not
/// apply, normal approximation), 30 trials per policy (Welch).
fn study_statistics(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut sample = |n: usize, mu: f64| -> Vec<f64> {
        (0..n).map(|_| mu + rng.random_range(-1.0..1.0)).collect()
    };
    let (a9, b9) = (sample(9, 4.4), sample(9, 3.6));
    let (a30, b30) = (sample(30, 4.0), sample(30, 3.5));
    c.bench_function("wilcoxon_9", |b| {
        b.iter(|| black_box(wilcoxon_signed_rank(black_box(&a9), &b9).unwrap()))
    });
    c.bench_function("mann_whitney_9_9", |b| {
        b.iter(|| black_box(mann_whitney_u(black_box(&a9), &b9).unwrap()))
    });
    c.bench_function("welch_30_30", |b| {
        b.iter(|| black_box(welch_t_test(black_box(&a30), &b30).unwrap()))
    });
}

criterion_group!(benches, study_statistics);
criterion_main!(benches);
