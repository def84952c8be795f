"""legible.robomimic.make_demos: the scripted demos the workspace writes, replayed step for step
in legible.envs.TwoBlock from the file's own env_kwargs and reset seeds (bit-identical
observations, every demo a success), the same bytes for the same arguments, progress, and bad
arguments as ValueErrors."""

import numpy as np
import pytest

from legible import envs, robomimic


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def test_demos_replay_in_the_gymnasium_env(tmp_path):
    path = tmp_path / "demos.hdf5"
    calls = []
    report = robomimic.make_demos(path, n=4, seed=3, progress=lambda k, n: calls.append((k, n)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert report["demos"] == 4 and report["attempts"] >= 4
    assert report["attempts"] == 4 + len(report["failures"])
    ds = robomimic.read(path)
    assert [d["name"] for d in ds["demos"]] == ["demo_0", "demo_1", "demo_2", "demo_3"]
    assert report["samples"] == sum(len(d["actions"]) for d in ds["demos"])
    assert sorted(sum(ds["masks"].values(), [])) == sorted(d["name"] for d in ds["demos"])
    args = ds["env_args"]
    assert args["env_name"] == "TwoBlockPick" and "demonstrator" in args
    env = envs.TwoBlock(config=args["env_kwargs"])
    for demo in ds["demos"]:
        obs, _ = env.reset(seed=demo["reset_seed"])
        assert demo["target"] in (0, 1) and demo["mode"]
        for t, a in enumerate(demo["actions"]):
            for k, v in obs.items():
                np.testing.assert_array_equal(
                    bits(v), bits(demo["obs"][k][t]), err_msg=f"{demo['name']} t {t} {k}"
                )
            obs, r, term, trunc, info = env.step(a)
        assert info["success"] and info["lifted"] == demo["target"], demo["name"]


def test_same_arguments_same_bytes(tmp_path):
    a, b, c = (tmp_path / f"{x}.hdf5" for x in "abc")
    robomimic.make_demos(a, n=2, seed=11)
    robomimic.make_demos(b, n=2, seed=11)
    robomimic.make_demos(c, n=2, seed=12)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_three_cubes_and_a_demonstrator_overlay(tmp_path):
    path = tmp_path / "three.hdf5"
    robomimic.make_demos(path, n=3, seed=0, n_cubes=3, demonstrator={"mode_weights": [1, 0, 0, 0]})
    ds = robomimic.read(path, n_cubes=3)
    assert sorted(d["target"] for d in ds["demos"]) == [0, 1, 2]
    assert {d["mode"] for d in ds["demos"]} == {"legible"}
    assert ds["env_args"]["demonstrator"]["mode_weights"] == [1.0, 0.0, 0.0, 0.0]


def test_bad_arguments(tmp_path):
    p = tmp_path / "x.hdf5"
    for n in (0, 100_001):
        with pytest.raises(ValueError, match="`n`"):
            robomimic.make_demos(p, n=n)
    with pytest.raises(ValueError, match="bogus"):
        robomimic.make_demos(p, n=1, demonstrator={"bogus": 1})
    with pytest.raises(ValueError, match="n_cubes"):
        robomimic.make_demos(p, n=1, n_cubes=9)
    with pytest.raises(ValueError, match="seed"):
        robomimic.make_demos(p, n=1, seed=-1)

    def boom(k, n):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        robomimic.make_demos(p, n=2, progress=boom)
    with pytest.raises(OSError):
        robomimic.make_demos(tmp_path / "no" / "such" / "dir" / "x.hdf5", n=1)
    assert not p.exists()
