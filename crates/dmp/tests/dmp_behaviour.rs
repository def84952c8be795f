//! Behaviour of the DMP across modules: convergence, closed form, training, integrator order, errors.

#![allow(clippy::needless_range_loop)] // index loops mirror the maths (dimension d, sample i)

use approx::assert_relative_eq;
use dmp::{Dmp, DmpConfig, Error, Integrator, Trajectory};
use proptest::prelude::*;

fn min_jerk(y0: f64, g: f64, t: f64, duration: f64) -> (f64, f64, f64) {
    let s = t / duration;
    let u = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
    let du = (30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / duration;
    let ddu = (60.0 * s - 180.0 * s.powi(2) + 120.0 * s.powi(3)) / (duration * duration);
    (y0 + (g - y0) * u, (g - y0) * du, (g - y0) * ddu)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// For any weights, start, goal and τ the DMP converges to g (the gated forcing term vanishes).
    #[test]
    fn reaches_goal_for_arbitrary_weights(
        weights in proptest::collection::vec(-500.0f64..500.0, 9),
        start in proptest::collection::vec(-3.0f64..3.0, 3),
        goal in proptest::collection::vec(-3.0f64..3.0, 3),
        tau in 0.3f64..3.0,
    ) {
        let mut dmp = Dmp::new(DmpConfig::default(), &start, &goal, tau).unwrap();
        dmp.set_weights(&weights).unwrap();
        let dt = 0.005 * tau;
        let traj = dmp.integrate(dt, 1201, Integrator::Rk4).unwrap(); // to t = 6τ
        let last = traj.len() - 1;
        for d in 0..3 {
            prop_assert!((traj.position(last)[d] - goal[d]).abs() < 1e-6,
                "dim {d}: {} vs goal {}", traj.position(last)[d], goal[d]);
            prop_assert!(traj.velocity(last)[d].abs() < 1e-5);
        }
    }
}

/// Zero weights: a critically damped spring, x(t) = g + (y0 − g)(1 + ωt)e^{−ωt}, ω = α/(2τ).
#[test]
fn zero_weights_is_the_critically_damped_spring() {
    let (y0, g, tau) = ([0.3, -1.0], [1.2, 2.0], 0.7);
    let dmp = Dmp::new(DmpConfig::default(), &y0, &g, tau).unwrap();
    let omega = 20.0 / (2.0 * tau);
    let traj = dmp.integrate(0.001, 2001, Integrator::Rk4).unwrap();
    for i in (0..traj.len()).step_by(37) {
        let t = traj.times()[i];
        let e = (-omega * t).exp();
        for d in 0..2 {
            let x0 = y0[d] - g[d];
            let pos = g[d] + x0 * (1.0 + omega * t) * e;
            let vel = -x0 * omega * omega * t * e;
            let acc = -x0 * omega * omega * (1.0 - omega * t) * e;
            // RK4 at ωdt = 0.014: error ~1e-9 of each quantity's scale (1, ω·Δ, ω²·Δ).
            assert_relative_eq!(
                traj.position(i)[d],
                pos,
                epsilon = 1e-9,
                max_relative = 1e-8
            );
            assert_relative_eq!(
                traj.velocity(i)[d],
                vel,
                epsilon = 1e-7,
                max_relative = 1e-8
            );
            assert_relative_eq!(
                traj.acceleration(i)[d],
                acc,
                epsilon = 1e-6,
                max_relative = 1e-8
            );
        }
    }
    // Euler approaches the same curve, to first order.
    let euler = dmp.integrate(0.0001, 20001, Integrator::Euler).unwrap();
    let t = 1.0;
    let pos = g[0] + (y0[0] - g[0]) * (1.0 + omega * t) * (-omega * t).exp();
    assert_relative_eq!(euler.position(10000)[0], pos, epsilon = 1e-4);
}

/// Training on a min-jerk demo (101 samples over 1 s) with enough kernels reproduces it: with 30
/// kernels the max position error is below 0.25 % of the amplitude, from positions only
/// (finite-difference derivatives) and with exact derivatives (measured: 1.7e-3 for both).
/// More kernels do not help on this grid: near s = 1 the samples are Δs ≈ 0.04 apart, wider than the
/// kernels, so unconstrained kernels between samples distort the rollout.
#[test]
fn training_on_min_jerk_reproduces_the_demo() {
    let duration = 1.0;
    let dt = 0.01;
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * dt).collect();
    let (y0, g) = ([0.0, 1.0, -0.5], [1.0, -1.0, 0.25]);
    let sample =
        |t: f64| -> [(f64, f64, f64); 3] { [0, 1, 2].map(|d| min_jerk(y0[d], g[d], t, duration)) };
    let pos: Vec<[f64; 3]> = times.iter().map(|&t| sample(t).map(|p| p.0)).collect();
    let vel: Vec<[f64; 3]> = times.iter().map(|&t| sample(t).map(|p| p.1)).collect();
    let acc: Vec<[f64; 3]> = times.iter().map(|&t| sample(t).map(|p| p.2)).collect();
    let cfg = DmpConfig {
        n_basis: 30,
        ..Default::default()
    };

    let fd = Dmp::train(&cfg, &times, &pos, 1e-8).unwrap();
    let exact = Dmp::train_with_derivatives(&cfg, &times, &pos, &vel, &acc, 1e-8).unwrap();
    for (dmp, tol) in [(&fd, 2.5e-3), (&exact, 2.5e-3)] {
        assert_eq!(dmp.start(), &y0);
        assert_eq!(dmp.goal(), &g);
        assert_relative_eq!(dmp.tau(), duration, epsilon = 1e-12);
        let traj = dmp.integrate(dt, times.len(), Integrator::Rk4).unwrap();
        let mut worst: f64 = 0.0;
        for (i, p) in pos.iter().enumerate() {
            for d in 0..3 {
                let amp = (g[d] - y0[d]).abs();
                worst = worst.max((traj.position(i)[d] - p[d]).abs() / amp);
            }
        }
        assert!(worst < tol, "relative error {worst} >= {tol}");
    }
    // With the paper's 3 kernels the fit is coarse but still ends near the goal.
    let coarse = Dmp::train(&DmpConfig::default(), &times, &pos, 1e-8).unwrap();
    let traj = coarse.integrate(dt, 151, Integrator::Rk4).unwrap();
    assert!((traj.position(150)[0] - g[0]).abs() < 0.05);
}

