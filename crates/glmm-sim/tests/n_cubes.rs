//! The N-cube pick scene ([`CubeLayout`]): placement at the rule's positions, refusals before
//! anything runs, a scripted pick of each commanded cube at N = 3 and 5, ties in `lifted`, the
//! wider observation and snapshots over N cubes.

mod common;

use glmm_sim::{
    Cube, CubeLayout, EnvState, Error, Obs, Placement, TwoBlockConfig, TwoBlockEnv, obs_dim,
    obs_layout,
};

fn row_config(n_cubes: usize, spacing: f64) -> TwoBlockConfig {
    TwoBlockConfig {
        layout: Some(CubeLayout {
            n_cubes,
            placement: Placement::Row { x: 0.0, spacing },
            min_spacing: 0.1,
        }),
        ..Default::default()
    }
}

#[test]
fn n_cube_scenes_reset_with_the_cubes_at_the_rules_positions() {
    for (n, spacing) in [(3, 0.2), (4, 0.15), (5, 0.15)] {
        let cfg = row_config(n, spacing);
        let nominal = cfg.nominal_cube_xy();
        let mut env = TwoBlockEnv::new(cfg.clone()).unwrap();
        assert_eq!(env.n_cubes(), n);
        assert_eq!(env.cubes(), Cube::first(n));
        for seed in 0..5 {
            let obs = env.reset(seed);
            assert_eq!(obs.cubes.len(), n);
            assert_eq!(obs.to_flat().len(), obs_dim(n));
            let starts = env.cube_start_positions();
            assert_eq!(starts.len(), n);
            for k in 0..n {
                let p = obs.cubes[k].pos;
                for a in 0..3 {
                    approx::assert_relative_eq!(p[a], starts[k][a], epsilon = 1e-6);
                }
                for a in 0..2 {
                    let d = (starts[k][a] - nominal[k][a]).abs();
                    assert!(d <= cfg.placement_noise, "n {n} seed {seed} cube {k}: {d}");
                }
                approx::assert_relative_eq!(p[2], 0.8 + 0.02, epsilon = 1e-6);
                let key = format!("cube{}_pos", Cube::ALL[k].letter());
                let r = obs_layout(n).iter().find(|(name, _)| *name == key).unwrap();
                assert_eq!(&obs.to_flat()[r.1.clone()], &p[..]);
            }
        }
    }
}

#[test]
fn an_arc_scene_resets_on_its_arc() {
    let cfg = TwoBlockConfig {
        layout: Some(CubeLayout {
            n_cubes: 4,
            placement: Placement::Arc {
                radius: 0.6,
                center: [-0.56, 0.0],
                span: 1.0,
            },
            min_spacing: 0.1,
        }),
        ..Default::default()
    };
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let obs = env.reset(3);
    for c in obs.cubes.iter() {
        let r = (c.pos[0] + 0.56).hypot(c.pos[1]);
        assert!((r - 0.6).abs() <= 0.02 * 2f64.sqrt() + 1e-12, "r = {r}");
    }
}

#[test]
fn the_commanded_cube_is_picked_and_named_at_3_and_5_cubes() {
    for (n, spacing) in [(3, 0.2), (5, 0.15)] {
        let mut env = TwoBlockEnv::new(row_config(n, spacing)).unwrap();
        for (k, &cube) in Cube::first(n).iter().enumerate() {
            let lifted = common::scripted_pick(&mut env, 20 + k as u64, cube, 35);
            assert_eq!(lifted, Some(cube), "n {n}: commanded {cube:?}");
            assert_eq!(env.held(), Some(cube));
            // The others stayed where they were put.
            let starts = env.cube_start_positions().to_vec();
            for &other in env.cubes().iter().filter(|c| **c != cube) {
                let p = env.cube_pose(other).translation.vector;
                let s = starts[other.index()];
                assert!(
                    (p.x - s[0]).abs() < 1e-3 && (p.y - s[1]).abs() < 1e-3,
                    "n {n}: {other:?} moved while picking {cube:?}"
                );
            }
        }
    }
}

#[test]
fn bad_counts_and_layouts_that_do_not_fit_are_refused_before_the_scene_is_built() {
    match TwoBlockEnv::new(row_config(6, 0.1)) {
        Err(e @ Error::CubeCount { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("layout.n_cubes") && msg.contains('6'), "{msg}");
            assert!(msg.contains('2') && msg.contains('5'), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        TwoBlockEnv::new(row_config(1, 0.1)),
        Err(Error::CubeCount { found: 1, .. })
    ));
    match TwoBlockEnv::new(row_config(5, 0.2)) {
        Err(e @ Error::PlacementDoesNotFit { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("table_size") && msg.contains("5 cubes"),
                "{msg}"
            );
            assert!(msg.contains("0.44") && msg.contains("0.4"), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        TwoBlockEnv::new(row_config(4, 0.12)),
        Err(Error::PlacementDoesNotFit {
            field: "layout.placement",
            n_cubes: 4,
            ..
        })
    ));
}

#[test]
fn a_two_cube_row_at_0_2_is_the_default_scene_bit_for_bit() {
    let mut a = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut b = TwoBlockEnv::new(row_config(2, 0.2)).unwrap();
    for seed in [0, 7, 11] {
        let (oa, ob) = (a.reset(seed), b.reset(seed));
        assert_eq!(oa.to_flat().len(), 29);
        let bits = |o: &Obs| o.to_flat().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&oa), bits(&ob));
        for t in 0..60 {
            let act = [
                (t as f64 * 0.3).sin(),
                0.4,
                -0.6,
                if t < 30 { -1.0 } else { 1.0 },
            ];
            let (ra, rb) = (a.step(&act).unwrap(), b.step(&act).unwrap());
            assert_eq!(bits(&ra.obs), bits(&rb.obs));
            assert_eq!(ra.lifted, rb.lifted);
        }
    }
}

