"""legible.envs.TwoBlock against the Rust environment: fixtures/env_traces.json was written by
crates/glmm-sim/tests/python_fixtures.rs (LEGIBLE_BLESS=1 regenerates it) from glmm_sim::TwoBlockEnv
on the same seeds and actions; every observation is compared bit for bit. Also check_env,
gymnasium.make and the keyword arguments."""

import json
import pathlib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import legible
from legible import envs

FIXTURE = json.loads(
    (pathlib.Path(__file__).parent / "fixtures" / "env_traces.json").read_text()
)
CASES = FIXTURE["two_block"]
GLMM_SIM = pathlib.Path(__file__).resolve().parents[2] / "glmm-sim"
FIXTURE_ROBOT = GLMM_SIM / "tests/fixtures/example-robot-data/panda_description"


def hex_bits(s):
    """A string of 16-digit hex f64 bits -> uint64 array."""
    return np.array([int(s[i : i + 16], 16) for i in range(0, len(s), 16)], dtype=np.uint64)


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def flat_of(env, obs):
    """The flat observation of a dict observation, in the Rust layout order."""
    return np.concatenate([obs[k] for k, _, _ in env.layout])


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['name']}-seed{c['seed']}")
@pytest.mark.parametrize("flat", [False, True], ids=["dict", "flat"])
def test_two_block_matches_rust_fixture(case, flat):
    env = envs.TwoBlock(**case["kwargs"], flat=flat)
    obs, info = env.reset(seed=case["seed"])
    assert info["seed"] == case["seed"]
    f = obs if flat else flat_of(env, obs)
    np.testing.assert_array_equal(bits(f), hex_bits(case["reset_obs"]))
    np.testing.assert_array_equal(bits(info["cube_start"]).ravel(), hex_bits(case["cube_start"]))
    for t, (a, want) in enumerate(zip(case["actions"], case["steps"])):
        obs, reward, terminated, truncated, info = env.step(np.array(a))
        f = obs if flat else flat_of(env, obs)
        np.testing.assert_array_equal(bits(f), hex_bits(want["obs"]), err_msg=f"step {t}")
        assert bits(reward) == int(want["reward"], 16), t
        assert isinstance(reward, float) and isinstance(terminated, bool)
        assert (terminated, truncated) == (want["terminated"], want["truncated"]), t
        assert info["success"] == want["success"]
        assert info["lifted"] == want["lifted"] and info["held"] == want["held"]
        assert info["physics_steps"] == want["physics_steps"] and info["step"] == want["step"]
        assert (info["failure"] is not None) == want["failure"]


def test_fixture_covers_the_flags():
    steps = [s for c in CASES for s in c["steps"]]
    assert any(s["success"] and s["terminated"] for s in steps)
    assert any(s["truncated"] for s in steps)
    assert any(s["physics_steps"] > 0 for s in steps)
    assert any(s["held"] is not None for s in steps)


def test_float32_observations_are_the_cast_rust_values():
    case = next(c for c in CASES if c["name"] == "pick_red")
    env = envs.TwoBlock(**case["kwargs"], obs_dtype=np.float32, flat=True)
    obs, _ = env.reset(seed=case["seed"])
    for a, want in zip(case["actions"][:50], case["steps"][:50]):
        obs, *_ = env.step(a)
        assert obs.dtype == np.float32
        np.testing.assert_array_equal(obs, hex_bits(want["obs"]).view(np.float64).astype(np.float32))
        assert env.observation_space.contains(obs)


def test_wrapper_matches_native():
    """The Gymnasium wrapper against _native.TwoBlockEnv in process, 20 seeds."""
    rng = np.random.default_rng(0)
    env = envs.TwoBlock(n_cubes=2, horizon=30)
    native = legible._native.TwoBlockEnv(2, json.dumps({"horizon": 30}))
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(bits(flat_of(env, obs)), bits(native.reset(seed)))
        for _ in range(15):
            a = rng.uniform(-1, 1, 4)
            obs, r, term, trunc, info = env.step(a)
            f, r2, term2, trunc2, info2 = native.step(a)
            np.testing.assert_array_equal(bits(flat_of(env, obs)), bits(f))
            assert (r, term, trunc, info) == (r2, term2, trunc2, info2)


