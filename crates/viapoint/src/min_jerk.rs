//! Minimum-jerk timing u(s) = 10s³ − 15s⁴ + 6s⁵ (Flash & Hogan), s = t/T ∈ [0, 1].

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
    fn boundary_values() {
        assert_eq!(min_jerk_timing(0.0, 2.0), [0.0; 4]);
        assert_eq!(min_jerk_timing(2.0, 2.0), [1.0, 0.0, 0.0, 0.0]);
        assert_relative_eq!(min_jerk_timing(1.0, 2.0)[0], 0.5, epsilon = 1e-15);
        // Just inside the ends velocity and acceleration vanish continuously.
        let e = min_jerk_timing(1e-9, 2.0);
        assert!(e[1].abs() < 1e-15 && e[2].abs() < 1e-6);
    }
}
