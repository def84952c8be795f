//! Properties of the viapoint policy and of the jerk cost across modules.

use approx::assert_relative_eq;
use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use viapoint::{
    Error, JerkCostConfig, JerkNorm, ViapointPolicy, jerk_cost, jerk_cost_rows, min_jerk_timing,
};

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// Distance of p from the line through a and b.
fn line_distance(p: Vector3<f64>, a: Vector3<f64>, b: Vector3<f64>) -> f64 {
    let e = (b - a).normalize();
    let r = p - a;
    (r - e * r.dot(&e)).norm()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Starts at S, ends at G at rest (zero velocity and acceleration), passes through the viapoint at
    /// T/2, which lies |h| from the S–G line and is the farthest point of the path from it.
    #[test]
    fn endpoints_rest_and_viapoint(
        s in vec3(), g in vec3(), h in -0.5f64..0.5, alpha in -4.0f64..4.0, steps in 10usize..400,
    ) {
        prop_assume!((g - s).norm() > 0.05);
        prop_assume!(line_distance(s + Vector3::z(), s, g) > 0.05); // S–G not vertical
        let dt = 0.01;
        let duration = steps as f64 * dt;
        let policy = ViapointPolicy::new(s, g, duration).unwrap();
        let theta = [h, alpha];
        let tr = policy.sample(&theta, dt).unwrap();
        prop_assert_eq!(tr.len(), steps + 1);
        let last = tr.len() - 1;
        prop_assert!((tr.positions[0] - s).norm() < 1e-12);
        prop_assert!((tr.positions[last] - g).norm() < 1e-12);
        for i in [0, last] {
            prop_assert!(tr.velocities[i].norm() < 1e-9);
            prop_assert!(tr.accelerations[i].norm() < 1e-9);
        }
        let v = policy.viapoint(&theta).unwrap();
        prop_assert!((policy.state_at(&theta, duration / 2.0).unwrap().position - v).norm() < 1e-12);
        prop_assert!((line_distance(v, s, g) - h.abs()).abs() < 1e-9);
        let far = tr.positions.iter().map(|p| line_distance(*p, s, g)).fold(0.0f64, f64::max);
        prop_assert!(far <= h.abs() + 1e-9);
    }
}

/// h = 0 gives the straight minimum-jerk line p = S + u(t)(G − S), for any α.
#[test]
fn zero_height_is_the_straight_min_jerk_line() {
    let (s, g) = (Vector3::new(0.4, -0.2, 0.3), Vector3::new(0.7, 0.3, 0.1));
    let policy = ViapointPolicy::new(s, g, 2.0).unwrap();
    for alpha in [0.0, 1.0, -2.5] {
        let tr = policy.sample(&[0.0, alpha], 0.02).unwrap();
        for (i, &t) in tr.times.iter().enumerate() {
            let [u, du, ddu, dddu] = min_jerk_timing(t, 2.0);
            let d = g - s;
            assert_relative_eq!(tr.positions[i], s + d * u, epsilon = 1e-14);
            assert_relative_eq!(tr.velocities[i], d * du, epsilon = 1e-14);
            assert_relative_eq!(tr.accelerations[i], d * ddu, epsilon = 1e-13);
            assert_relative_eq!(tr.jerks[i], d * dddu, epsilon = 1e-12);
        }
    }
}