def test_obs_dict_keys_are_robosuite_names():
    env = envs.TwoBlock(n_cubes=3)
    obs, _ = env.reset(seed=1)
    assert [k for k, _, _ in env.layout] == [
        "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos",
        "cubeA_pos", "cubeA_quat", "gripper_to_cubeA",
        "cubeB_pos", "cubeB_quat", "gripper_to_cubeB",
        "cubeC_pos", "cubeC_quat", "gripper_to_cubeC",
    ]
    assert set(obs) == set(env.observation_space.spaces)
    assert env.observation_space.contains(obs)
    assert env.observation_space["cubeC_pos"].shape == (3,)
    assert envs.obs_layout(5)[-1] == ("gripper_to_cubeE", 56, 59)
    flat = envs.TwoBlock(n_cubes=3, flat=True)
    assert flat.observation_space.shape == (39,)


def _check_env_allowing_only_inf_bound_warnings(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    others = [
        str(w.message) for w in caught
        if "infinity" not in str(w.message)
    ]
    assert others == [], others


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"n_cubes": 5}, {"flat": True}, {"n_cubes": 3, "flat": True, "obs_dtype": np.float32},
     {"grasp_rule": "proximity", "table_contact": "report", "horizon": 2}],
    ids=["default", "n_cubes=5", "flat", "n3-flat-f32", "proximity-report-h2"],
)
def test_check_env(kwargs):
    _check_env_allowing_only_inf_bound_warnings(envs.TwoBlock(**kwargs))


def test_gym_make_registered():
    env = gymnasium.make("legible/TwoBlock-v0", n_cubes=3)
    assert env.unwrapped.n_cubes == 3
    obs, _ = env.reset(seed=4)
    assert "cubeC_pos" in obs
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert isinstance(r, float)
    env.close()
    env.close()  # idempotent
    assert gymnasium.spec("legible/TwoBlock-v0").vector_entry_point == "legible.envs:TwoBlockVectorEnv"
    # the module-prefixed form imports legible.envs itself
    env = gymnasium.make("legible.envs:legible/TwoBlock-v0", flat=True)
    assert env.observation_space.shape == (29,)


def test_make_kwargs_reach_the_rust_config():
    env = gymnasium.make(
        "legible/TwoBlock-v0", grasp_rule="proximity", table_contact="ignore",
        table_contact_tolerance=0.002, horizon=50, placement_noise=0.0, joint_noise=0.0,
        yaw_noise=0.1, config={"friction": 0.8, "grasp": {"min_pad_overlap": 0.004}},
    ).unwrapped
    cfg = env.config
    assert cfg["grasp"] == {"rule": "proximity", "min_pad_overlap": 0.004, "max_normal_angle": 0.5}
    assert cfg["table_contact"] == {"mode": "ignore", "tolerance": 0.002}
    assert (cfg["horizon"], cfg["placement_noise"], cfg["joint_noise"]) == (50, 0.0, 0.0)
    assert (cfg["yaw_noise"], cfg["friction"]) == (0.1, 0.8)
    assert env.horizon == 50
    # no noise: every seed gives the same start
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    np.testing.assert_array_equal(a["robot0_eef_pos"], b["robot0_eef_pos"])


def test_urdf_robot():
    """The example-robot-data Panda of glmm-sim's test fixture, from its URDF file."""
    env = envs.TwoBlock(
        robot_urdf=FIXTURE_ROBOT / "urdf/panda.urdf",
        urdf_options={
            "packages": {"example-robot-data/robots/panda_description": str(FIXTURE_ROBOT)},
            "visual_meshes": "ignore",
        },
    )
    assert env.config["robot"]["description"]["urdf"]["path"].endswith("panda.urdf")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step([0.0, 0.0, -1.0, -1.0])
    assert env.observation_space.contains(obs)


