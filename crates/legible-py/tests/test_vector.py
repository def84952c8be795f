"""legible.envs.TwoBlockVectorEnv: N single environments bit for bit (NEXT_STEP autoreset
included), the same bits on 1 and 2 threads, Gymnasium's vector API, and the GIL released while
Rust steps."""

import gc
import os
import select
import sys
import threading
import time
import traceback
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from legible import envs


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def test_vector_matches_single_envs():
    """16 envs with seeds s + i against 16 single envs, autoresets (horizon 12) included."""
    n, horizon, s = 16, 12, 40
    vec = envs.TwoBlockVectorEnv(n, num_threads=2, horizon=horizon, flat=True)
    singles = [envs.TwoBlock(horizon=horizon, flat=True) for _ in range(n)]
    obs, info = vec.reset(seed=s)
    np.testing.assert_array_equal(info["seed"], np.arange(s, s + n, dtype=np.uint64))
    streams = [iter(envs.autoreset_seeds(s + i, 10)) for i in range(n)]
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=s + i)
        np.testing.assert_array_equal(bits(obs[i]), bits(o))
    rng = np.random.default_rng(1)
    done = [False] * n
    autoresets = 0
    for t in range(40):
        actions = rng.uniform(-1.2, 1.2, (n, 4))
        obs, rew, term, trunc, infos = vec.step(actions)
        assert obs.shape == (n, 29) and rew.dtype == np.float64 and term.dtype == bool
        for i, e in enumerate(singles):
            if done[i]:
                o, _ = e.reset(seed=next(streams[i]))
                autoresets += 1
                np.testing.assert_array_equal(bits(obs[i]), bits(o), err_msg=f"reset {i} {t}")
                assert rew[i] == 0.0 and not term[i] and not trunc[i] and not infos["success"][i]
                done[i] = False
                continue
            o, r, te, tr, info = e.step(actions[i])
            np.testing.assert_array_equal(bits(obs[i]), bits(o), err_msg=f"env {i} step {t}")
            assert (bits(rew[i]), term[i], trunc[i]) == (bits(r), te, tr)
            assert infos["success"][i] == info["success"]
            done[i] = te or tr
    assert autoresets >= 2 * n


def test_threads_same_bits():
    """The same bits on one thread, on two whose worker spins between steps (the default), and
    on three whose workers sleep at once (``spin_us=0``)."""
    runs = []
    for threads, spin in ((1, None), (2, None), (3, 0)):
        vec = envs.TwoBlockVectorEnv(7, num_threads=threads, spin_us=spin, horizon=9, flat=True)
        assert vec.num_threads == threads
        assert vec.spin_us == (200 if spin is None else spin)
        rng = np.random.default_rng(3)
        out = [vec.reset(seed=[5, 1, 4, 1, 5, 9, 2])[0]]
        for _ in range(25):
            o, r, te, tr, _ = vec.step(rng.uniform(-1, 1, (7, 4)))
            out += [o, r, te.astype(float), tr.astype(float)]
        runs.append(np.concatenate([bits(x).ravel() for x in out]))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


@pytest.mark.skipif(not hasattr(os, "fork"), reason="os.fork is POSIX only")
def test_forked_child_steps_and_drops_the_vector_env():
    """A vector env on two threads inherited by a forked child (``multiprocessing``'s default start
    method on Linux before Python 3.14): the child has none of the pool's workers, so its steps run
    on its one thread and give the parent's bits, and deleting the env there raises nothing (before
    the pool knew it could be inherited, its drop panicked in Rust there, which PyO3 reports as an
    unraisable exception)."""
    vec = envs.TwoBlockVectorEnv(6, num_threads=2, horizon=9, flat=True)
    vec.reset(seed=11)
    actions = np.random.default_rng(5).uniform(-1, 1, (20, 6, 4))
    vec.step(actions[0])
    r, w = os.pipe()
    with warnings.catch_warnings():
        # Python 3.12+ warns that forking a process with threads may deadlock the child: the
        # case this test is about.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.close(r)
            # A panic in the env's destructor reaches Python only as an "unraisable" exception
            # (PyO3 reports it there and carries on), so the child records those and fails.
            unraisable = []
            sys.unraisablehook = unraisable.append
            out = [vec.step(a)[0] for a in actions[1:]]
            del vec
            gc.collect()
            if unraisable:
                print(f"the child's destructors raised: {[u.exc_value for u in unraisable]}",
                      file=sys.stderr)
            else:
                os.write(w, np.concatenate([bits(o).ravel() for o in out]).tobytes())
                code = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(code)
    os.close(w)
    want = np.concatenate([bits(vec.step(a)[0]).ravel() for a in actions[1:]]).tobytes()
    got = b""
    status = None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        ready, _, _ = select.select([r], [], [], 0.05)
        if ready:
            chunk = os.read(r, 1 << 16)
            got += chunk
        done, st = os.waitpid(pid, os.WNOHANG)
        if done == pid:
            status = st
            break
    else:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
    while True:
        chunk = os.read(r, 1 << 16)
        if not chunk:
            break
        got += chunk
    os.close(r)
    assert status is not None, "the forked child hung (killed after 60 s)"
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, f"child status {status:#x}"
    assert got == want


