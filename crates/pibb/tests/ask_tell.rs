//! Ask/tell behaviour: determinism, the update rule, invariances, save/resume, errors.

use approx::assert_relative_eq;
use nalgebra::DMatrix;
use pibb::{CovarianceDecay, Error, PiBB, PiBBConfig};
use proptest::prelude::*;

fn cost(t: &[f64]) -> f64 {
    t.iter()
        .enumerate()
        .map(|(i, x)| (i as f64 + 1.0) * (x - 0.5).powi(2))
        .sum::<f64>()
}

fn all_variants() -> Vec<CovarianceDecay> {
    vec![
        CovarianceDecay::Lambda,
        CovarianceDecay::LambdaSquared,
        CovarianceDecay::RewardWeighted {
            floor: 1e-3,
            ceiling: 10.0,
        },
    ]
}

#[test]
fn same_seed_same_samples_different_seed_different_samples() {
    let cfg = PiBBConfig {
        seed: 11,
        ..Default::default()
    };
    let mut a = PiBB::new(cfg.clone(), vec![0.0; 5]).unwrap();
    let mut b = PiBB::new(cfg.clone(), vec![0.0; 5]).unwrap();
    let mut c = PiBB::new(PiBBConfig { seed: 12, ..cfg }, vec![0.0; 5]).unwrap();
    for _ in 0..5 {
        let (sa, sb, sc) = (a.ask(), b.ask(), c.ask());
        assert_eq!(sa, sb);
        assert_ne!(sa, sc);
        let costs: Vec<f64> = sa.iter().map(|s| cost(s)).collect();
        a.tell(&costs).unwrap();
        b.tell(&costs).unwrap();
        let costs_c: Vec<f64> = sc.iter().map(|s| cost(s)).collect();
        c.tell(&costs_c).unwrap();
    }
    assert_eq!(a, b);
}

#[test]
fn ask_twice_returns_the_same_pending_samples() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![1.0, 2.0]).unwrap();
    let s1 = o.ask();
    let s2 = o.ask();
    assert_eq!(s1, s2);
    assert_eq!(s1.len(), 8);
    assert_eq!(o.pending_samples().unwrap(), &s1[..]);
}

#[test]
fn one_update_follows_eq6_eq7_and_lambda_decay() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![1.0, -1.0, 0.5]).unwrap();
    let samples = o.ask();
    let costs: Vec<f64> = samples.iter().map(|s| cost(s)).collect();
    let rec = o.tell(&costs).unwrap();
    let (min, max) = costs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &c| {
            (a.min(c), b.max(c))
        });
    let p: Vec<f64> = costs
        .iter()
        .map(|c| (-10.0 * (c - min) / (max - min)).exp())
        .collect();
    let z: f64 = p.iter().sum();
    for d in 0..3 {
        let expected: f64 = samples.iter().zip(&p).map(|(s, w)| w / z * s[d]).sum();
        assert_relative_eq!(o.mean()[d], expected, epsilon = 1e-12);
    }
    assert_relative_eq!(o.covariance()[(0, 0)], 4.5, epsilon = 1e-15);
    assert_eq!(o.covariance()[(0, 1)], 0.0);
    assert_eq!(rec.mean, vec![1.0, -1.0, 0.5]);
    assert_eq!(rec.samples, samples);
    assert_eq!(rec.costs, costs);
    assert_eq!(rec.new_mean, o.mean());
    assert_eq!(&rec.new_covariance, o.covariance());
    assert_eq!(o.history(), &[rec]);
    assert_eq!(o.n_updates(), 1);
    assert!(o.pending_samples().is_none());
}

#[test]
fn lambda_squared_decays_std_by_lambda() {
    let cfg = PiBBConfig {
        decay: CovarianceDecay::LambdaSquared,
        ..Default::default()
    };
    let mut o = PiBB::new(cfg, vec![0.0; 2]).unwrap();
    for _ in 0..3 {
        let s = o.ask();
        let c: Vec<f64> = s.iter().map(|s| cost(s)).collect();
        o.tell(&c).unwrap();
    }
    assert_relative_eq!(
        o.covariance()[(1, 1)],
        5.0 * 0.9f64.powi(6),
        epsilon = 1e-14
    );
}

#[test]
fn equal_costs_give_the_sample_average() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![0.0; 4]).unwrap();
    let s = o.ask();
    let rec = o.tell(&[7.0; 8]).unwrap();
    assert!(rec.weights.iter().all(|&w| w == 0.125));
    for d in 0..4 {
        let avg = s.iter().map(|x| x[d]).sum::<f64>() / 8.0;
        assert_relative_eq!(o.mean()[d], avg, epsilon = 1e-14);
    }
}