/// RK4's global error (max over the common grid up to t = 1.5 s) shrinks as dt⁴ (measured order in
/// [3.7, 4.3]); Euler's as dt (order in [0.8, 1.2]).
#[test]
fn rk4_error_shrinks_as_dt_to_the_fourth() {
    let mut dmp = Dmp::new(
        DmpConfig {
            n_basis: 5,
            ..Default::default()
        },
        &[0.0],
        &[1.0],
        1.0,
    )
    .unwrap();
    dmp.set_weights(&[40.0, -80.0, 120.0, -60.0, 30.0]).unwrap();
    // Positions at t = 0, 0.04, ..., 1.48 s.
    let coarse_grid = |dt: f64, integrator| -> Vec<f64> {
        let stride = (0.04 / dt).round() as usize;
        let tr = dmp.integrate(dt, 37 * stride + 1, integrator).unwrap();
        (0..=37).map(|j| tr.position(j * stride)[0]).collect()
    };
    let reference = coarse_grid(0.04 / 1024.0, Integrator::Rk4);
    let max_err = |dt: f64, integrator| {
        coarse_grid(dt, integrator)
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f64, f64::max)
    };
    let dts = [0.02, 0.01, 0.005, 0.0025];
    let errs: Vec<f64> = dts.iter().map(|&dt| max_err(dt, Integrator::Rk4)).collect();
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.7..4.3).contains(&order),
            "RK4 order {order}, errors {errs:?}"
        );
    }
    let e_errs: Vec<f64> = dts
        .iter()
        .map(|&dt| max_err(dt / 8.0, Integrator::Euler))
        .collect();
    for w in e_errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (0.8..1.2).contains(&order),
            "Euler order {order}, errors {e_errs:?}"
        );
    }
}

