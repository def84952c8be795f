//! `C (+)= A · B` in f32 with one order of operations on every path.
//!
//! # The rule
//! Every output element is one chain of fused multiply-adds, sequential over `k`:
//!
//! ```text
//! acc = if accumulate { C[i][j] } else { 0.0 }
//! for p in 0..k { acc = fma(A[i][p], B[p][j], acc) }      // one rounding per term
//! C[i][j] = acc
//! ```
//!
//! The vector paths put *different output columns* in the lanes of a register and never split
//! the sum over `k`, so the width of the register (8 lanes for AVX2, 16 for AVX-512, 1 for the
//! portable path) changes how many elements are computed at once, never which operations make an
//! element or in which order. A fused multiply-add is correctly rounded by IEEE 754 on every path
//! (the portable path's `f32::mul_add` is the correctly rounded `fmaf` where the CPU has no FMA),
//! so all paths give the same bits, for any shape, stride and thread count (the kernel is
//! single-threaded; callers that split work split it by whole output elements).
//!
//! The operands are general-stride views ([`MatRef`]); when `B`'s columns are not contiguous
//! (`B = Wᵀ` of a row-major weight) it is first copied into a contiguous buffer of this thread,
//! which moves numbers and changes none.

#[cfg(target_arch = "x86_64")]
mod x86;

use std::cell::RefCell;

use crate::isa::{self, Isa};

/// A read-only f32 matrix view: element `(r, c)` is `data[r * rs + c * cs]`.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    /// The backing slice.
    pub data: &'a [f32],
    /// Distance between rows.
    pub rs: usize,
    /// Distance between columns.
    pub cs: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major matrix whose rows are `row_stride` apart.
    pub fn row_major(data: &'a [f32], row_stride: usize) -> Self {
        Self {
            data,
            rs: row_stride,
            cs: 1,
        }
    }

    /// The transpose of a row-major matrix whose rows are `row_stride` apart.
    pub fn transposed(data: &'a [f32], row_stride: usize) -> Self {
        Self {
            data,
            rs: 1,
            cs: row_stride,
        }
    }

    /// Whether every element of a `rows × cols` view lies inside `data`.
    fn covers(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || self.data.len() > (rows - 1) * self.rs + (cols - 1) * self.cs
    }
}

/// `c[i * ldc + j] (+)= Σ_p a(i, p) · b(p, j)` for `i < m`, `j < n`, by the rule of this module,
/// on the instruction set [`isa::active`] chose.
///
/// # Panics
/// If a view does not cover its `m × k`, `k × n` or `m × n` extent, or `ldc < n` with `m > 1`
/// (a caller's indexing bug, like an out-of-range slice index).
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    c: &mut [f32],
    ldc: usize,
    a: MatRef<'_>,
    b: MatRef<'_>,
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    matmul_with(isa::active(), c, ldc, a, b, m, k, n, accumulate)
}

