"""legible.envs.ButtonPress against glmm_sim::ButtonPressEnv: the traces in fixtures/env_traces.json
("button_press", written by crates/glmm-sim/tests/python_fixtures.rs) replayed step for step, bit
for bit; check_env, gymnasium.make, the path for Dragan's legibility, and bad arguments."""

import json
import pathlib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from legible import envs, metrics

CASES = json.loads(
    (pathlib.Path(__file__).parent / "fixtures" / "env_traces.json").read_text()
)["button_press"]


def hex_bits(s):
    return np.array([int(s[i : i + 16], 16) for i in range(0, len(s), 16)], dtype=np.uint64)


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['name']}-seed{c['seed']}")
@pytest.mark.parametrize("flat", [False, True], ids=["dict", "flat"])
def test_button_press_matches_rust_fixture(case, flat):
    env = envs.ButtonPress(**case["kwargs"], flat=flat)
    obs, info = env.reset(seed=case["seed"])
    assert info["target"] == case["target"]
    f = lambda o: o if flat else np.concatenate([o[k] for k, _, _ in env.layout])  # noqa: E731
    np.testing.assert_array_equal(bits(f(obs)), hex_bits(case["reset_obs"]))
    for t, (a, want) in enumerate(zip(case["actions"], case["steps"])):
        obs, reward, terminated, truncated, info = env.step(a)
        np.testing.assert_array_equal(bits(f(obs)), hex_bits(want["obs"]), err_msg=f"step {t}")
        assert bits(reward) == int(want["reward"], 16)
        assert (terminated, truncated) == (want["terminated"], want["truncated"])
        assert info["pressed"] == want["pressed"] and info["step"] == want["step"]
    path, times = env.path()
    np.testing.assert_array_equal(bits(path).ravel(), hex_bits(case["path"]))
    np.testing.assert_array_equal(bits(times), hex_bits(case["path_times"]))


def test_fixture_presses_both_buttons():
    rewards = {c["steps"][-1]["reward"] for c in CASES if c["steps"][-1]["terminated"]}
    assert rewards == {"3ff0000000000000", "bff0000000000000"}  # +1 and -1


@pytest.mark.parametrize("kwargs", [{}, {"flat": True}, {"target": "yellow", "horizon": 2}],
                         ids=["default", "flat", "yellow-h2"])
def test_check_env(kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(envs.ButtonPress(**kwargs), skip_render_check=True)
    others = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert others == [], others


def test_make_and_legibility_of_a_press():
    env = gymnasium.make("legible/ButtonPress-v0", target="red").unwrapped
    obs, info = env.reset(seed=0)
    assert info["target"] == 0 and list(obs["target"]) == [1.0, 0.0]
    goal = obs["buttonA_pos"]
    for _ in range(300):
        a = np.clip((goal - obs["robot0_eef_pos"]) / 0.005, -1, 1)
        obs, r, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert term and r == 1.0 and info["pressed"] == 0
    path, times = env.path()
    goals = np.stack([obs["buttonA_pos"], obs["buttonB_pos"]])
    leg = metrics.GoalPosterior(goals).legibility(times, path, 0)
    assert 0.0 < leg < 1.0
    assert env.config["target"] == "Red"


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"target": "blue"}, ValueError, "invalid `target` = 'blue'"),
        ({"horizon": 0}, ValueError, "horizon"),
        ({"max_step": float("nan")}, ValueError, "invalid `max_step` = nan"),
        ({"config": {"scen": {}}}, ValueError, "unknown field `scen`"),
        ({"config": {"scene": {"buttons_center": [1.5, 0.0]}}}, ValueError, "unreachable"),
        ({"robot_urdf": "/nonexistent/robot.urdf"}, FileNotFoundError, "cannot read URDF file"),
    ],
)
def test_bad_arguments(kwargs, exc, match):
    with pytest.raises(exc, match=None) as e:
        envs.ButtonPress(**kwargs)
    assert match in str(e.value)


@pytest.mark.parametrize(
    "action, match",
    [([0.0, 0.0], "action: expected length 3, got 2"),
     ([0.0, 0.0, float("inf")], "action[2] is not finite (inf)")],
)
def test_bad_action_changes_nothing(action, match):
    env = envs.ButtonPress(flat=True)
    before, _ = env.reset(seed=1)
    with pytest.raises(ValueError) as e:
        env.step(action)
    assert match in str(e.value)
    np.testing.assert_array_equal(env.native.observe(), before)
    with pytest.raises(ValueError, match="2\\*\\*64"):
        env.reset(seed=-1)


SCENE_CASES = json.loads(
    (pathlib.Path(__file__).parent / "fixtures" / "env_traces.json").read_text()
)["button_scene"]


@pytest.mark.parametrize("case", SCENE_CASES, ids=lambda c: c["name"])
def test_button_scene_matches_rust_fixture(case):
    scene = envs.ButtonScene()
    q, ik = scene.task_path_to_joints(case["times"], case["tcp_path"])
    np.testing.assert_array_equal(bits(q).ravel(), hex_bits(case["q"]))
    assert ik["converged"] == case["ik_converged"]
    assert bits(ik["residual"]) == int(case["ik_residual"], 16)
    r = scene.play(case["times"], q)
    assert r["pressed"] == case["pressed"] and r["press_index"] == case["press_index"]
    if case["t_robot"] is None:
        assert r["t_robot"] is None
    else:
        assert bits(r["t_robot"]) == int(case["t_robot"], 16)
    np.testing.assert_array_equal(bits(r["tcp"]).ravel(), hex_bits(case["played_tcp"]))
    assert r["q"].shape == (len(case["times"]), 7) and r["limits_clamped"] == case["limits_clamped"]
    if case["pressed"] is not None:
        assert scene.button_at(r["tcp"][case["press_index"]]) == case["pressed"]


def test_button_scene_errors_and_accessors():
    scene = envs.ButtonScene()
    assert scene.home_q.shape == (7,) and scene.home_tcp.shape == (3,)
    np.testing.assert_allclose(scene.button_position(0) - scene.button_position(1), [0, 0.1, 0],
                               atol=1e-12)
    with pytest.raises(ValueError, match="0 \\(red\\) or 1 \\(yellow\\)"):
        scene.button_position(2)
    with pytest.raises(ValueError, match="invalid trajectory: times\\[1\\] = 0 is not after"):
        scene.play([0.0, 0.0], np.zeros((2, 7)))
    with pytest.raises(ValueError, match="`q` must have shape \\(T, 7\\)"):
        scene.play([0.0, 1.0], np.zeros((2, 6)))
    with pytest.raises(ValueError, match="invalid trajectory: 2 times but 1 path points"):
        scene.task_path_to_joints([0.0, 1.0], [[0.4, 0.0, 0.3]])
    with pytest.raises(ValueError, match="is not finite"):
        scene.task_path_to_joints([0.0], [[np.nan, 0.0, 0.3]])
    with pytest.raises(ValueError, match="unreachable"):
        envs.ButtonScene({"buttons_center": [1.5, 0.0]})
    with pytest.raises(ValueError, match="unknown field `button_radus`"):
        envs.ButtonScene({"button_radus": 0.02})
    assert envs.ButtonScene({"button_separation": 0.2}).config["button_separation"] == 0.2
