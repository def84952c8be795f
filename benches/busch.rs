//! Benches of the Busch study: one trial (trajectory + observer + cost) and Experiment A with
//! nine observers, in glmm-sim's button scene.

use criterion::{Criterion, criterion_group};
use legible::busch_study::{
    CostConfig, Evaluator, Experiment, PolicyConfig, PolicyKind, Robot, SimulatedObserver,
    StudyConfig, Trial, WorldConfig, run_study,
};
use std::hint::black_box;

fn button_trial(c: &mut Criterion) {
    let mut robot = Robot::new(
        PolicyConfig::default(),
        WorldConfig::default().build().unwrap(),
    )
    .unwrap();
    let buttons = robot.buttons();
    let cost = CostConfig::default();
    let pop = legible::busch_study::PopulationConfig::default();
    for kind in [PolicyKind::Dmp, PolicyKind::Viapoint] {
        let theta: Vec<f64> = robot.theta0(kind, 0).iter().map(|t| t + 0.5).collect();
        let mut observer = SimulatedObserver::new(pop.observer(1, 0), &buttons).unwrap();
        c.bench_function(&format!("button_trial/{}", kind.label()), |b| {
            b.iter(|| {
                let e = robot.execute(kind, 0, black_box(&theta)).unwrap();
                let r = observer
                    .evaluate(&Trial {
                        index: 0,
                        times: &e.times,
                        tcp: &e.tcp,
                        t_robot: e.t_robot,
                        robot_button: 0,
                    })
                    .unwrap();
                black_box(cost.evaluate(e.t_robot, r.t_subject, r.pressed != 0, e.jerk, 0.01))
            })
        });
    }
}

fn experiments(c: &mut Criterion) {
    let base = StudyConfig {
        out: None,
        figures: false,
        quiet: true,
        threads: 1,
        ..Default::default()
    };
    let mut g = c.benchmark_group("busch");
    g.sample_size(10);
    g.bench_function("experiment_a_9", |b| {
        let cfg = StudyConfig {
            experiments: vec![Experiment::A],
            ..base.clone()
        };
        b.iter(|| black_box(run_study(&cfg).unwrap()))
    });
    g.bench_function("experiments_abcd_2_threads", |b| {
        let cfg = StudyConfig {
            threads: 2,
            ..base.clone()
        };
        b.iter(|| black_box(run_study(&cfg).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, button_trial, experiments);

fn main() {
    // plotters renders text with ab_glyph, which needs a registered font (criterion's plots).
    assert!(legible::figures::register_fonts());
    benches();
    Criterion::default().configure_from_args().final_summary();
}