#[test]
fn reward_weighted_covariance_stays_within_floor_and_ceiling() {
    let cfg = PiBBConfig {
        decay: CovarianceDecay::RewardWeighted {
            floor: 0.01,
            ceiling: 2.0,
        },
        ..Default::default()
    };
    let mut o = PiBB::new(cfg, vec![3.0; 21]).unwrap();
    for _ in 0..10 {
        let s = o.ask();
        let c: Vec<f64> = s.iter().map(|s| cost(s)).collect();
        o.tell(&c).unwrap();
        let eig = o.covariance().clone().symmetric_eigen();
        for &v in eig.eigenvalues.iter() {
            assert!((0.01 - 1e-12..=2.0 + 1e-12).contains(&v), "eigenvalue {v}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The update only depends on (J − min J)/(max J − min J): adding a constant or scaling by a
    /// positive factor gives the same new mean and covariance (up to the rounding of J + c).
    #[test]
    fn update_invariant_to_cost_shift_and_scale(
        seed in 0u64..1000,
        shift in -1e3f64..1e3,
        scale in 1e-3f64..1e3,
        variant in 0usize..3,
    ) {
        let cfg = PiBBConfig { seed, decay: all_variants()[variant], ..Default::default() };
        let mut base = PiBB::new(cfg, vec![1.0, 2.0, -1.0]).unwrap();
        let (mut shifted, mut scaled) = (base.clone(), base.clone());
        let s = base.ask();
        prop_assert_eq!(&shifted.ask(), &s);
        prop_assert_eq!(&scaled.ask(), &s);
        let c: Vec<f64> = s.iter().map(|s| cost(s)).collect();
        base.tell(&c).unwrap();
        shifted.tell(&c.iter().map(|x| x + shift).collect::<Vec<_>>()).unwrap();
        scaled.tell(&c.iter().map(|x| x * scale).collect::<Vec<_>>()).unwrap();
        for d in 0..3 {
            prop_assert!((base.mean()[d] - shifted.mean()[d]).abs() < 1e-8);
            prop_assert!((base.mean()[d] - scaled.mean()[d]).abs() < 1e-11);
        }
        for (a, b) in base.covariance().iter().zip(shifted.covariance().iter()) {
            prop_assert!((a - b).abs() < 1e-8);
        }
        for (a, b) in base.covariance().iter().zip(scaled.covariance().iter()) {
            prop_assert!((a - b).abs() < 1e-11);
        }
    }
}

/// Runs `n` ask/tell updates.
fn run(o: &mut PiBB, n: usize) {
    for _ in 0..n {
        let s = o.ask();
        let c: Vec<f64> = s.iter().map(|s| cost(s)).collect();
        o.tell(&c).unwrap();
    }
}

#[test]
fn save_resume_via_json_is_bit_identical_between_updates_and_between_ask_and_tell() {
    for decay in all_variants() {
        let cfg = PiBBConfig {
            seed: 3,
            decay,
            ..Default::default()
        };
        let mut reference = PiBB::new(cfg.clone(), vec![0.3; 21]).unwrap();
        run(&mut reference, 10);

        // Interrupted after 4 updates (between updates) ...
        let mut a = PiBB::new(cfg.clone(), vec![0.3; 21]).unwrap();
        run(&mut a, 4);
        let mut a = PiBB::from_json(&a.to_json()).unwrap();
        // ... and again between ask and tell of update 7.
        run(&mut a, 2);
        let asked = a.ask();
        let mut a = PiBB::from_json(&a.to_json()).unwrap();
        assert_eq!(a.pending_samples().unwrap(), &asked[..]);
        let s = a.ask();
        assert_eq!(s, asked);
        let c: Vec<f64> = s.iter().map(|s| cost(s)).collect();
        a.tell(&c).unwrap();
        run(&mut a, 3);

        assert_eq!(a, reference, "{decay:?}");
        // Bit for bit, not just PartialEq on f64 (which would equate 0.0 and -0.0).
        for (x, y) in a.mean().iter().zip(reference.mean()) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        assert_eq!(a.to_json(), reference.to_json());
        // And the next samples agree too.
        assert_eq!(a.ask(), reference.ask());
    }
}

#[test]
fn save_json_load_json_files_atomic_and_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.json");
    let mut o = PiBB::new(PiBBConfig::default(), vec![1.0; 7]).unwrap();
    run(&mut o, 2);
    o.ask();
    o.save_json(&path).unwrap();
    // Only the final file remains (the temporary one was renamed).
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("state.json")]);
    let loaded = PiBB::load_json(&path).unwrap();
    assert_eq!(loaded, o);

    let missing = dir.path().join("missing.json");
    match PiBB::load_json(&missing) {
        Err(Error::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("{other:?}"),
    }
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"config\": 1}").unwrap();
    match PiBB::load_json(&bad) {
        Err(e @ Error::Json { .. }) => assert!(e.to_string().contains("bad.json")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn corrupted_state_is_rejected_on_load() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![1.0, 2.0]).unwrap();
    run(&mut o, 1);
    let mut v: serde_json::Value = serde_json::from_str(&o.to_json()).unwrap();
    // Make the covariance indefinite: diagonal entries -1.
    let cov = v["covariance"].clone();
    let mut bad = v.clone();
    let text = cov.to_string().replacen("4.5", "-1.0", 1);
    bad["covariance"] = serde_json::from_str(&text).unwrap();
    let err = PiBB::from_json(&bad.to_string()).unwrap_err();
    assert!(err.to_string().contains("not positive definite"), "{err}");
    // K < 2 in the saved config.
    v["config"]["n_samples"] = 1.into();
    let err = PiBB::from_json(&v.to_string()).unwrap_err();
    assert!(err.to_string().contains("n_samples"), "{err}");
}

#[test]
fn error_tell_with_wrong_number_of_costs() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![0.0; 3]).unwrap();
    o.ask();
    assert!(matches!(
        o.tell(&[1.0; 7]),
        Err(Error::WrongCostCount {
            expected: 8,
            found: 7
        })
    ));
    assert!(matches!(
        o.tell(&[1.0; 9]),
        Err(Error::WrongCostCount {
            expected: 8,
            found: 9
        })
    ));
    // The failed tell changed nothing: a correct tell still works.
    assert_eq!(o.n_updates(), 0);
    o.tell(&[1.0; 8]).unwrap();
}