/// α rotates the viapoint about the S–G axis: α = 0 is straight up (vertical plane through S–G),
/// α = ±π/2 horizontal (S→G along +x: π/2 is −y), the offset keeps length |h| and stays perpendicular
/// to S–G, and the angle between offsets equals the difference of the α's.
#[test]
fn alpha_rotates_about_the_start_goal_axis() {
    let (s, g) = (Vector3::new(0.0, 0.0, 0.5), Vector3::new(0.8, 0.0, 0.5));
    let policy = ViapointPolicy::new(s, g, 1.0).unwrap();
    let mid = (s + g) / 2.0;
    let h = 0.2;
    let off = |alpha: f64| policy.viapoint(&[h, alpha]).unwrap() - mid;
    assert_relative_eq!(off(0.0), Vector3::new(0.0, 0.0, h), epsilon = 1e-15);
    assert_relative_eq!(off(FRAC_PI_2), Vector3::new(0.0, -h, 0.0), epsilon = 1e-15);
    assert_relative_eq!(off(-FRAC_PI_2), Vector3::new(0.0, h, 0.0), epsilon = 1e-15);
    assert_relative_eq!(off(PI), Vector3::new(0.0, 0.0, -h), epsilon = 1e-15);
    assert_relative_eq!(off(0.3), off(0.3 + 2.0 * PI), epsilon = 1e-14);
    assert_relative_eq!(
        policy.viapoint(&[-h, 0.3]).unwrap() - mid,
        off(0.3 + PI),
        epsilon = 1e-14
    );

    // A slanted S–G: α = 0 lies in the vertical plane through S–G, above the line.
    let (s, g) = (Vector3::new(0.1, 0.2, 0.6), Vector3::new(0.5, -0.3, 0.2));
    let policy = ViapointPolicy::new(s, g, 1.0).unwrap();
    let e = (g - s).normalize();
    let mid = (s + g) / 2.0;
    let o0 = policy.viapoint(&[h, 0.0]).unwrap() - mid;
    let plane_normal = e.cross(&Vector3::z()).normalize();
    assert!(
        o0.dot(&plane_normal).abs() < 1e-14,
        "α = 0 leaves the vertical plane"
    );
    assert!(o0.z > 0.0);
    for (a1, a2) in [(0.0, 0.7), (-1.0, 2.0), (0.5, 0.5 + PI / 3.0)] {
        let (p, q) = (off_of(&policy, h, a1) - mid, off_of(&policy, h, a2) - mid);
        assert_relative_eq!(p.norm(), h, epsilon = 1e-14);
        assert!(p.dot(&e).abs() < 1e-14);
        let angle = (p.dot(&q) / (h * h)).clamp(-1.0, 1.0).acos();
        let want = (a2 - a1).rem_euclid(2.0 * PI);
        assert_relative_eq!(angle, want.min(2.0 * PI - want), epsilon = 1e-7);
        // Right-hand rule about e: the rotation from p to q is positive about e.
        assert!(p.cross(&q).dot(&e) * (a2 - a1).sin() >= -1e-12);
    }
}

fn off_of(policy: &ViapointPolicy, h: f64, alpha: f64) -> Vector3<f64> {
    policy.viapoint(&[h, alpha]).unwrap()
}

/// The analytic velocity, acceleration and jerk agree with central differences of the analytic
/// positions / lower derivatives.
#[test]
fn analytic_derivatives_match_finite_differences() {
    let policy = ViapointPolicy::new(
        Vector3::new(0.3, 0.0, 0.5),
        Vector3::new(0.6, 0.4, 0.1),
        2.5,
    )
    .unwrap();
    let theta = [0.25, -0.8];
    let eps = 1e-5;
    for &t in &[0.2, 0.9, 1.25, 1.7, 2.3] {
        let at = |t: f64| policy.state_at(&theta, t).unwrap();
        let (m, c, p) = (at(t - eps), at(t), at(t + eps));
        assert_relative_eq!(
            (p.position - m.position) / (2.0 * eps),
            c.velocity,
            epsilon = 1e-7
        );
        assert_relative_eq!(
            (p.velocity - m.velocity) / (2.0 * eps),
            c.acceleration,
            epsilon = 1e-6
        );
        assert_relative_eq!(
            (p.acceleration - m.acceleration) / (2.0 * eps),
            c.jerk,
            epsilon = 1e-5
        );
    }
}

/// With a small Δt the squared-jerk sum times Δt approaches ∫‖p⃛‖² dt (trapezoid on the analytic
/// jerk); the task-space cost equals the cost of the same positions as rows.
#[test]
fn jerk_cost_approaches_the_jerk_integral() {
    let policy = ViapointPolicy::new(
        Vector3::new(0.3, 0.0, 0.5),
        Vector3::new(0.6, 0.4, 0.1),
        2.0,
    )
    .unwrap();
    let tr = policy.sample(&[0.2, 0.4], 0.001).unwrap();
    let cfg = JerkCostConfig {
        delta_t: 0.001,
        norm: JerkNorm::Squared,
    };
    let sum = tr.jerk_cost(&cfg).unwrap() * 0.001;
    let j2: Vec<f64> = tr.jerks.iter().map(|j| j.norm_squared()).collect();
    let integral: f64 = j2.windows(2).map(|w| 0.5 * (w[0] + w[1]) * 0.001).sum();
    assert_relative_eq!(sum, integral, max_relative = 1e-2);

    let paper = JerkCostConfig::default();
    let coarse = policy.sample(&[0.2, 0.4], 0.01).unwrap();
    assert_eq!(
        coarse.jerk_cost(&paper).unwrap(),
        jerk_cost_rows(&coarse.position_arrays(), 0.01, &paper).unwrap()
    );
    // A larger h means a longer, jerkier path.
    let flat = policy
        .sample(&[0.0, 0.4], 0.01)
        .unwrap()
        .jerk_cost(&paper)
        .unwrap();
    assert!(coarse.jerk_cost(&paper).unwrap() > flat);
}

