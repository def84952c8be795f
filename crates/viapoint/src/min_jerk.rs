//! Minimum-jerk timing u(s) = 10s³ − 15s⁴ + 6s⁵ (Flash & Hogan), s = t/T ∈ [0, 1]: the one
//! implementation of the workspace. [`min_jerk_timing`] gives u with its time derivatives (the
//! viapoint policy), [`min_jerk_scaling`] u alone, [`min_jerk_line`] the straight minimum-jerk
//! path between two points (the Busch study's DMP demonstration and baseline S).

/// u and its first three derivatives with respect to *time* for a movement of duration `duration`,
/// at time `t` (clamped to [0, T]: before the start and after the end u is constant, so the
/// derivatives are 0 there).
#[inline]
pub fn min_jerk_timing(t: f64, duration: f64) -> [f64; 4] {
    if t >= duration {
        return [1.0, 0.0, 0.0, 0.0];
    }
    if t <= 0.0 {
        return [0.0, 0.0, 0.0, 0.0];
    }
    let s = t / duration;
    let s2 = s * s;
    let s3 = s2 * s;
    let it = 1.0 / duration;
    let u = s3 * (10.0 - 15.0 * s + 6.0 * s2);
    let du = 30.0 * s2 * (1.0 - 2.0 * s + s2) * it;
    let ddu = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) * it * it;
    let dddu = 60.0 * (1.0 - 6.0 * s + 6.0 * s2) * it * it * it;
    [u, du, ddu, dddu]
}

/// u(s) = s³ (10 − 15 s + 6 s²) at `s` clamped to [0, 1]: the minimum-jerk time scaling alone.
///
/// Evaluated as `s·s·s·(10 − 15·s + 6·s·s)`, which can differ from [`min_jerk_timing`]'s u in the
/// last bit (that one multiplies 6 by s² first); both are kept as they are so that the studies'
/// results stay bit-identical.
#[inline]
pub fn min_jerk_scaling(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// The straight minimum-jerk path from `a` to `b` sampled `n` times every `dt` seconds (duration
/// (n − 1)·dt): the sample times and the positions a + u(t/T)·(b − a), u = [`min_jerk_scaling`].
/// The first sample is `a`, the last `b`. `n < 2` gives the single point `a` at t = 0 (or
/// nothing for `n = 0`).
///
/// ```
/// let (t, p) = viapoint::min_jerk_line([0.0, 0.0, 0.0], [1.0, 2.0, 0.0], 5, 0.25);
/// assert_eq!(t, [0.0, 0.25, 0.5, 0.75, 1.0]);
/// assert_eq!(p[0], [0.0, 0.0, 0.0]);
/// assert_eq!(p[2], [0.5, 1.0, 0.0]);
/// assert_eq!(p[4], [1.0, 2.0, 0.0]);
/// ```
pub fn min_jerk_line(a: [f64; 3], b: [f64; 3], n: usize, dt: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
    let duration = n.saturating_sub(1) as f64 * dt;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let path = times
        .iter()
        .map(|&t| {
            // n = 1 (or dt <= 0): no duration, stay at the start (t / 0 would be NaN).
            let s = if duration > 0.0 {
                min_jerk_scaling(t / duration)
            } else {
                0.0
            };
            [
                a[0] + s * (b[0] - a[0]),
                a[1] + s * (b[1] - a[1]),
                a[2] + s * (b[2] - a[2]),
            ]
        })
        .collect();
    (times, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn derivatives_match_central_differences() {
        let (tt, h) = (2.5, 1e-5);
        for &t in &[0.3, 0.9, 1.25, 2.0] {
            let d = min_jerk_timing(t, tt);
            for k in 0..3 {
                let fd =
                    (min_jerk_timing(t + h, tt)[k] - min_jerk_timing(t - h, tt)[k]) / (2.0 * h);
                assert_relative_eq!(fd, d[k + 1], epsilon = 1e-6, max_relative = 1e-6);
            }
        }
    }

    #[test]
    fn scaling_is_the_timing_polynomial() {
        for i in 0..=40 {
            let s = i as f64 / 40.0;
            assert_relative_eq!(
                min_jerk_scaling(s),
                min_jerk_timing(s, 1.0)[0],
                epsilon = 1e-15
            );
        }
        assert_eq!(min_jerk_scaling(-1.0), 0.0);
        assert_eq!(min_jerk_scaling(2.0), 1.0);
    }

    #[test]
    fn line_degenerate_lengths() {
        assert_eq!(min_jerk_line([1.0; 3], [2.0; 3], 0, 0.1), (vec![], vec![]));
        assert_eq!(
            min_jerk_line([1.0; 3], [2.0; 3], 1, 0.1),
            (vec![0.0], vec![[1.0; 3]])
        );
    }

    #[test]
    fn boundary_values() {
        assert_eq!(min_jerk_timing(0.0, 2.0), [0.0; 4]);
        assert_eq!(min_jerk_timing(2.0, 2.0), [1.0, 0.0, 0.0, 0.0]);
        assert_relative_eq!(min_jerk_timing(1.0, 2.0)[0], 0.5, epsilon = 1e-15);
        // Just inside the ends velocity and acceleration vanish continuously.
        let e = min_jerk_timing(1e-9, 2.0);
        assert!(e[1].abs() < 1e-15 && e[2].abs() < 1e-6);
    }
}