#[test]
fn error_tell_with_nan_or_infinite_cost_leaves_state_unchanged() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![0.0; 3]).unwrap();
    o.ask();
    let before = o.clone();
    let mut c = [1.0; 8];
    c[3] = f64::NAN;
    assert!(matches!(
        o.tell(&c),
        Err(Error::NonFiniteCost { index: 3, .. })
    ));
    c[3] = f64::INFINITY;
    assert!(matches!(
        o.tell(&c),
        Err(Error::NonFiniteCost { index: 3, .. })
    ));
    assert_eq!(o, before);
}

#[test]
fn error_minimize_with_nan_cost() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![0.0; 3]).unwrap();
    assert!(matches!(
        o.minimize(|_| f64::NAN, 3),
        Err(Error::NonFiniteMeanCost { update: 0, .. })
    ));
    let mut calls = 0;
    let r = o.minimize(
        |_| {
            calls += 1;
            if calls == 3 { f64::NAN } else { 1.0 }
        },
        3,
    );
    assert!(matches!(r, Err(Error::NonFiniteCost { index: 1, .. })));
}

#[test]
fn error_tell_without_ask() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![0.0; 3]).unwrap();
    assert!(matches!(o.tell(&[1.0; 8]), Err(Error::TellWithoutAsk)));
    o.ask();
    o.tell(&[1.0; 8]).unwrap();
    assert!(matches!(o.tell(&[1.0; 8]), Err(Error::TellWithoutAsk)));
}

#[test]
fn error_fewer_than_two_samples() {
    for k in [0, 1] {
        let cfg = PiBBConfig {
            n_samples: k,
            ..Default::default()
        };
        match PiBB::new(cfg, vec![0.0; 3]) {
            Err(Error::InvalidConfig { field, .. }) => assert_eq!(field, "n_samples"),
            other => panic!("{other:?}"),
        }
    }
    assert!(
        PiBB::new(
            PiBBConfig {
                n_samples: 2,
                ..Default::default()
            },
            vec![0.0; 3]
        )
        .is_ok()
    );
}

#[test]
fn error_covariance_not_positive_definite() {
    let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    assert!(matches!(
        PiBB::with_covariance(PiBBConfig::default(), vec![0.0; 2], indefinite),
        Err(Error::NotPositiveDefinite { .. })
    ));
    let singular = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    assert!(matches!(
        PiBB::with_covariance(PiBBConfig::default(), vec![0.0; 2], singular),
        Err(Error::NotPositiveDefinite { .. })
    ));
    let asymmetric = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    assert!(matches!(
        PiBB::with_covariance(PiBBConfig::default(), vec![0.0; 2], asymmetric),
        Err(Error::NotSymmetric { row: 0, col: 1, .. })
    ));
    let wrong_size = DMatrix::<f64>::identity(3, 3);
    assert!(matches!(
        PiBB::with_covariance(PiBBConfig::default(), vec![0.0; 2], wrong_size),
        Err(Error::DimensionMismatch {
            what: "covariance rows",
            expected: 2,
            found: 3
        })
    ));
    // A diagonal covariance with per-parameter scales is fine.
    let diag = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.01, 2.0]));
    let mut o = PiBB::with_covariance(PiBBConfig::default(), vec![0.0; 2], diag.clone()).unwrap();
    assert_eq!(o.covariance(), &diag);
    assert_eq!(o.ask().len(), 8);
}

