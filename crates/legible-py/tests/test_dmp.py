"""legible.dmp against the Rust crate dmp: fixtures/dmp.json (written by
crates/dmp/tests/python_fixtures.rs, LEGIBLE_BLESS=1 regenerates it), bit for bit."""

import json
import pathlib
import pickle

import numpy as np
import pytest

from legible.dmp import Dmp

FIXTURE = json.loads((pathlib.Path(__file__).parent / "fixtures" / "dmp.json").read_text())


def hex_bits(s):
    return np.array([int(s[i : i + 16], 16) for i in range(0, len(s), 16)], dtype=np.uint64)


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64).ravel()


def assert_rollout(r, want):
    for key in ("times", "positions", "velocities", "accelerations"):
        np.testing.assert_array_equal(bits(r[key]), hex_bits(want[key]), err_msg=key)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_integrate_matches_fixture(integrator):
    c = FIXTURE["set_weights"]
    d = Dmp(c["start"], c["goal"], c["tau"], config=c["config"])
    d.weights = c["weights"]
    r = d.integrate(0.01, 151, integrator)
    assert r["positions"].shape == (151, 3)
    assert_rollout(r, c[integrator])
    np.testing.assert_array_equal(bits(d.forcing(0.5)), hex_bits(c["forcing_at_0.5"]))
    assert d.to_json() == c["json"]


def test_train_matches_fixture():
    c = FIXTURE["trained"]
    d = Dmp.train(c["times"], c["positions"], c["regularisation"])
    np.testing.assert_array_equal(bits(d.weights), hex_bits(c["weights"]))
    np.testing.assert_array_equal(bits(d.start), hex_bits(c["start"]))
    np.testing.assert_array_equal(bits(d.goal), hex_bits(c["goal"]))
    assert bits(d.tau) == hex_bits(c["tau"])
    assert_rollout(d.integrate(0.01, 151), c["rk4"])


def test_json_and_pickle_round_trip():
    c = FIXTURE["set_weights"]
    d = Dmp.from_json(c["json"])
    for e in (d, pickle.loads(pickle.dumps(d))):
        assert_rollout(e.integrate(0.01, 151, "euler"), c["euler"])
    assert (d.n_dims, d.n_basis, d.n_weights) == (3, 5, 15)


def test_setters_and_errors():
    d = Dmp([0.0, 0.0], [1.0, 1.0], 1.0)
    assert d.n_weights == 6 and not d.weights.any()
    d.goal = [2.0, 0.5]
    d.tau = 2.0
    assert list(d.goal) == [2.0, 0.5] and d.tau == 2.0
    r = d.integrate_duration(2.0, 0.01)
    assert r["times"].shape == (201,)
    np.testing.assert_allclose(r["positions"][-1], [2.0, 0.5], atol=0.05)
    with pytest.raises(ValueError, match="weights"):
        d.weights = np.zeros(5)
    assert not d.weights.any()  # unchanged
    with pytest.raises(ValueError, match="tau"):
        d.tau = -1.0
    with pytest.raises(ValueError, match="invalid `integrator` = \"midpoint\""):
        d.integrate(0.01, 10, "midpoint")
    with pytest.raises(ValueError, match="`n_samples` must be a non-negative integer"):
        d.integrate(0.01, -1)
    with pytest.raises(ValueError, match="dt"):
        d.integrate(0.0, 10)
    with pytest.raises(ValueError):
        Dmp([0.0, 0.0], [1.0], 1.0)
    with pytest.raises(ValueError, match="unknown field `n_basiss`"):
        Dmp([0.0], [1.0], 1.0, config={"n_basiss": 3})
    with pytest.raises(ValueError):
        Dmp([0.0], [float("nan")], 1.0)
    with pytest.raises(ValueError):
        Dmp.train([0.0, 0.0, 0.1], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="`positions` must have shape \\(n, D\\)"):
        Dmp.train([0.0, 0.1], np.zeros(2))
    with pytest.raises(ValueError, match="invalid Dmp"):
        Dmp.from_json("{\"tau\": 1}")
