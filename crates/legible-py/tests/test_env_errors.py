"""Bad arguments to legible.envs raise ValueError (legible.LegibleError) or OSError with the Rust
message, never a PanicException (a BaseException), and leave the environment unchanged."""

import json

import numpy as np
import pytest

import legible
from legible import envs


def raises(exc, match, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises ``exc`` whose message contains ``match``; a
    BaseException that is not an Exception (pyo3's PanicException) fails the test."""
    try:
        fn(*args, **kwargs)
    except exc as e:
        assert match in str(e), str(e)
        return e
    except BaseException as e:  # noqa: BLE001
        if not isinstance(e, Exception):
            pytest.fail(f"{type(e).__name__} (a panic?): {e}")
        raise
    pytest.fail(f"no {exc.__name__} raised")


@pytest.fixture
def env():
    e = envs.TwoBlock()
    e.reset(seed=3)
    return e


@pytest.mark.parametrize(
    "action, match",
    [
        ([0.0, 0.0, 0.0], "action: expected length 4, got 3"),
        ([0.0] * 5, "action: expected length 4, got 5"),
        ([0.0, float("nan"), 0.0, 0.0], "action[1] is not finite (NaN)"),
        ([0.0, 0.0, float("inf"), 0.0], "action[2] is not finite (inf)"),
        (np.zeros((2, 2)), "`action` must have shape (4,), got [2, 2]"),
        (["a", 0, 0, 0], "could not convert string to float"),
    ],
)
def test_bad_action(env, action, match):
    before = env.native.observe()
    steps = env.native.steps_taken
    raises(ValueError, match, env.step, action)
    np.testing.assert_array_equal(env.native.observe(), before)
    assert env.native.steps_taken == steps


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5])
def test_bad_seed(env, seed):
    e = raises(ValueError, "`seed` must be an integer in 0 ..= 2**64 - 1", env.reset, seed=seed)
    assert isinstance(e, legible.LegibleError)
    env.reset(seed=2**64 - 1)  # the largest is fine


@pytest.mark.parametrize("n", [1, 6, 0])
def test_bad_n_cubes(n):
    raises(ValueError, f"`n_cubes`: {n} cubes, the scene holds 2 ..= 5", envs.TwoBlock, n_cubes=n)
    raises(ValueError, "the scene holds 2 ..= 5", envs.TwoBlockVectorEnv, 2, n_cubes=n)
    raises(ValueError, "the scene holds 2 ..= 5", envs.obs_layout, n)


def test_negative_n_cubes():
    raises(ValueError, "`n_cubes` must be a non-negative integer, got -2", envs.TwoBlock, n_cubes=-2)


def test_unknown_config_key():
    raises(ValueError, "invalid TwoBlockConfig: unknown field `horizn`, expected one of",
           envs.TwoBlock, config={"horizn": 3})
    raises(ValueError, "unknown field `rul`", envs.TwoBlock, grasp={"rul": "proximity"})
    raises(ValueError, "invalid TwoBlockConfig", envs.two_block_config, 2,
           json.dumps({"table_contact": {"mode": "sometimes"}}))
    raises(ValueError, "invalid config overlay", envs.two_block_config, 2, "{not json")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"grasp_rule": "sticky"}, "invalid `grasp_rule` = 'sticky'"),
        ({"table_contact": "never"}, "invalid `table_contact` = 'never'"),
        ({"horizon": 0}, "horizon"),
        ({"placement_noise": -0.1}, "placement_noise"),
        ({"joint_noise": float("nan")}, "joint_noise"),
        ({"render_mode": "human"}, "does not render"),
        ({"obs_dtype": np.int32}, "float64 or float32"),
    ],
)
def test_bad_kwargs(kwargs, match):
    raises(ValueError, match, envs.TwoBlock, **kwargs)


def test_missing_urdf_file(tmp_path):
    missing = tmp_path / "nowhere.urdf"
    e = raises(FileNotFoundError, "cannot read URDF file", envs.TwoBlock, robot_urdf=missing)
    assert str(missing) in str(e)
    assert isinstance(e, OSError)


def test_malformed_urdf_is_a_value_error(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    raises(ValueError, "malformed URDF", envs.TwoBlock, robot_urdf=bad)


@pytest.mark.parametrize(
    "actions, match",
    [
        (np.zeros((3, 4)), "`actions` must have shape (num_envs, 4), got [3, 4]"),
        (np.zeros((2, 3)), "`actions` must have shape (num_envs, 4), got [2, 3]"),
        (np.zeros(8), "got [8]"),
        (np.array([[0, 0, 0, 0], [0, 0, np.nan, 0]]), "actions[6] is not finite (NaN)"),
    ],
)
def test_vector_bad_actions(actions, match):
    vec = envs.TwoBlockVectorEnv(2, num_threads=2, flat=True)
    before, _ = vec.reset(seed=0)
    raises(ValueError, match, vec.step, actions)
    # nothing stepped: a good step now gives step 1 of both
    obs, *_ = vec.step(np.zeros((2, 4)))
    single = envs.TwoBlock(flat=True)
    single.reset(seed=1)
    np.testing.assert_array_equal(obs[1], single.step(np.zeros(4))[0])


def test_vector_bad_arguments():
    raises(ValueError, "n_envs", envs.TwoBlockVectorEnv, 0)
    raises(ValueError, "`num_envs` must be a non-negative integer", envs.TwoBlockVectorEnv, -1)
    raises(ValueError, "`num_threads` = 0", envs.TwoBlockVectorEnv, 2, num_threads=0)
    raises(ValueError, "threads = 257: must be in 1..=256", envs.TwoBlockVectorEnv, 2,
           num_threads=257)
    for threads in (1, 2):
        raises(ValueError, "spin = 100.001ms: must be at most 100ms", envs.TwoBlockVectorEnv, 2,
               num_threads=threads, spin_us=100_001)
    raises(ValueError, "`spin_us` must be a non-negative integer, got -1", envs.TwoBlockVectorEnv,
           2, spin_us=-1)
    vec = envs.TwoBlockVectorEnv(2)
    raises(ValueError, "`seeds[1]` must be an integer in 0 ..= 2**64 - 1, got -1", vec.reset, seed=[0, -1])
    raises(ValueError, "expected 2 seeds, got 3", vec.reset, seed=[0, 1, 2])
    raises(ValueError, "`seeds[0]` must be an integer", vec.reset, seed=-5)
    raises(ValueError, "at least one True", vec.reset, seed=0, options={"reset_mask": np.zeros(2, bool)})