#[test]
fn reused_plan_equals_one_off_rollout_and_extends_beyond_tau() {
    let mut dmp = Dmp::new(
        DmpConfig {
            n_basis: 7,
            ..Default::default()
        },
        &[0.0, 1.0, 2.0],
        &[1.0, 1.0, 0.0],
        1.0,
    )
    .unwrap();
    let plan = dmp.plan(0.01, 151, Integrator::Rk4).unwrap();
    let mut out = Trajectory::new();
    for k in 0..3 {
        let w: Vec<f64> = (0..21)
            .map(|i| ((i * 7 + k * 3) % 11) as f64 - 5.0)
            .collect();
        dmp.set_weights(&w).unwrap();
        dmp.integrate_into(&plan, &mut out).unwrap();
        let fresh = dmp.integrate(0.01, 151, Integrator::Rk4).unwrap();
        assert_eq!(out, fresh);
    }
    assert_eq!(out.len(), 151);
    assert_relative_eq!(out.times()[150], 1.5, epsilon = 1e-12);
    // Changing τ makes the plan stale.
    dmp.set_tau(2.0).unwrap();
    assert_eq!(
        dmp.integrate_into(&plan, &mut out),
        Err(Error::PlanMismatch { what: "tau" })
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut dmp = Dmp::new(DmpConfig::default(), &[0.0; 7], &[1.0; 7], 1.0).unwrap();
    assert_eq!(dmp.n_weights(), 21);
    assert!(matches!(
        dmp.set_weights(&[0.0; 20]),
        Err(Error::WrongLength {
            expected: 21,
            got: 20,
            ..
        })
    ));
    let mut w = vec![0.0; 21];
    w[4] = f64::NAN;
    assert!(matches!(
        dmp.set_weights(&w),
        Err(Error::NonFinite { index: 4, .. })
    ));
    assert_eq!(
        dmp.weights(),
        &[0.0; 21][..],
        "failed set leaves weights unchanged"
    );
    assert!(matches!(
        dmp.set_goal(&[1.0; 6]),
        Err(Error::WrongLength { .. })
    ));
    assert!(matches!(
        dmp.set_start(&[f64::INFINITY; 7]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        dmp.set_tau(0.0),
        Err(Error::InvalidParameter { field: "tau", .. })
    ));
    assert!(matches!(
        dmp.set_tau(f64::NAN),
        Err(Error::InvalidParameter { field: "tau", .. })
    ));
    assert!(matches!(
        dmp.integrate(0.0, 10, Integrator::Rk4),
        Err(Error::InvalidParameter { field: "dt", .. })
    ));
    assert!(matches!(
        dmp.integrate(0.01, 0, Integrator::Rk4),
        Err(Error::InvalidCount {
            field: "n_samples",
            ..
        })
    ));
    assert!(matches!(
        Dmp::new(
            DmpConfig {
                alpha: f64::NAN,
                ..Default::default()
            },
            &[0.0],
            &[1.0],
            1.0
        ),
        Err(Error::InvalidParameter { field: "alpha", .. })
    ));
    assert!(matches!(
        Dmp::new(
            DmpConfig {
                n_basis: 0,
                ..Default::default()
            },
            &[0.0],
            &[1.0],
            1.0
        ),
        Err(Error::InvalidCount {
            field: "n_basis",
            ..
        })
    ));
    assert!(matches!(
        Dmp::new(DmpConfig::default(), &[], &[], 1.0),
        Err(Error::WrongLength { .. })
    ));
    // Training input.
    let cfg = DmpConfig::default();
    let t = [0.0, 0.1, 0.2, 0.3];
    assert!(matches!(
        Dmp::train(&cfg, &t[..2], &[[0.0], [1.0]], 0.0),
        Err(Error::InvalidDemonstration { .. })
    ));
    assert!(matches!(
        Dmp::train(&cfg, &[0.0, 0.2, 0.1, 0.3], &[[0.0]; 4], 0.0),
        Err(Error::InvalidDemonstration { .. })
    ));
    assert!(matches!(
        Dmp::train(&cfg, &t, &[[0.0]; 3], 0.0),
        Err(Error::WrongLength { .. })
    ));
    let ragged = vec![vec![0.0, 1.0], vec![0.0], vec![0.0, 1.0], vec![0.0, 1.0]];
    assert!(matches!(
        Dmp::train(&cfg, &t, &ragged, 0.0),
        Err(Error::WrongLength { .. })
    ));
    assert!(matches!(
        Dmp::train(&cfg, &t, &[[0.0], [f64::NAN], [1.0], [1.0]], 0.0),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        Dmp::train(&cfg, &t, &[[0.0], [0.5], [1.0], [1.0]], -1.0),
        Err(Error::InvalidParameter {
            field: "regularisation",
            ..
        })
    ));
}

#[test]
fn serde_round_trip_validates() {
    let mut dmp = Dmp::new(DmpConfig::default(), &[0.0, 1.0], &[1.0, 2.0], 1.5).unwrap();
    dmp.set_weights(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
    let json = serde_json::to_string(&dmp).unwrap();
    let back: Dmp = serde_json::from_str(&json).unwrap();
    assert_eq!(back, dmp);
    let bad = json.replace("[1.0,2.0,3.0,4.0,5.0,6.0]", "[1.0,2.0]");
    assert!(serde_json::from_str::<Dmp>(&bad).is_err());
}

#[test]
fn integrate_duration_covers_the_interval() {
    let dmp = Dmp::new(DmpConfig::default(), &[0.0], &[1.0], 1.0).unwrap();
    let tr = dmp.integrate_duration(1.5, 0.01, Integrator::Rk4).unwrap();
    assert_eq!(tr.len(), 151);
    assert_eq!(tr, dmp.integrate(0.01, 151, Integrator::Rk4).unwrap());
    assert_eq!(
        dmp.integrate_duration(0.0, 0.01, Integrator::Rk4)
            .unwrap()
            .len(),
        1
    );
    assert!(matches!(
        dmp.integrate_duration(1e300, 0.01, Integrator::Rk4),
        Err(Error::InvalidParameter {
            field: "duration",
            ..
        })
    ));
    assert!(matches!(
        dmp.integrate_duration(-1.0, 0.01, Integrator::Rk4),
        Err(Error::InvalidParameter {
            field: "duration",
            ..
        })
    ));
}

/// Against scipy: a 1-D DMP (defaults, B = 3), τ = 1.2, y0 = 0.2, g = 1, θ = [35, −60, 80],
/// integrated by `scipy.integrate.solve_ivp(method="DOP853", rtol=atol=1e-12)` on the first-order
/// form τẏ = z, τż = α(β(g − y) − z) + s f(s), kernels `np.linspace(exp(-4), 1, 3)`,
/// σ = sqrt(Δc²/(−8 ln 0.7)) (scipy 1.17.1, numpy 2.4.6). Values (t, y, ẏ):
const SCIPY_REFERENCE: [(f64, f64, f64); 4] = [
    (0.3, 0.7773452241984856, 0.6847031610352303),
    (0.6, 0.9340160349310971, 0.389726931812751),
    (1.2, 1.0059330441109413, -0.004319960566935631),
    (1.8, 1.0014187700471717, -0.0043638833675730465),
];

#[test]
fn matches_scipy_solve_ivp() {
    let mut dmp = Dmp::new(DmpConfig::default(), &[0.2], &[1.0], 1.2).unwrap();
    dmp.set_weights(&[35.0, -60.0, 80.0]).unwrap();
    let tr = dmp.integrate(0.001, 1801, Integrator::Rk4).unwrap();
    for (t, y, v) in SCIPY_REFERENCE {
        let i = (t / 0.001_f64).round() as usize;
        assert_relative_eq!(tr.times()[i], t, epsilon = 1e-12);
        assert_relative_eq!(tr.position(i)[0], y, epsilon = 1e-9);
        assert_relative_eq!(tr.velocity(i)[0], v, epsilon = 1e-8);
    }
}
