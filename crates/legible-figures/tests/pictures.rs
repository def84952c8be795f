//! Pictures are written as SVG and PNG with text (bundled font, no system fonts needed).

use glmm_sim::{Button, ButtonScene, ButtonSceneConfig, TwoBlockConfig, TwoBlockEnv};
use legible_figures::pictures::{PathStyle, SceneSketch, StyledPath, draw_scene};

#[test]
fn two_block_picture_with_paths_is_written_as_svg_and_png() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let obs = env.reset(1);
    let mut path = vec![obs.robot0_eef_pos];
    for _ in 0..20 {
        path.push(env.step(&[0.6, 0.4, -0.5, 0.0]).unwrap().obs.robot0_eef_pos);
    }
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("two_block");
    let sketch = SceneSketch::two_block(&env);
    let paths = [StyledPath {
        points: &path,
        style: PathStyle {
            label: "to red".into(),
            color: [200, 0, 0],
            dashed: false,
        },
    }];
    let (svg, png) = draw_scene(&stem, &sketch, &paths).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("to red") && text.contains("top view"));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    assert!(bytes.len() > 10_000);
    // No temporary files left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn button_picture_and_non_finite_path_error() {
    let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
    let h = scene.home_tcp();
    let g = scene.button_position(Button::Yellow);
    let path = vec![[h.x, h.y, h.z], [g.x, g.y, g.z]];
    let dir = tempfile::tempdir().unwrap();
    let sketch = SceneSketch::buttons(&scene);
    let ok = [StyledPath {
        points: &path,
        style: PathStyle {
            label: "yellow".into(),
            color: [0, 0, 0],
            dashed: true,
        },
    }];
    draw_scene(dir.path().join("b"), &sketch, &ok).unwrap();
    let bad_pts = vec![[f64::NAN, 0.0, 0.0]];
    let bad = [StyledPath {
        points: &bad_pts,
        style: ok[0].style.clone(),
    }];
    assert!(draw_scene(dir.path().join("c"), &sketch, &bad).is_err());
}
