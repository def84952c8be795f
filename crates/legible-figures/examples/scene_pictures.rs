//! Draws both scenes with a few TCP paths: `cargo run -p glmm-sim --release --example
//! scene_pictures -- <out_dir>` writes `two_block.{svg,png}` and `buttons.{svg,png}`.

use glmm_sim::{Button, ButtonScene, ButtonSceneConfig, TwoBlockConfig, TwoBlockEnv};
use legible_figures::pictures::{PathStyle, SceneSketch, StyledPath, draw_scene};

fn main() -> anyhow::Result<()> {
    let out = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    std::fs::create_dir_all(&out)?;
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default())?;
    let mut paths = Vec::new();
    for &cube in env.cubes() {
        let mut obs = env.reset(3);
        let c = obs.cubes[cube.index()].pos;
        let mut path = vec![obs.robot0_eef_pos];
        for (t, g, n) in [
            ([c[0], c[1], c[2] + 0.1], -1.0, 30),
            ([c[0], c[1], c[2]], -1.0, 20),
            ([c[0], c[1], c[2]], 1.0, 8),
            ([c[0], c[1], c[2] + 0.15], 1.0, 20),
        ] {
            for _ in 0..n {
                let mut a = [0.0, 0.0, 0.0, g];
                for i in 0..3 {
                    a[i] = ((t[i] - obs.robot0_eef_pos[i]) / 0.05).clamp(-1.0, 1.0);
                }
                obs = env.step(&a)?.obs;
                path.push(obs.robot0_eef_pos);
            }
        }
        println!("{cube:?}: lifted = {:?}", env.held());
        paths.push((format!("pick {cube:?}"), path));
    }
    let styled: Vec<StyledPath> = paths
        .iter()
        .zip([[200, 0, 0], [0, 140, 0]])
        .map(|((l, p), c)| StyledPath {
            points: p,
            style: PathStyle {
                label: l.clone(),
                color: c,
                dashed: false,
            },
        })
        .collect();
    env.reset(3);
    let (svg, png) = draw_scene(
        format!("{out}/two_block"),
        &SceneSketch::two_block(&env),
        &styled,
    )?;
    println!("{} {}", svg.display(), png.display());

    let scene = ButtonScene::new(ButtonSceneConfig::default())?;
    let mut bpaths = Vec::new();
    for b in Button::ALL {
        let (s, g) = (scene.home_tcp(), scene.button_position(b));
        let times: Vec<f64> = (0..101).map(|i| i as f64 * 0.015).collect();
        let pts: Vec<[f64; 3]> = times
            .iter()
            .map(|t| {
                let u = t / 1.5;
                let m = viapoint::min_jerk_scaling(u);
                let lift = 0.1 * (std::f64::consts::PI * u).sin();
                let p = s + (g - s) * m;
                [p.x, p.y, p.z + lift]
            })
            .collect();
        let (traj, worst) = scene.task_path_to_joints(&times, &pts)?;
        let r = scene.play(&traj)?;
        println!(
            "{b:?}: pressed {:?} at T_robot = {:?}, worst IK {worst:?}",
            r.pressed, r.t_robot
        );
        bpaths.push((format!("{b:?}"), r.tcp));
    }
    let styled: Vec<StyledPath> = bpaths
        .iter()
        .zip([false, true])
        .map(|((l, p), d)| StyledPath {
            points: p,
            style: PathStyle {
                label: l.clone(),
                color: [0, 0, 0],
                dashed: d,
            },
        })
        .collect();
    let (svg, png) = draw_scene(
        format!("{out}/buttons"),
        &SceneSketch::buttons(&scene),
        &styled,
    )?;
    println!("{} {}", svg.display(), png.display());
    Ok(())
}