/// The same cost works in joint space: a 7-D DMP rollout's Abs cost is the sum of its joints' costs.
#[test]
fn jerk_cost_of_a_7dof_dmp_rollout() {
    use dmp::{Dmp, DmpConfig, Integrator};
    let mut d = Dmp::new(
        DmpConfig::default(),
        &[0.0; 7],
        &[0.1, -0.4, 0.2, -1.0, 0.3, 1.2, 0.7],
        2.0,
    )
    .unwrap();
    d.set_weights(&(0..21).map(|i| (i as f64 - 10.0) * 3.0).collect::<Vec<_>>())
        .unwrap();
    let tr = d.integrate(0.01, 301, Integrator::Rk4).unwrap();
    let cfg = JerkCostConfig::default();
    let total = jerk_cost(tr.positions(), 7, 0.01, &cfg).unwrap();
    let per_joint: f64 = (0..7)
        .map(|j| {
            let col: Vec<f64> = (0..tr.len()).map(|i| tr.position(i)[j]).collect();
            jerk_cost(&col, 1, 0.01, &cfg).unwrap()
        })
        .sum();
    assert_relative_eq!(total, per_joint, max_relative = 1e-12);
    assert!(total > 0.0);
}

#[test]
fn bad_input_is_a_typed_error() {
    let (s, g) = (Vector3::new(0.0, 0.0, 0.5), Vector3::new(0.8, 0.0, 0.5));
    let p = ViapointPolicy::new(s, g, 1.0).unwrap();
    assert!(matches!(
        p.sample(&[0.1], 0.01),
        Err(Error::WrongLength {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        p.sample(&[0.1, 0.2, 0.3], 0.01),
        Err(Error::WrongLength { .. })
    ));
    assert!(matches!(
        p.sample(&[f64::NAN, 0.0], 0.01),
        Err(Error::NonFinite { index: 0, .. })
    ));
    assert!(matches!(
        p.viapoint(&[0.0, f64::INFINITY]),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        p.sample(&[0.1, 0.0], 0.0),
        Err(Error::InvalidParameter { field: "dt", .. })
    ));
    assert!(matches!(
        p.state_at(&[0.1, 0.0], f64::NAN),
        Err(Error::InvalidParameter { field: "t", .. })
    ));
    assert!(matches!(
        ViapointPolicy::new(s, s, 1.0),
        Err(Error::DegenerateGeometry { .. })
    ));
    assert!(matches!(
        ViapointPolicy::new(s, s + Vector3::new(0.0, 0.0, 0.3), 1.0),
        Err(Error::DegenerateGeometry { .. })
    ));
    let mut vertical = p.clone();
    vertical.goal = s + Vector3::new(0.0, 0.0, 0.3);
    vertical.up = Vector3::x();
    assert!(
        vertical.validate().is_ok(),
        "a vertical S–G works with another `up`"
    );
    assert!(matches!(
        ViapointPolicy::new(s, g, 0.0),
        Err(Error::InvalidParameter {
            field: "duration",
            ..
        })
    ));
    assert!(matches!(
        ViapointPolicy::new(s, g, f64::NAN),
        Err(Error::InvalidParameter {
            field: "duration",
            ..
        })
    ));
    assert!(matches!(
        ViapointPolicy::new(Vector3::new(f64::NAN, 0.0, 0.0), g, 1.0),
        Err(Error::NonFinite { .. })
    ));
    // Public fields are re-validated on use.
    let mut broken = p.clone();
    broken.duration = -1.0;
    assert!(broken.sample(&[0.1, 0.0], 0.01).is_err());
}

#[test]
fn serde_round_trip_and_default_up() {
    let p = ViapointPolicy::new(
        Vector3::new(0.1, 0.2, 0.3),
        Vector3::new(0.5, 0.2, 0.3),
        3.0,
    )
    .unwrap();
    let back: ViapointPolicy = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
    let no_up: ViapointPolicy =
        serde_json::from_str(r#"{"start":[0,0,0],"goal":[1,0,0],"duration":2.0}"#).unwrap();
    assert_eq!(no_up.up, Vector3::z());
    assert!(
        serde_json::from_str::<ViapointPolicy>(
            r#"{"start":[0,0,0],"goal":[1,0,0],"duration":2.0,"h":1}"#
        )
        .is_err()
    );
}
