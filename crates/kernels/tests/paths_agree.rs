//! Property: for any shape, strides and values (subnormals, signed zeros, large exponents
//! included), every instruction set this CPU has gives the bits of the portable path.

use kernels::isa::Isa;
use kernels::{MatRef, matmul_with};
use proptest::prelude::*;

fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -4.0f32..4.0,
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => (-1.0f32..1.0).prop_map(|x| x * 1e-39), // subnormal range
        1 => (-1.0f32..1.0).prop_map(|x| x * 1e30),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
    #[test]
    fn every_isa_equals_scalar(
        m in 0usize..20, k in 0usize..40, n in 0usize..70,
        a_t in any::<bool>(), b_t in any::<bool>(), pad in 0usize..3, accumulate in any::<bool>(),
        seed in proptest::collection::vec(value(), 64),
    ) {
        let fill = |len: usize, off: usize| -> Vec<f32> {
            (0..len).map(|i| seed[(i * 7 + off) % seed.len()] * (1.0 + (i % 13) as f32 * 0.01)).collect()
        };
        // A stored row-major (rows k + pad apart) or transposed; likewise B.
        let (a_len, a_view_rs, a_view_cs) = if a_t { ((k.max(1)) * (m + pad), 1, m + pad) } else { (m * (k + pad), k + pad, 1) };
        let (b_len, b_view_rs, b_view_cs) = if b_t { ((n.max(1)) * (k + pad), 1, k + pad) } else { (k * (n + pad), n + pad, 1) };
        let a = fill(a_len.max(1), 1);
        let b = fill(b_len.max(1), 2);
        let ldc = n + pad;
        let c0 = fill((m * ldc).max(1), 3);
        let run = |isa: Isa| {
            let mut c = c0.clone();
            matmul_with(
                isa, &mut c, ldc,
                MatRef { data: &a, rs: a_view_rs, cs: a_view_cs },
                MatRef { data: &b, rs: b_view_rs, cs: b_view_cs },
                m, k, n, accumulate,
            );
            c
        };
        let want = run(Isa::Scalar);
        for isa in Isa::available() {
            let got = run(isa);
            for (i, (x, y)) in got.iter().zip(&want).enumerate() {
                prop_assert!(x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                    "{} at {}: {} vs scalar {}", isa, i, x, y);
            }
        }
    }
}

#[test]
fn the_paths_exercised_here_are_named() {
    // Which paths this machine could compare (the AVX-512 path needs an AVX-512 CPU).
    let names: Vec<_> = Isa::available().iter().map(|i| i.name()).collect();
    eprintln!("instruction sets compared with the portable path on this CPU: {names:?}");
    assert!(names.contains(&"scalar"));
}