def test_reset_without_seed_repeats_and_seeds_differ():
    a = envs.TwoBlock()
    b = envs.TwoBlock()
    oa, ia = a.reset()
    ob, ib = b.reset()
    assert ia["seed"] == ib["seed"]  # never seeded: as if seeded with 0, no OS entropy
    np.testing.assert_array_equal(flat_of(a, oa), flat_of(b, ob))
    o1, _ = a.reset(seed=1)
    o2, _ = a.reset(seed=2)
    assert not np.array_equal(o1["cubeA_pos"], o2["cubeA_pos"])


def test_help_and_docstrings():
    for obj in (envs.TwoBlock, envs.TwoBlock.reset, envs.TwoBlock.step, envs.TwoBlockVectorEnv,
                envs.TwoBlockVectorEnv.step, envs.two_block_config, envs.obs_layout,
                envs.autoreset_seeds, legible._native.TwoBlockEnv, legible._native.TwoBlockVecEnv,
                legible._native.TwoBlockEnv.step, legible._native.TwoBlockVecEnv.step,
                envs.ButtonPress, envs.ButtonPress.step, legible._native.ButtonPressEnv,
                envs.button_press_config, envs.ButtonScene, envs.ButtonScene.play,
                envs.ButtonScene.task_path_to_joints, legible._native.ButtonScene,
                legible.pibb.PiBB, legible.pibb.PiBB.tell, legible.pibb.PiBB.minimize,
                legible._native.PiBB, legible._native.PiBB.tell, legible._native.PiBB.minimize,
                legible.viapoint.ViapointPolicy, legible.viapoint.ViapointPolicy.sample,
                legible.viapoint.jerk_cost, legible.viapoint.min_jerk_line,
                legible.dmp.Dmp, legible.dmp.Dmp.train, legible.dmp.Dmp.integrate,
                legible._native.Dmp, legible._native.Dmp.integrate,
                legible.robomimic.read, legible.robomimic.write, legible._native.read_dataset,
                legible._native.write_dataset):
        assert obj.__doc__ and len(obj.__doc__) > 40, obj


def test_stub_names_match_native():
    """Every public name of the extension module is in the hand-written stub, and back."""
    import ast

    stub = pathlib.Path(legible.__file__).parent / "_native.pyi"
    tree = ast.parse(stub.read_text())
    names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    names |= {t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    public = {n for n in dir(legible._native) if not n.startswith("_") or n == "__version__"}
    assert {n for n in names if not n.startswith("_") or n == "__version__"} == public


def test_run_actions_is_step_by_step_without_python():
    """TwoBlockEnv.run_actions: the bits of step() row by row, stopping at the episode's end;
    a bad row anywhere refuses the whole block."""
    from legible import _native

    rng = np.random.default_rng(4)
    acts = rng.uniform(-1.2, 1.2, (60, 4))
    a, b = _native.TwoBlockEnv(2, '{"horizon": 25}'), _native.TwoBlockEnv(2, '{"horizon": 25}')
    a.reset(9)
    b.reset(9)
    obs, rew, term, trunc, succ = a.run_actions(acts)
    assert obs.shape == (25, 29) and trunc[-1] and not trunc[:-1].any()
    for t in range(25):
        o, r, te, tr, info = b.step(acts[t])
        assert np.array_equal(obs[t].view(np.uint64), o.view(np.uint64)), t
        assert (rew[t], term[t], trunc[t], succ[t]) == (r, te, tr, info["success"])
    bad = acts.copy()
    bad[7, 2] = np.nan
    a.reset(9)
    with pytest.raises(ValueError, match=r"actions\[30\] is not finite"):
        a.run_actions(bad)
    assert a.steps_taken == 0
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        a.run_actions(acts[:, :3])
    empty = a.run_actions(np.zeros((0, 4)))
    assert empty[0].shape == (0, 29)