#[test]
fn a_tie_in_height_names_the_lowest_index() {
    let mut env = TwoBlockEnv::new(row_config(5, 0.15)).unwrap();
    env.reset(0);
    let lifted_after = |env: &mut TwoBlockEnv, lift: &[(usize, f64)]| {
        let mut s: EnvState =
            serde_json::from_str(&serde_json::to_string(&env.state()).unwrap()).unwrap();
        for &(k, z) in lift {
            s.cube_poses[k][2] = z;
            s.cube_sleeping[k] = false;
        }
        env.set_state(&s).unwrap();
        env.step(&[0.0; 4]).unwrap().lifted
    };
    assert_eq!(
        lifted_after(&mut env, &[(1, 1.0), (3, 1.0)]),
        Some(Cube::Green)
    );
    env.reset(0);
    assert_eq!(
        lifted_after(&mut env, &[(1, 1.0), (3, 1.001)]),
        Some(Cube::Yellow)
    );
    env.reset(0);
    assert_eq!(lifted_after(&mut env, &[(4, 1.0)]), Some(Cube::Purple));
}

#[test]
fn five_cube_snapshots_replay_exactly_and_refuse_another_count() {
    let mut env = TwoBlockEnv::new(row_config(5, 0.15)).unwrap();
    let mut obs = env.reset(4);
    let c = obs.cubes[Cube::Blue.index()].pos;
    for (target, n) in [
        ([c[0], c[1], c[2] + 0.12], 40),
        ([c[0], c[1], c[2] + 0.005], 30),
    ] {
        for _ in 0..n {
            obs = env.step(&common::towards(&obs, target, -1.0)).unwrap().obs;
        }
    }
    let s = env.state();
    assert_eq!(s.cube_poses.len(), 5);
    let run = |env: &mut TwoBlockEnv| {
        (0..30)
            .flat_map(|t| {
                let dz = if t < 10 { 0.0 } else { 0.5 };
                env.step(&[0.0, 0.0, dz, 1.0]).unwrap().obs.to_flat()
            })
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    let first = run(&mut env);
    env.set_state(&s).unwrap();
    assert_eq!(run(&mut env), first);
    assert_eq!(env.held(), Some(Cube::Blue));
    let mut two = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    match two.set_state(&s) {
        Err(Error::InvalidState { reason }) => assert!(reason.contains("5 cubes"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_default_config_json_has_no_layout_and_a_layout_round_trips() {
    let json = serde_json::to_string(&TwoBlockConfig::default()).unwrap();
    assert!(!json.contains("layout"), "{json}");
    let cfg = row_config(4, 0.15);
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(
        json.contains(r#""layout":{"n_cubes":4,"placement":{"kind":"row""#),
        "{json}"
    );
    assert_eq!(serde_json::from_str::<TwoBlockConfig>(&json).unwrap(), cfg);
}

#[test]
fn the_n_goal_studys_scene_is_the_preregistered_row_and_two_is_todays() {
    // N = 2 is the default scene itself (no layout: its config serialises as today's).
    assert_eq!(
        TwoBlockConfig::with_goals(2, "goals").unwrap(),
        TwoBlockConfig::default()
    );
    for (n, table_y) in [(3, 0.8), (4, 0.8), (5, 1.0)] {
        let cfg = TwoBlockConfig::with_goals(n, "goals").unwrap();
        cfg.validate().unwrap();
        assert_eq!(cfg.n_cubes(), n);
        assert!((cfg.table_size[1] - table_y).abs() < 1e-12, "N = {n}");
        let xy = cfg.nominal_cube_xy();
        for k in 1..n {
            assert!(
                (xy[k - 1][1] - xy[k][1] - 0.2).abs() < 1e-12,
                "N = {n}: {xy:?}"
            );
            assert_eq!(xy[k][0], 0.0);
        }
        TwoBlockEnv::new(cfg).unwrap();
    }
    for n in [0, 1, 6] {
        match TwoBlockConfig::with_goals(n, "goals") {
            Err(Error::CubeCount {
                field: "goals",
                min: 2,
                max: 5,
                found,
            }) => assert_eq!(found, n),
            other => panic!("N = {n}: {other:?}"),
        }
    }
}

#[test]
fn only_the_middle_cube_of_an_odd_row_has_no_side() {
    assert!((0..2).all(|k| TwoBlockConfig::default().cube_has_side(k)));
    for n in [3, 4, 5] {
        let cfg = TwoBlockConfig::with_goals(n, "goals").unwrap();
        let sideless: Vec<usize> = (0..n).filter(|&k| !cfg.cube_has_side(k)).collect();
        let expected: Vec<usize> = if n % 2 == 1 { vec![n / 2] } else { vec![] };
        assert_eq!(sideless, expected, "N = {n}");
        assert!(!cfg.cube_has_side(n), "out of range");
    }
}
