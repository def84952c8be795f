"""legible.robomimic: write -> read round trips bit for bit, h5py reads our files and we read
h5py's (gzip-compressed) ones, and bad data or files raise the documented exceptions."""

import numpy as np
import pytest

import legible
from legible import envs, robomimic


def h5py_module():
    """h5py, which the pinned test requirements install: its absence fails, it does not skip."""
    try:
        import h5py
    except ImportError as e:
        pytest.fail(f"h5py is missing ({e}): pip install -r crates/legible-py/requirements-test.txt")
    return h5py


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def rollout_demo(name, seed, n_cubes=2, steps=12, next_obs=True):
    """A demo recorded from legible.envs.TwoBlock with seeded random actions."""
    env = envs.TwoBlock(n_cubes=n_cubes)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows, nxt, acts, rews, dones = [], [], [], [], []
    for t in range(steps):
        a = rng.uniform(-1, 1, 4)
        o2, r, term, trunc, _ = env.step(a)
        rows.append(obs)
        nxt.append(o2)
        acts.append(a)
        rews.append(r)
        dones.append(bool(term or trunc or t == steps - 1))
        obs = o2
    stack = lambda os_: {k: np.stack([o[k] for o in os_]) for k in os_[0]}  # noqa: E731
    return {
        "name": name, "obs": stack(rows), "next_obs": stack(nxt) if next_obs else None,
        "actions": np.stack(acts), "rewards": np.array(rews), "dones": np.array(dones),
        "target": seed % n_cubes, "reset_seed": seed, "mode": "random",
    }


def assert_demo_equal(a, b):
    assert a["name"] == b["name"]
    assert (a["target"], a["reset_seed"], a["mode"]) == (b["target"], b["reset_seed"], b["mode"])
    assert set(a["obs"]) == set(b["obs"])
    for k in a["obs"]:
        np.testing.assert_array_equal(bits(a["obs"][k]), bits(b["obs"][k]), err_msg=k)
    if a["next_obs"] is None:
        assert b["next_obs"] is None
    else:
        for k in a["next_obs"]:
            np.testing.assert_array_equal(bits(a["next_obs"][k]), bits(b["next_obs"][k]))
    np.testing.assert_array_equal(bits(a["actions"]), bits(b["actions"]))
    np.testing.assert_array_equal(bits(a["rewards"]), bits(b["rewards"]))
    np.testing.assert_array_equal(a["dones"], b["dones"])


def test_write_read_round_trip(tmp_path):
    demos = [rollout_demo(f"demo_{i}", i) for i in (0, 1, 10, 2)]
    env_args = {"env_name": "legible/TwoBlock-v0", "env_kwargs": {"n_cubes": 2}, "type": 1}
    masks = {"train": ["demo_0", "demo_1", "demo_10"], "valid": ["demo_2"]}
    path = tmp_path / "demos.hdf5"
    robomimic.write(path, demos, env_args, masks)
    back = robomimic.read(path)
    assert [d["name"] for d in back["demos"]] == ["demo_0", "demo_1", "demo_2", "demo_10"]
    by_name = {d["name"]: d for d in back["demos"]}
    for d in demos:
        assert_demo_equal(d, by_name[d["name"]])
    assert back["env_args"] == env_args
    assert {k: sorted(v) for k, v in back["masks"].items()} == {k: sorted(v) for k, v in masks.items()}
    # the same data give the same bytes
    again = tmp_path / "again.hdf5"
    robomimic.write(again, demos, env_args, masks)
    assert path.read_bytes() == again.read_bytes()
    assert len(robomimic.read(path, n_cubes=2)["demos"]) == 4


def test_h5py_reads_our_file(tmp_path):
    h5py = h5py_module()
    d = rollout_demo("demo_0", 3, n_cubes=3)
    path = tmp_path / "ours.hdf5"
    robomimic.write(path, [d], {"env_name": "x"}, {"train": ["demo_0"]})
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["data/demo_0/obs/robot0_eef_pos"][()], d["obs"]["robot0_eef_pos"])
        np.testing.assert_array_equal(f["data/demo_0/obs/cubeC_pos"][()], d["obs"]["cubeC_pos"])
        np.testing.assert_array_equal(f["data/demo_0/actions"][()], d["actions"])
        np.testing.assert_array_equal(f["data/demo_0/dones"][()].astype(bool), d["dones"])
        assert [bytes(x) if not isinstance(x, str) else x.encode() for x in f["mask/train"][()]] == [b"demo_0"]
        import json
        assert json.loads(f["data"].attrs["env_args"]) == {"env_name": "x"}


def test_reads_h5py_written_gzip_file(tmp_path):
    h5py = h5py_module()
    d = rollout_demo("demo_0", 5, next_obs=False)
    path = tmp_path / "theirs.hdf5"
    with h5py.File(path, "w") as f:
        g = f.create_group("data")
        g.attrs["env_args"] = '{"env_name": "Lift"}'
        g.attrs["total"] = len(d["actions"])
        dg = g.create_group("demo_0")
        dg.attrs["num_samples"] = len(d["actions"])
        for k, v in d["obs"].items():
            dg.create_dataset(f"obs/{k}", data=v, compression="gzip")
        dg.create_dataset("actions", data=d["actions"], compression="gzip")
        dg.create_dataset("rewards", data=d["rewards"])
        dg.create_dataset("dones", data=d["dones"].astype(np.int64))
    back = robomimic.read(path)["demos"][0]
    d.update(target=None, reset_seed=None, mode=None)
    assert_demo_equal(d, back)


def test_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        robomimic.read(tmp_path / "missing.hdf5")
    junk = tmp_path / "junk.hdf5"
    junk.write_bytes(b"not an hdf5 file at all" * 10)
    with pytest.raises(ValueError) as e:
        robomimic.read(junk)
    assert "junk.hdf5" in str(e.value) and isinstance(e.value, legible.LegibleError)
    d = rollout_demo("demo_0", 0)
    with pytest.raises(ValueError, match="`demos\\[0\\].actions`: missing"):
        robomimic.write(tmp_path / "x.hdf5", [{k: v for k, v in d.items() if k != "actions"}], {})
    bad = dict(d, rewards=d["rewards"][:-1])
    with pytest.raises(ValueError, match="rewards"):
        robomimic.write(tmp_path / "x.hdf5", [bad], {})
    nan = dict(d, actions=np.full_like(d["actions"], np.nan))
    with pytest.raises(ValueError, match="actions"):
        robomimic.write(tmp_path / "x.hdf5", [nan], {})
    with pytest.raises(ValueError, match="names demo \"demo_9\""):
        robomimic.write(tmp_path / "x.hdf5", [d], {}, {"train": ["demo_9"]})
    with pytest.raises(ValueError, match="invalid `env_args`"):
        robomimic.write(tmp_path / "x.hdf5", [d], {"x": float("nan")})
    with pytest.raises(OSError):
        robomimic.write(tmp_path / "no_such_dir" / "x.hdf5", [d], {})
    assert not (tmp_path / "x.hdf5").exists()
    path = tmp_path / "two.hdf5"
    robomimic.write(path, [d], {})
    with pytest.raises(ValueError, match="3"):
        robomimic.read(path, n_cubes=3)
