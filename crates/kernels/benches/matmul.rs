//! The fixed-order kernel against `gemm` (the kernel it replaced in glmm-models) on the GLMM
//! models' shapes: batch 100 through the VAE's 300 / 400 layers, the classifier's 100 × 2 head.
//!   cargo bench -p kernels --bench matmul

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kernels::isa::Isa;
use kernels::{MatRef, matmul_with};

fn data(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) >> 8) as f32 / 16777216.0 - 0.5
        })
        .collect()
}

fn gemm_peer(c: &mut [f32], a: &[f32], b: &[f32], m: usize, k: usize, n: usize) {
    // SAFETY: row-major a (m × k), b (k × n), c (m × n), all of exactly that size.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            true,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("matmul");
    for &(m, k, n) in &[
        (100, 43, 300),
        (100, 300, 400),
        (100, 400, 40),
        (100, 100, 2),
        (1, 400, 300),
        (64, 300, 400),
    ] {
        let a = data(m * k, 1);
        let b = data(k * n, 2);
        let mut out = data(m * n, 3);
        let id = format!("{m}x{k}x{n}");
        g.bench_function(BenchmarkId::new("gemm", &id), |bch| {
            bch.iter(|| gemm_peer(&mut out, &a, &b, m, k, n))
        });
        for isa in Isa::available() {
            g.bench_function(BenchmarkId::new(isa.name(), &id), |bch| {
                bch.iter(|| {
                    matmul_with(
                        isa,
                        &mut out,
                        n,
                        MatRef::row_major(&a, k),
                        MatRef::row_major(&b, n),
                        m,
                        k,
                        n,
                        true,
                    )
                })
            });
        }
    }
    // The forward pass of a training step: B = Wᵀ of a row-major weight (packed first).
    for &(m, k, n) in &[(100, 300, 400), (100, 43, 300), (1, 300, 400)] {
        let a = data(m * k, 1);
        let w = data(n * k, 2);
        let mut out = data(m * n, 3);
        let id = format!("{m}x{k}x{n}_bt");
        for isa in Isa::available().into_iter().rev().take(1) {
            g.bench_function(BenchmarkId::new(isa.name(), &id), |bch| {
                bch.iter(|| {
                    matmul_with(
                        isa,
                        &mut out,
                        n,
                        MatRef::row_major(&a, k),
                        MatRef::transposed(&w, k),
                        m,
                        k,
                        n,
                        true,
                    )
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