def test_default_threads_at_most_num_envs():
    assert envs.TwoBlockVectorEnv(1).num_threads == 1
    assert 1 <= envs.TwoBlockVectorEnv(64).num_threads <= 64


def test_vector_spaces_and_dict_obs():
    vec = envs.TwoBlockVectorEnv(4, n_cubes=3)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.single_observation_space == envs.TwoBlock(n_cubes=3).observation_space
    assert vec.observation_space == gymnasium.vector.utils.batch_space(vec.single_observation_space, 4)
    assert vec.action_space.shape == (4, 4)
    obs, _ = vec.reset(seed=0)
    assert obs["cubeC_quat"].shape == (4, 4)
    assert vec.observation_space.contains(obs)
    obs, *_ = vec.step(vec.action_space.sample())
    assert vec.observation_space.contains(obs)
    assert vec.cube_start_positions.shape == (4, 3, 3)
    vec.close()
    vec.close()


def test_make_vec_entry_point():
    vec = gymnasium.make_vec("legible/TwoBlock-v0", num_envs=16, vectorization_mode="vector_entry_point",
                             n_cubes=3, num_threads=1)
    assert isinstance(vec.unwrapped, envs.TwoBlockVectorEnv)
    assert vec.num_envs == 16 and vec.unwrapped.n_cubes == 3
    obs, _ = vec.reset(seed=1)
    obs, rew, term, trunc, infos = vec.step(np.zeros((16, 4)))
    assert rew.shape == (16,)
    # the default mode for an id with a vector entry point
    assert isinstance(gymnasium.make_vec("legible/TwoBlock-v0", num_envs=2).unwrapped,
                      envs.TwoBlockVectorEnv)


def test_unseeded_reset_repeats():
    a, b = envs.TwoBlockVectorEnv(3, flat=True), envs.TwoBlockVectorEnv(3, flat=True)
    oa, ia = a.reset()
    ob, ib = b.reset()
    np.testing.assert_array_equal(ia["seed"], ib["seed"])
    np.testing.assert_array_equal(bits(oa), bits(ob))


def test_vector_step_releases_gil():
    """While one thread is inside a vector step (512 envs, a few ms each), another runs Python.
    Rust records when each step's GIL-free part began and ended (``last_step_window``, the
    ``time.time()`` clock); a main-thread time stamp strictly inside such a window could only
    have been taken with the GIL released. 20 steps, so a busy machine that does not schedule the
    main thread within one step does not fail the test."""
    vec = envs.TwoBlockVectorEnv(512, num_threads=1, flat=True)
    vec.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (512, 4))
    vec.step(actions)  # warm up
    windows = []

    def worker():
        for _ in range(20):
            vec.step(actions)
            windows.append(vec.native.last_step_window)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        stamps = []
        th = threading.Thread(target=worker)
        th.start()
        while th.is_alive():
            stamps.append(time.time())
        th.join()
    finally:
        sys.setswitchinterval(old)
    stamps = np.array(stamps)
    inside = sum(int(((stamps > a) & (stamps < b)).sum()) for a, b in windows)
    total = sum(b - a for a, b in windows)
    assert len(windows) == 20 and total > 10e-3, total
    # with the GIL held for every whole call, no main-thread stamp could fall inside one
    assert inside > 0, (inside, total)


