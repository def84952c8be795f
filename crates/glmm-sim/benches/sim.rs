//! Simulator benches (issue 3): `env_step` (random actions, two-block task), `env_step_contact`
//! (a scripted pick, physics running every step), `env_reset`, `fk`, `ik`; issue 17: the same
//! steps on the example-robot-data Panda with mesh colliders (`env_step_mesh`,
//! `env_step_contact_mesh`, `…_vhacd` with convex decompositions) and with the stricter grasp
//! and table rules (`…_strict`); issue 30: `env_step_n5` and `env_step_contact_n5`, the same
//! with five cubes in a row; issue 32: `env_batch_step_16`, one step of a `TwoBlockBatch` of 16
//! (random actions, NEXT_STEP autoreset; sequential, so ≈ 16 × `env_step`), and
//! `env_batch_step_16_pool2`, the same batch on a `lockstep::Pool` of 2 threads, one environment
//! per item, as `legible.envs.TwoBlockVectorEnv(16, num_threads=2)` steps it (the thread
//! scaling without Python), and `env_batch_step_16_rayon2`, the old split it replaced (4 chunks
//! on a rayon pool of 2 threads), kept as its same-session peer; and `env_batch_step_16_gap1ms…`:
//! the sequential batch and the pool of 2 with spin budgets 0, 200 µs and 2 ms when the caller
//! busy-works 1 ms between steps (a policy's inference on the calling core, untimed), which is
//! what the pool's spin budget is for.
//! Peer figures (robosuite 1.5.2 Lift, OSC_POSITION): 169 steps/s, soft reset 1.55 ms.
//! Targets: ≥ 17 000 steps/s and reset ≤ 50 µs.
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench sim`.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use criterion::{Criterion, criterion_group, criterion_main};
use glmm_sim::{BatchChunk, TwoBlockBatch};
use glmm_sim::{
    Cube, CubeLayout, GraspConfig, GraspRule, MeshColliders, Placement, RobotConfig, TableContact,
    TableContactConfig, TwoBlockConfig, TwoBlockEnv, UrdfLoadOptions, VisualMeshes,
};
use glmm_sim::{IkConfig, ik_position};
use glmm_sim::{PANDA_FRAMES, Q_MAX, Q_MIN, READY_POSE, panda_chain, tcp_position};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The example-robot-data Panda of the test fixture: link0…7 and the hand as convex hulls (or
/// V-HACD decompositions) of their collision STLs, fingers as 4 boxes each.
fn fixture_robot(mesh_colliders: MeshColliders) -> RobotConfig {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/example-robot-data/panda_description");
    let mut opts = UrdfLoadOptions {
        visual_meshes: VisualMeshes::Ignore,
        mesh_colliders,
        ..Default::default()
    };
    opts.packages.insert(
        "example-robot-data/robots/panda_description".into(),
        dir.clone(),
    );
    RobotConfig::urdf(dir.join("urdf/panda.urdf"), opts)
}

/// Random actions, reset when done.
fn bench_random_steps(c: &mut Criterion, name: &str, cfg: TwoBlockConfig) {
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut episode = 0;
    env.reset(episode);
    c.bench_function(name, |b| {
        b.iter(|| {
            let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let r = env.step(black_box(&a)).unwrap();
            if r.done {
                episode += 1;
                env.reset(episode);
            }
            r.obs
        })
    });
}

/// A scripted pick of the red cube (approach, descend, close, lift): every step near the
/// cubes runs physics, so this is the contact-heavy cost.
fn bench_contact_steps(c: &mut Criterion, name: &str, cfg: TwoBlockConfig) {
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let mut actions = Vec::new();
    let mut obs = env.reset(1);
    let cp = obs.cubes[Cube::Red.index()].pos;
    for (t, g, n) in [
        ([cp[0], cp[1], cp[2] + 0.1], -1.0, 30),
        ([cp[0], cp[1], cp[2]], -1.0, 20),
        ([cp[0], cp[1], cp[2]], 1.0, 8),
        ([cp[0], cp[1], cp[2] + 0.15], 1.0, 20),
    ] {
        for _ in 0..n {
            let mut a = [0.0, 0.0, 0.0, g];
            for i in 0..3 {
                a[i] = ((t[i] - obs.robot0_eef_pos[i]) / 0.05).clamp(-1.0, 1.0);
            }
            obs = env.step(&a).unwrap().obs;
            actions.push(a);
        }
    }
    assert_eq!(env.held(), Some(Cube::Red), "{name}");
    let mut k = 0;
    env.reset(1);
    c.bench_function(name, |b| {
        b.iter(|| {
            if k == actions.len() {
                k = 0;
                env.reset(1);
            }
            let r = env.step(black_box(&actions[k])).unwrap();
            k += 1;
            r.obs
        })
    });
}

/// Issue 30's five-cube scene: a row at x = 0, 0.15 m apart (the widest row of five that fits
/// the 0.8 m table with the placement noise).
fn five_cubes() -> TwoBlockConfig {
    TwoBlockConfig {
        layout: Some(CubeLayout {
            n_cubes: 5,
            placement: Placement::Row {
                x: 0.0,
                spacing: 0.15,
            },
            min_spacing: 0.1,
        }),
        ..Default::default()
    }
}

fn env_step(c: &mut Criterion) {
    bench_random_steps(c, "env_step", TwoBlockConfig::default());
    // Issue 30: the same random steps with five cubes (target ≥ 17 000 steps/s, as for two).
    bench_random_steps(c, "env_step_n5", five_cubes());
    bench_contact_steps(c, "env_step_contact_n5", five_cubes());
    bench_contact_steps(c, "env_step_contact", TwoBlockConfig::default());
    // The same with the example-robot-data Panda's mesh colliders (convex hulls).
    let mesh = TwoBlockConfig {
        robot: fixture_robot(MeshColliders::ConvexHull),
        ..Default::default()
    };
    bench_random_steps(c, "env_step_mesh", mesh.clone());
    bench_contact_steps(c, "env_step_contact_mesh", mesh);
    bench_contact_steps(
        c,
        "env_step_contact_mesh_vhacd",
        TwoBlockConfig {
            robot: fixture_robot(MeshColliders::ConvexDecomposition),
            ..Default::default()
        },
    );
    // The stricter rules of issue 12: grasp between the pads, link–table check every step.
    let strict = |robot| TwoBlockConfig {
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
    };
    bench_random_steps(c, "env_step_strict", strict(RobotConfig::default()));
    bench_random_steps(
        c,
        "env_step_mesh_strict",
        strict(fixture_robot(MeshColliders::ConvexHull)),
    );
    bench_contact_steps(
        c,
        "env_step_contact_mesh_strict",
        strict(fixture_robot(MeshColliders::ConvexHull)),
    );
}

fn env_reset(c: &mut Criterion) {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut seed = 0u64;
    c.bench_function("env_reset", |b| {
        b.iter(|| {
            seed += 1;
            env.reset(black_box(seed))
        })
    });
}

fn random_q(rng: &mut ChaCha8Rng) -> [f64; 7] {
    std::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]))
}

fn fk(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let qs: Vec<[f64; 7]> = (0..256).map(|_| random_q(&mut rng)).collect();
    let mut out = vec![Isometry3::identity(); PANDA_FRAMES.len()];
    let mut k = 0;
    c.bench_function("fk", |b| {
        b.iter(|| {
            k = (k + 1) % qs.len();
            panda_chain().fk_into(black_box(&qs[k]), &mut out);
            out[10]
        })
    });
}

/// Issue 32: one step of 16 environments in a batch (random actions as in `env_step`), into
/// buffers allocated once: sequential; on a `lockstep::Pool` of 2 threads, one environment per
/// item (the Python vector env's split); and, the old split, on a rayon pool of 2 threads in 4
/// chunks. The three do the same work: one episode (the horizon, 400 steps) of one fixed action
/// table from seeds 0..16, over and over, the reset between two episodes not timed; so an
/// iteration of one bench is an iteration of the others, whichever phase of the episode
/// criterion's sample counts end in.
fn env_batch_step(c: &mut Criterion) {
    let rayon_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let pool = lockstep::Pool::new(2).unwrap();
    let none = Duration::ZERO;
    bench_batch(c, "env_batch_step_16", Split::Sequential, none);
    bench_batch(c, "env_batch_step_16_pool2", Split::Lockstep(&pool), none);
    bench_batch(
        c,
        "env_batch_step_16_rayon2",
        Split::Rayon(&rayon_pool),
        none,
    );
}

/// How [`bench_batch`] steps the batch.
enum Split<'a> {
    Sequential,
    /// One environment per item.
    Lockstep(&'a lockstep::Pool),
    /// Four chunks, the split the lockstep pool replaced.
    Rayon(&'a rayon::ThreadPool),
}

/// One step of a `TwoBlockBatch` of 16 on the fixed action table (seeds 0..16, one episode over
/// and over, the reset between episodes untimed), split as `split`; before each step the caller
/// busy-works `gap` (untimed; zero: back to back).
fn bench_batch(c: &mut Criterion, name: &str, split: Split<'_>, gap: Duration) {
    let n = 16;
    let cfg = TwoBlockConfig::default();
    let horizon = cfg.horizon;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let table: Vec<f64> = (0..horizon * n * 4)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let seeds: Vec<u64> = (0..n as u64).collect();
    let mut batch = TwoBlockBatch::new(cfg, n).unwrap();
    let mut bufs = batch.buffers();
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut took = Duration::ZERO;
            for _ in 0..iters {
                if k % horizon == 0 {
                    batch.reset(&seeds, &mut bufs.obs).unwrap();
                }
                let actions = &table[(k % horizon) * n * 4..][..n * 4];
                k += 1;
                let busy = Instant::now();
                while busy.elapsed() < gap {
                    std::hint::spin_loop();
                }
                let out = bufs.out();
                let start = Instant::now();
                match split {
                    Split::Sequential => batch.step(black_box(actions), out).unwrap(),
                    Split::Lockstep(pool) => {
                        let mut chunks: Vec<_> = batch
                            .step_chunks(black_box(actions), out, 1)
                            .unwrap()
                            .collect();
                        pool.for_each(&mut chunks, BatchChunk::run);
                    }
                    Split::Rayon(pool) => {
                        let chunks: Vec<_> = batch
                            .step_chunks(black_box(actions), out, n.div_ceil(4))
                            .unwrap()
                            .collect();
                        pool.install(|| chunks.into_par_iter().for_each(|mut c| c.run()));
                    }
                }
                took += start.elapsed();
                black_box(bufs.obs[0]);
            }
            took
        })
    });
}

/// The batch of 16 when the caller works for 1 ms between two steps (busy, on its own core, like
/// a policy's forward pass; not timed): sequential, and on a `lockstep::Pool` of 2 whose workers
/// spin 0, 200 µs (the default) or 2 ms for the next step. With a budget below the gap the
/// workers have parked by the next step and pay a wake-up; with one above it they spin through the
/// gap on the other core. The same fixed action table as `env_batch_step`.
fn env_batch_step_gap(c: &mut Criterion) {
    let gap = Duration::from_millis(1);
    bench_batch(c, "env_batch_step_16_gap1ms", Split::Sequential, gap);
    for (name, spin) in [
        ("env_batch_step_16_pool2_gap1ms_spin0", Duration::ZERO),
        (
            "env_batch_step_16_pool2_gap1ms_spin200us",
            lockstep::DEFAULT_SPIN,
        ),
        (
            "env_batch_step_16_pool2_gap1ms_spin2ms",
            Duration::from_millis(2),
        ),
    ] {
        let pool = lockstep::Pool::with_spin(2, spin).unwrap();
        bench_batch(c, name, Split::Lockstep(&pool), gap);
    }
}

fn ik(c: &mut Criterion) {
    // Targets in the two-block workspace (robot base frame), from the ready pose.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let targets: Vec<_> = (0..256)
        .map(|_| {
            nalgebra::Vector3::new(
                rng.random_range(0.35..0.65),
                rng.random_range(-0.25..0.25),
                rng.random_range(-0.1..0.3),
            )
        })
        .collect();
    let cfg = IkConfig::default();
    let mut k = 0;
    c.bench_function("ik", |b| {
        b.iter(|| {
            k = (k + 1) % targets.len();
            ik_position(black_box(targets[k]), &READY_POSE, &cfg)
        })
    });
    // The per-control-step case: a 5 cm move warm-started from the current q.
    let start = ik_position(tcp_position(&READY_POSE), &READY_POSE, &cfg).q;
    let p0 = tcp_position(&start);
    let steps: Vec<_> = (0..256)
        .map(|_| p0 + nalgebra::Vector3::from_fn(|_, _| rng.random_range(-0.05..0.05)))
        .collect();
    c.bench_function("ik_warm_5cm", |b| {
        b.iter(|| {
            k = (k + 1) % steps.len();
            ik_position(black_box(steps[k]), &start, &cfg)
        })
    });
}

criterion_group!(
    benches,
    env_step,
    env_batch_step,
    env_batch_step_gap,
    env_reset,
    fk,
    ik
);
criterion_main!(benches);