#[test]
fn error_covariance_becomes_not_positive_definite_during_a_run() {
    // Σ ← λΣ with the smallest λ underflows to 0 after enough updates: tell reports it.
    let cfg = PiBBConfig {
        lambda: 1e-100,
        ..Default::default()
    };
    let mut o = PiBB::new(cfg, vec![0.0; 2]).unwrap();
    let mut err = None;
    for _ in 0..10 {
        o.ask();
        match o.tell(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]) {
            Ok(_) => {}
            Err(e) => {
                err = Some(e);
                break;
            }
        }
    }
    match err {
        Some(Error::NotPositiveDefinite { context }) => {
            assert!(context.starts_with("after update"))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn error_bad_theta0() {
    assert!(matches!(
        PiBB::new(PiBBConfig::default(), vec![]),
        Err(Error::DimensionMismatch { what: "theta0", .. })
    ));
    assert!(matches!(
        PiBB::new(PiBBConfig::default(), vec![0.0, f64::NAN]),
        Err(Error::NonFiniteParameter {
            what: "theta0",
            index: 1,
            ..
        })
    ));
}

/// A saved state after two updates of a 3-d optimiser with K = 3, as JSON.
fn two_update_state() -> serde_json::Value {
    let mut opt = PiBB::new(
        PiBBConfig {
            n_samples: 3,
            seed: 7,
            ..Default::default()
        },
        vec![1.0, -2.0, 0.5],
    )
    .unwrap();
    for _ in 0..2 {
        let s = opt.ask();
        let c: Vec<f64> = s.iter().map(|t| cost(t)).collect();
        opt.tell(&c).unwrap();
    }
    serde_json::from_str(&opt.to_json()).unwrap()
}

/// Found by legible-fuzz (pibb_state, seed 4, input 11525): a state file with
/// `"n_samples": 1000000000000` loaded fine and the first `ask` tried to allocate 24 TB.
#[test]
fn state_declaring_a_trillion_samples_is_refused_at_load() {
    let mut v = two_update_state();
    v["config"]["n_samples"] = serde_json::json!(1_000_000_000_000u64);
    let e = PiBB::from_json(&v.to_string()).unwrap_err().to_string();
    assert!(e.contains("`n_samples` = 1000000000000"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("state.json");
    std::fs::write(&p, v.to_string()).unwrap();
    match PiBB::load_json(&p) {
        Err(Error::Json { .. }) => {}
        other => panic!("expected a JSON error naming the file, got {other:?}"),
    }
    // K · dim θ is bounded too (here 2^23 · 3 > 2^24), also for a fresh optimiser.
    let cfg = PiBBConfig {
        n_samples: 1 << 23,
        ..Default::default()
    };
    match PiBB::new(cfg, vec![0.0; 3]) {
        Err(Error::InvalidConfig { field, .. }) => assert_eq!(field, "n_samples"),
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
}

/// History records were not checked against the optimiser's shapes; a record whose covariance
/// claims 2^32 × 2^32 with no data (the product wraps to 0 = data length in nalgebra's check)
/// deserialised into a matrix whose element accesses are out of bounds.
#[test]
fn state_with_a_history_record_of_the_wrong_shape_is_refused() {
    let mut v = two_update_state();
    v["history"][1]["covariance"] = serde_json::json!([[], 1u64 << 32, 1u64 << 32]);
    let e = PiBB::from_json(&v.to_string()).unwrap_err().to_string();
    // (nalgebra's own Deserialize multiplies the shape unchecked: a panic in debug builds, an
    // empty 2³² × 2³² matrix in release ones; crate::matrix_serde checks it.)
    assert!(
        e.contains("a 4294967296 × 4294967296 matrix has more entries than usize can count"),
        "{e}"
    );
    let mut v = two_update_state();
    v["history"][0]["weights"] = serde_json::json!([1.0]);
    let e = PiBB::from_json(&v.to_string()).unwrap_err().to_string();
    assert!(
        e.contains("history[0]: 3 samples, 3 costs, 1 weights"),
        "{e}"
    );
    // The unmodified state still loads.
    PiBB::from_json(&two_update_state().to_string()).unwrap();
}