def test_same_step_matches_single_envs():
    """SAME_STEP: the ending step returns the reset observation with the step's reward and
    flags, and the episode's last observation in infos["final_obs"]; 6 envs against 6 singles."""
    n, horizon, s = 6, 10, 70
    vec = envs.TwoBlockVectorEnv(
        n, num_threads=2, horizon=horizon, flat=True, autoreset_mode=AutoresetMode.SAME_STEP
    )
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert envs.TwoBlockVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    singles = [envs.TwoBlock(horizon=horizon, flat=True) for _ in range(n)]
    obs, _ = vec.reset(seed=s)
    streams = [iter(envs.autoreset_seeds(s + i, 10)) for i in range(n)]
    for i, e in enumerate(singles):
        e.reset(seed=s + i)
    rng = np.random.default_rng(2)
    ended_steps = 0
    for t in range(35):
        actions = rng.uniform(-1.2, 1.2, (n, 4))
        obs, rew, term, trunc, infos = vec.step(actions)
        ended = term | trunc
        assert ("final_obs" in infos) == bool(ended.any())
        for i, e in enumerate(singles):
            o, r, te, tr, info = e.step(actions[i])
            assert (bits(rew[i]), term[i], trunc[i]) == (bits(r), te, tr), f"env {i} step {t}"
            assert infos["success"][i] == info["success"]
            if te or tr:
                ended_steps += 1
                assert infos["_final_obs"][i] and infos["_final_info"][i]
                np.testing.assert_array_equal(bits(infos["final_obs"][i]), bits(o))
                assert infos["final_info"]["success"][i] == info["success"]
                o, _ = e.reset(seed=next(streams[i]))
            elif "final_obs" in infos:
                assert infos["final_obs"][i] is None and not infos["_final_obs"][i]
            np.testing.assert_array_equal(bits(obs[i]), bits(o), err_msg=f"env {i} step {t}")
    assert ended_steps >= 2 * n


def test_same_step_final_obs_is_a_dict_per_env():
    vec = envs.TwoBlockVectorEnv(3, horizon=4, autoreset_mode="SameStep")
    vec.reset(seed=0)
    for _ in range(3):
        _, _, _, trunc, infos = vec.step(np.zeros((3, 4)))
        assert not trunc.any() and "final_obs" not in infos
    obs, _, _, trunc, infos = vec.step(np.zeros((3, 4)))
    assert trunc.all() and infos["_final_obs"].all()
    final = infos["final_obs"][1]
    assert set(final) == set(obs) and final["robot0_eef_pos"].shape == (3,)
    assert vec.single_observation_space.contains(final)
    # The reset observation is back at the start; the final one is not.
    assert not np.array_equal(final["robot0_eef_pos"], obs["robot0_eef_pos"][1])


def test_disabled_needs_a_masked_reset():
    """DISABLED: an ended env is not stepped until the caller resets it with reset_mask; the
    masked reset gives the single env's bits and leaves the other rows as they were."""
    n, horizon = 4, 5
    vec = envs.TwoBlockVectorEnv(n, horizon=horizon, flat=True, autoreset_mode="Disabled")
    assert vec.native.autoreset == "disabled"
    obs, _ = vec.reset(seed=10)
    zeros = np.zeros((n, 4))
    for _ in range(horizon):
        obs, _, _, trunc, _ = vec.step(zeros)
    assert trunc.all()
    with pytest.raises(ValueError, match="environment 0's episode has ended"):
        vec.step(zeros)
    mask = np.array([False, True, False, True])
    before = obs.copy()
    obs2, info = vec.reset(seed=[7, 8, 9, 10], options={"reset_mask": mask})
    np.testing.assert_array_equal(info["_seed"], mask)
    np.testing.assert_array_equal(bits(obs2[~mask]), bits(before[~mask]))
    for i in (1, 3):
        o, _ = envs.TwoBlock(horizon=horizon, flat=True).reset(seed=7 + i)
        np.testing.assert_array_equal(bits(obs2[i]), bits(o))
    with pytest.raises(ValueError, match="environment 0's episode has ended"):
        vec.step(zeros)
    vec.reset(options={"reset_mask": ~mask})
    obs3, _, term, trunc, _ = vec.step(zeros)
    assert not (term | trunc).any()


def test_bad_modes_and_masks_are_value_errors():
    with pytest.raises(ValueError, match="autoreset_mode"):
        envs.TwoBlockVectorEnv(2, autoreset_mode="sometimes")
    from legible import _native

    with pytest.raises(ValueError, match="autoreset"):
        _native.TwoBlockVecEnv(2, None, 2, 1, "NEXT_STEP")
    vec = envs.TwoBlockVectorEnv(2)
    vec.reset(seed=0)
    for bad, what in [
        ([True, False], "numpy bool array"),
        (np.array([1, 0]), "numpy bool array"),
        (np.array([True, False, True]), "shape"),
        (np.array([False, False]), "at least one True"),
    ]:
        with pytest.raises(ValueError, match=what):
            vec.reset(options={"reset_mask": bad})
