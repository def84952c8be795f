"""legible.viapoint against the Rust crate viapoint: fixtures/viapoint.json (written by
crates/viapoint/tests/python_fixtures.rs, LEGIBLE_BLESS=1 regenerates it), bit for bit."""

import json
import pathlib

import numpy as np
import pytest

from legible import viapoint

FIXTURE = json.loads((pathlib.Path(__file__).parent / "fixtures" / "viapoint.json").read_text())


def hex_bits(s):
    return np.array([int(s[i : i + 16], 16) for i in range(0, len(s), 16)], dtype=np.uint64)


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64).ravel()


@pytest.mark.parametrize("case", FIXTURE["policies"], ids=["default-up", "y-up"])
def test_policy_matches_fixture(case):
    p = viapoint.ViapointPolicy(case["start"], case["goal"], case["duration"], case["up"])
    for t in case["thetas"]:
        theta = t["theta"]
        np.testing.assert_array_equal(bits(p.viapoint(theta)), hex_bits(t["viapoint"]))
        tr = p.sample(theta, 0.02)
        for key in ("times", "positions", "velocities", "accelerations", "jerks"):
            np.testing.assert_array_equal(bits(tr[key]), hex_bits(t[key]), err_msg=key)
        assert p.n_samples(0.02) == len(tr["times"])
        s = p.state_at(theta, 0.37)
        got = np.concatenate([s[k] for k in ("position", "velocity", "acceleration", "jerk")])
        np.testing.assert_array_equal(bits(got), hex_bits(t["state_at_0.37"]))
        costs = [viapoint.jerk_cost(tr["positions"], 0.02, norm=n)
                 for n in ("abs", "squared", "euclidean")]
        np.testing.assert_array_equal(bits(costs), hex_bits(t["jerk_costs_abs_squared_euclidean"]))


def test_min_jerk_line_matches_fixture():
    c = FIXTURE["min_jerk_line"]
    t, p = viapoint.min_jerk_line(c["a"], c["b"], c["n"], c["dt"])
    np.testing.assert_array_equal(bits(t), hex_bits(c["times"]))
    np.testing.assert_array_equal(bits(p), hex_bits(c["positions"]))
    assert viapoint.N_PARAMS == 2


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: viapoint.ViapointPolicy([0, 0, 0], [0, 0, 0], 1.0), "degenerate viapoint geometry"),
        (lambda: viapoint.ViapointPolicy([0, 0, 0], [0, 0, 1], 1.0), "degenerate viapoint geometry"),
        (lambda: viapoint.ViapointPolicy([0, 0, 0], [1, 0, 0], -1.0), "duration"),
        (lambda: viapoint.ViapointPolicy([0, 0], [1, 0, 0], 1.0), "`start` must have shape (3,)"),
        (lambda: viapoint.ViapointPolicy([0, 0, 0], [1, 0, 0], 1.0).sample([0.1], 0.01), "theta"),
        (lambda: viapoint.ViapointPolicy([0, 0, 0], [1, 0, 0], 1.0).sample([0.1, np.nan], 0.01),
         "not finite"),
        (lambda: viapoint.jerk_cost(np.zeros((50, 3)), 0.03), "delta_t"),
        (lambda: viapoint.jerk_cost(np.zeros((5, 3)), 0.02), "samples"),
        (lambda: viapoint.jerk_cost(np.zeros((50, 3)), 0.02, norm="max"), "invalid `norm` = \"max\""),
        (lambda: viapoint.jerk_cost(np.zeros(50), 0.02), "`positions` must have shape (n, D)"),
        (lambda: viapoint.min_jerk_line([0, 0, 0], [1, 0, 0], -3, 0.1), "`n` must be a non-negative"),
        (lambda: viapoint.min_jerk_line([0, 0, 0], [1, 0, 0], 10**12, 0.1), "at most 5e7"),
        (lambda: viapoint.min_jerk_line([0, 0, 0], [1, 0, 0], 10, 0.0), "invalid `dt` = 0"),
        (lambda: viapoint.min_jerk_line([0, 0, np.inf], [1, 0, 0], 10, 0.1), "finite coordinates"),
    ],
)
def test_bad_arguments(call, match):
    with pytest.raises(ValueError) as e:
        call()
    assert match in str(e.value), str(e.value)