thread_local! {
    /// `B` made contiguous when its columns are strided (grown on demand, never shrunk).
    static PACKED_B: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `matmul.rs` on a given instruction set (tests and benches compare the paths with it).
///
/// # Panics
/// As `matmul.rs`, and if this CPU lacks `isa` ([`Isa::is_available`]).
#[allow(clippy::too_many_arguments)]
pub fn matmul_with(
    isa: Isa,
    c: &mut [f32],
    ldc: usize,
    a: MatRef<'_>,
    b: MatRef<'_>,
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    // Nothing is read from A and B when C is empty or k = 0, so their extents are not checked.
    let reads = m > 0 && n > 0 && k > 0;
    assert!(
        !reads || a.covers(m, k),
        "matmul: A does not cover {m} × {k} (len {}, strides {} / {})",
        a.data.len(),
        a.rs,
        a.cs
    );
    assert!(
        !reads || b.covers(k, n),
        "matmul: B does not cover {k} × {n} (len {}, strides {} / {})",
        b.data.len(),
        b.rs,
        b.cs
    );
    assert!(
        m <= 1 || ldc >= n,
        "matmul: C's row stride {ldc} is below its width {n}"
    );
    assert!(
        m == 0 || n == 0 || c.len() >= (m - 1) * ldc + n,
        "matmul: C (len {}) does not cover {m} × {n} with row stride {ldc}",
        c.len()
    );
    assert!(isa.is_available(), "matmul: this CPU lacks {isa}");
    if m == 0 || n == 0 {
        return;
    }
    if b.cs == 1 || k == 0 {
        run(isa, c, ldc, a, b.data, b.rs, m, k, n, accumulate);
    } else {
        PACKED_B.with(|cell| {
            let mut packed = cell.borrow_mut();
            pack_rows(&mut packed, b, k, n);
            run(isa, c, ldc, a, &packed, n, m, k, n, accumulate);
        });
    }
}

/// Copies the `k × n` view `b` into `out`, row-major (`out[p * n + j] = b(p, j)`). The copy runs
/// over tiles of 16 columns so the source lines of a tile stay in L1 while `p` sweeps: for
/// `B = Wᵀ` of a row-major weight (the forward pass of every training step) it reads 16 weight
/// rows side by side instead of striding through all of them for every `p`.
fn pack_rows(out: &mut Vec<f32>, b: MatRef<'_>, k: usize, n: usize) {
    const TILE: usize = 16;
    out.clear();
    out.resize(k * n, 0.0);
    #[cfg(target_arch = "x86_64")]
    if b.rs == 1 && Isa::Avx2.is_available() {
        // SAFETY: AVX2 is available; `matmul_with` checked that `b` covers k × n, i.e.
        // `(n - 1) · cs + (k - 1) < b.data.len()` (k, n > 0 here); `out` holds k · n.
        unsafe { x86::pack_transposed_avx2(out, b.data, b.cs, k, n) };
        return;
    }
    let mut j0 = 0;
    while j0 < n {
        let w = TILE.min(n - j0);
        for (p, dst) in out.chunks_exact_mut(n).enumerate() {
            let src = &b.data[p * b.rs + j0 * b.cs..];
            for (jj, d) in dst[j0..j0 + w].iter_mut().enumerate() {
                *d = src[jj * b.cs];
            }
        }
        j0 += w;
    }
}

/// Dispatch with `B` row-major (`ldb` apart, columns contiguous); extents checked by the caller.
#[allow(clippy::too_many_arguments)]
fn run(
    isa: Isa,
    c: &mut [f32],
    ldc: usize,
    a: MatRef<'_>,
    b: &[f32],
    ldb: usize,
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            // SAFETY: `matmul_with` checked that the CPU has AVX-512F and that `a` covers m × k,
            // `b` (row stride `ldb`, unit column stride) covers k × n and `c` covers m × n with
            // row stride `ldc` ≥ n; the kernel reads and writes only inside those extents.
            unsafe { x86::avx512::matmul(c, ldc, a, b, ldb, m, k, n, accumulate) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            // SAFETY: as above, with AVX2 and FMA checked.
            unsafe { x86::avx2::matmul(c, ldc, a, b, ldb, m, k, n, accumulate) }
        }
        _ => scalar(c, ldc, a, b, ldb, m, k, n, accumulate),
    }
}

