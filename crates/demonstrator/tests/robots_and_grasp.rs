//! The scripted demonstrator under the stricter simulator settings of issue 12 (grasp between
//! the finger pads, link–table penetration ending the episode) and on the example-robot-data
//! Panda with mesh collision geometry (issue 17). 280 demos each, as in the GLMM study.

use std::path::{Path, PathBuf};

use demonstrator::{DemonstratorConfig, MakeDemosReport, make_demos_report};
use glmm_sim::{
    GraspConfig, GraspRule, RobotConfig, TableContact, TableContactConfig, TwoBlockConfig,
    TwoBlockEnv, UrdfLoadOptions, VisualMeshes,
};

const N: usize = 280;

fn fixture_robot() -> RobotConfig {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../glmm-sim/tests/fixtures/example-robot-data/panda_description");
    let mut opts = UrdfLoadOptions {
        visual_meshes: VisualMeshes::Ignore,
        ..Default::default()
    };
    opts.packages.insert(
        "example-robot-data/robots/panda_description".into(),
        PathBuf::from(&dir),
    );
    RobotConfig::urdf(dir.join("urdf/panda.urdf"), opts)
}

fn strict(robot: RobotConfig) -> TwoBlockConfig {
    TwoBlockConfig {
        robot,
        grasp: GraspConfig {
            rule: GraspRule::BetweenPads,
            ..Default::default()
        },
        table_contact: TableContactConfig {
            mode: TableContact::EndEpisode,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn demos(sim: &TwoBlockConfig) -> MakeDemosReport {
    make_demos_report(sim, &DemonstratorConfig::default(), N, 0, |_| {}).unwrap()
}

fn summary(name: &str, r: &MakeDemosReport) {
    println!(
        "{name}: {} demos, {} attempts, {} failed ({:.1} % of attempts succeed)",
        r.demos.len(),
        r.attempts,
        r.failures.len(),
        100.0 * (1.0 - r.failure_rate())
    );
    for f in &r.failures {
        println!("  demo {} ({:?}): {}", f.demo_index, f.plan.mode, f.reason);
    }
}

/// Replays every demo's actions open loop: each succeeds at its last step, lifting its target,
/// and never touches the table.
fn replay(sim: &TwoBlockConfig, r: &MakeDemosReport) {
    let mut env = TwoBlockEnv::new(sim.clone()).unwrap();
    for d in &r.demos {
        env.reset(d.reset_seed.unwrap());
        let t = d.num_samples();
        for (k, a) in d.actions.rows().enumerate() {
            let step = env.step(a).unwrap();
            assert!(step.info.failure.is_none(), "{}: {:?}", d.name, step.info);
            assert_eq!(step.success, k + 1 == t, "{}: step {k} of {t}", d.name);
        }
        assert_eq!(env.held().map(|c| c.index()), d.target, "{}", d.name);
    }
}

#[test]
fn all_280_scripted_demos_succeed_with_the_grasp_between_the_pads() {
    let sim = strict(RobotConfig::default());
    let r = demos(&sim);
    summary("bundled Panda, BetweenPads + EndEpisode", &r);
    assert_eq!(r.demos.len(), N);
    assert_eq!(r.attempts, N, "every first attempt succeeds");
    assert!(r.failures.is_empty());
    replay(&sim, &r);
}

#[test]
fn scripted_demos_on_the_example_robot_data_panda() {
    // Today's rules, and the strict ones, on the mesh-collision Panda.
    for (name, sim) in [
        (
            "fixture Panda, default rules",
            TwoBlockConfig {
                robot: fixture_robot(),
                ..Default::default()
            },
        ),
        (
            "fixture Panda, BetweenPads + EndEpisode",
            strict(fixture_robot()),
        ),
    ] {
        let r = demos(&sim);
        summary(name, &r);
        assert_eq!(r.demos.len(), N);
        // The fixture's finger pads are a little narrower and shorter than the bundled boxes
        // (17.5 × 18.5 mm against 20 × 55 mm), which could cost a demo; none is lost today.
        assert!(
            r.failure_rate() <= 0.02,
            "{name}: {} of {} attempts failed",
            r.failures.len(),
            r.attempts
        );
        replay(&sim, &r);
    }
}