/// The portable path, and the reference the vector paths are tested against.
#[allow(clippy::too_many_arguments)]
fn scalar(
    c: &mut [f32],
    ldc: usize,
    a: MatRef<'_>,
    b: &[f32],
    ldb: usize,
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    for i in 0..m {
        let row = &mut c[i * ldc..i * ldc + n];
        for (j, out) in row.iter_mut().enumerate() {
            let mut acc = if accumulate { *out } else { 0.0 };
            for p in 0..k {
                acc = a.data[i * a.rs + p * a.cs].mul_add(b[p * ldb + j], acc);
            }
            *out = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64, n: usize) -> Vec<f32> {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    /// The rule written out in f64-free plain code: the definition the paths must equal.
    fn definition(a: &[f32], b: &[f32], c0: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut c = c0.to_vec();
        for i in 0..m {
            for j in 0..n {
                let mut acc = c[i * n + j];
                for p in 0..k {
                    acc = a[i * k + p].mul_add(b[p * n + j], acc);
                }
                c[i * n + j] = acc;
            }
        }
        c
    }

    #[test]
    fn every_path_equals_the_definition_bit_for_bit() {
        // Shapes around every block edge: one row, 100 × 2 outputs, widths below, at and above
        // one and two registers of 8 and 16 lanes, k = 0 and k = 1.
        let shapes = [
            (1, 7, 1),
            (1, 400, 300),
            (100, 100, 2),
            (100, 2, 100),
            (7, 0, 5),
            (5, 1, 33),
            (13, 29, 15),
            (6, 17, 16),
            (7, 9, 17),
            (9, 31, 31),
            (12, 40, 32),
            (25, 64, 47),
            (3, 5, 64),
            (17, 23, 65),
        ];
        for (s, &(m, k, n)) in shapes.iter().enumerate() {
            let a = lcg(3 * s as u64, m * k);
            let b = lcg(3 * s as u64 + 1, k * n);
            let c0 = lcg(3 * s as u64 + 2, m * n);
            let want = definition(&a, &b, &c0, m, k, n);
            for isa in Isa::available() {
                let mut c = c0.clone();
                matmul_with(
                    isa,
                    &mut c,
                    n,
                    MatRef::row_major(&a, k),
                    MatRef::row_major(&b, n),
                    m,
                    k,
                    n,
                    true,
                );
                let same = c.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{isa}, {m} × {k} × {n}: differs from the definition");
                let mut z = vec![f32::NAN; m * n];
                matmul_with(
                    isa,
                    &mut z,
                    n,
                    MatRef::row_major(&a, k),
                    MatRef::row_major(&b, n),
                    m,
                    k,
                    n,
                    false,
                );
                let want0 = definition(&a, &b, &vec![0.0; m * n], m, k, n);
                let same = z
                    .iter()
                    .zip(&want0)
                    .all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{isa}, {m} × {k} × {n}, overwrite: differs");
            }
        }
    }

    #[test]
    fn strided_and_transposed_views_equal_their_copies() {
        let (m, k, n) = (11, 19, 21);
        // A transposed (k × m storage), B transposed (n × k storage), C with a wider stride.
        let at = lcg(7, k * m);
        let bt = lcg(8, n * k);
        let a: Vec<f32> = (0..m * k).map(|x| at[(x % k) * m + x / k]).collect();
        let b: Vec<f32> = (0..k * n).map(|x| bt[(x % n) * k + x / n]).collect();
        let want = definition(&a, &b, &vec![0.0; m * n], m, k, n);
        for isa in Isa::available() {
            let ldc = n + 3;
            let mut c = vec![-7.0f32; m * ldc];
            matmul_with(
                isa,
                &mut c,
                ldc,
                MatRef::transposed(&at, m),
                MatRef::transposed(&bt, k),
                m,
                k,
                n,
                false,
            );
            for i in 0..m {
                for j in 0..ldc {
                    let got = c[i * ldc + j];
                    if j < n {
                        assert_eq!(got.to_bits(), want[i * n + j].to_bits(), "{isa} ({i}, {j})");
                    } else {
                        assert_eq!(got, -7.0, "{isa}: wrote outside C at ({i}, {j})");
                    }
                }
            }
        }
    }

    #[test]
    fn packing_a_transpose_is_a_plain_copy() {
        for &(k, n, cs_pad) in &[
            (1, 1, 0),
            (8, 8, 0),
            (17, 9, 3),
            (300, 43, 0),
            (7, 33, 5),
            (40, 400, 1),
        ] {
            let cs = k + cs_pad;
            let w = lcg((k * 31 + n) as u64, n * cs);
            let mut got = Vec::new();
            pack_rows(&mut got, MatRef::transposed(&w, cs), k, n);
            let want: Vec<f32> = (0..k * n).map(|x| w[(x % n) * cs + x / n]).collect();
            assert_eq!(got, want, "k {k}, n {n}, cs {cs}");
            // A general view (neither stride 1) takes the plain path.
            let mut got = Vec::new();
            pack_rows(
                &mut got,
                MatRef {
                    data: &w,
                    rs: 1,
                    cs,
                },
                k,
                n,
            );
            assert_eq!(got, want);
        }
    }

    #[test]
    fn empty_shapes_are_no_ops() {
        for isa in Isa::available() {
            let mut c = vec![1.5f32; 4];
            matmul_with(
                isa,
                &mut c,
                2,
                MatRef::row_major(&[], 0),
                MatRef::row_major(&[], 2),
                2,
                0,
                2,
                true,
            );
            assert_eq!(c, vec![1.5; 4]);
            matmul_with(
                isa,
                &mut c,
                2,
                MatRef::row_major(&[], 0),
                MatRef::row_major(&[], 2),
                2,
                0,
                2,
                false,
            );
            assert_eq!(c, vec![0.0; 4]);
            matmul_with(
                isa,
                &mut c,
                2,
                MatRef::row_major(&[], 3),
                MatRef::row_major(&[], 0),
                0,
                3,
                2,
                false,
            );
        }
    }

    #[test]
    #[should_panic(expected = "A does not cover")]
    fn a_too_short_is_caught_before_any_access() {
        let mut c = vec![0.0f32; 4];
        matmul(
            &mut c,
            2,
            MatRef::row_major(&[1.0; 3], 2),
            MatRef::row_major(&[1.0; 4], 2),
            2,
            2,
            2,
            false,
        );
    }
}
