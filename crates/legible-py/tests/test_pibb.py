"""legible.pibb against the Rust crate pibb: fixtures/pibb.json (written by
crates/pibb/tests/python_fixtures.rs, LEGIBLE_BLESS=1 regenerates it) holds the samples, costs,
weights, means and covariances of 5 ask/tell updates and a 3-update minimize on a quadratic cost,
compared here bit for bit; the JSON state, pickling and files resume bit for bit."""

import json
import pathlib
import pickle

import numpy as np
import pytest

import legible
from legible.pibb import PiBB

CASES = json.loads((pathlib.Path(__file__).parent / "fixtures" / "pibb.json").read_text())["cases"]


def hex_bits(s):
    return np.array([int(s[i : i + 16], 16) for i in range(0, len(s), 16)], dtype=np.uint64)


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64).ravel()


def cost(x):
    """The fixture's cost, the same IEEE operations in the same order as the Rust one."""
    a = x[0] - 1.0
    b = x[1] + 0.5
    return float(a * a + 2.0 * (b * b) + 0.5 * (x[2] * x[2]))


def make(case):
    return PiBB(case["theta0"], case["covariance"], config=case["config"])


@pytest.mark.parametrize("case", CASES, ids=lambda c: c["name"])
def test_ask_tell_matches_fixture(case):
    opt = make(case)
    for u, want in enumerate(case["updates"]):
        samples = opt.ask()
        np.testing.assert_array_equal(bits(samples), hex_bits(want["samples"]), err_msg=f"update {u}")
        costs = [cost(s) for s in samples]
        np.testing.assert_array_equal(bits(costs), hex_bits(want["costs"]))
        r = opt.tell(costs)
        np.testing.assert_array_equal(bits(r["weights"]), hex_bits(want["weights"]))
        np.testing.assert_array_equal(bits(r["new_mean"]), hex_bits(want["new_mean"]))
        np.testing.assert_array_equal(bits(r["new_covariance"]), hex_bits(want["new_covariance"]))
        np.testing.assert_array_equal(bits(opt.mean), hex_bits(want["new_mean"]))
        np.testing.assert_array_equal(bits(opt.covariance), hex_bits(want["new_covariance"]))
    assert opt.n_updates == 5 and len(opt.history()) == 5 and opt.dim == 3


@pytest.mark.parametrize("case", CASES, ids=lambda c: c["name"])
def test_minimize_python_cost_matches_fixture(case):
    opt = make(case)
    r = opt.minimize(cost, 3)
    want = case["minimize"]
    for key in ("mean_costs", "final_mean", "best_theta", "best_cost"):
        np.testing.assert_array_equal(bits(r[key]), hex_bits(want[key]), err_msg=key)
    assert r["n_evaluations"] == want["n_evaluations"] and r["updates"] == (0, 3)


def test_ask_twice_same_pending_and_tell_without_ask():
    opt = PiBB([0.0, 0.0], seed=1)
    assert opt.pending_samples is None
    with pytest.raises(ValueError, match="tell called without pending samples: call ask first"):
        opt.tell(np.zeros(8))
    a = opt.ask()
    np.testing.assert_array_equal(a, opt.ask())
    np.testing.assert_array_equal(a, opt.pending_samples)


def test_tell_errors_leave_the_optimiser_unchanged():
    opt = PiBB([0.0, 1.0, 2.0], n_samples=4, seed=2)
    samples = opt.ask()
    state = opt.to_json()
    with pytest.raises(ValueError, match="tell: expected 4 costs \\(one per sample from ask\\), found 3"):
        opt.tell([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="cost of sample 2 is NaN, which is not finite"):
        opt.tell([1.0, 2.0, float("nan"), 4.0])
    assert opt.to_json() == state
    np.testing.assert_array_equal(opt.pending_samples, samples)


def test_state_json_round_trip_continues_bit_identically(tmp_path):
    a = PiBB([0.5, -0.5], n_samples=5, seed=9)
    for _ in range(2):
        s = a.ask()
        a.tell([cost([x[0], x[1], 0.0]) for x in s])
    a.ask()  # pending samples travel with the state
    b = PiBB.from_json(a.to_json())
    c = pickle.loads(pickle.dumps(a))
    a.save_json(tmp_path / "state.json")
    d = PiBB.load_json(tmp_path / "state.json")
    for _ in range(3):
        outs = []
        for opt in (a, b, c, d):
            s = opt.ask()
            opt.tell([cost([x[0], x[1], 0.0]) for x in s])
            outs.append(np.concatenate([bits(s), bits(opt.mean), bits(opt.covariance)]))
        for o in outs[1:]:
            np.testing.assert_array_equal(outs[0], o)
    assert a.to_json() == b.to_json() == c.to_json() == d.to_json()


def test_minimize_python_cost_exception_propagates():
    calls = []

    def bad(x):
        calls.append(1)
        if len(calls) == 12:
            raise KeyError("from the cost")
        return cost([x[0], x[1], 0.0])

    opt = PiBB([0.0, 0.0], seed=4)
    with pytest.raises(KeyError, match="from the cost"):
        opt.minimize(bad, 5)
    assert len(calls) == 12  # the run stopped at the exception
    assert opt.n_updates == 1  # the first update (9 calls) completed; the second's samples pend
    assert opt.pending_samples is not None
    with pytest.raises(ValueError, match="cost of the mean at update 0 is inf"):
        PiBB([0.0, 0.0]).minimize(lambda x: float("inf"), 2)
    with pytest.raises(TypeError):
        PiBB([0.0, 0.0]).minimize(lambda x: "cheap", 1)
    with pytest.raises(ValueError, match="`n_updates` must be a non-negative integer, got -1"):
        PiBB([0.0, 0.0]).minimize(cost, -1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_samples": 1}, "invalid PI^BB config: field `n_samples` = 1"),
        ({"sigma0": -1.0}, "field `sigma0` = -1"),
        ({"lam": float("nan")}, "invalid `lambda` = nan"),
        ({"decay": "fast"}, "invalid `decay` = 'fast'"),
        ({"decay": ("reward_weighted", 0.0, 1.0)}, "field `decay.floor` = 0"),
        ({"config": {"n_sample": 3}}, "unknown field `n_sample`"),
        ({"covariance": np.eye(2)}, "`covariance` must have shape (D, D), got [2, 2]"),
        ({"covariance": -np.eye(3)}, "not positive definite"),
    ],
)
def test_bad_arguments(kwargs, match):
    theta = kwargs.pop("theta0", [0.0, 0.0, 0.0])
    with pytest.raises(ValueError) as e:
        PiBB(theta, **kwargs)
    assert match in str(e.value), str(e.value)
    assert isinstance(e.value, legible.LegibleError)


def test_bad_theta_and_files(tmp_path):
    with pytest.raises(ValueError, match="theta0\\[1\\] = NaN is not finite"):
        PiBB([0.0, float("nan")])
    with pytest.raises(ValueError, match="`theta0` must have shape \\(n,\\)"):
        PiBB(np.zeros((2, 2)))
    with pytest.raises(FileNotFoundError, match="I/O error on"):
        PiBB.load_json(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{\"config\": 3}")
    with pytest.raises(ValueError, match="JSON error in"):
        PiBB.load_json(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="invalid PI\\^BB state"):
        PiBB.from_json("{}")


def test_state_of_the_wrong_shape_is_refused_once_named():
    """pibb's own check (a history record with too few weights) arrives as one message, and a
    covariance claiming 2^32 x 2^32 is refused as it is read (nalgebra's own reader would
    overflow the shape's product)."""
    o = PiBB([0.0, 1.0, 2.0], n_samples=3, seed=1)
    for _ in range(2):
        s = o.ask()
        o.tell([float(x.sum()) for x in s])
    v = json.loads(o.to_json())
    v["history"][0]["weights"] = [1.0]
    with pytest.raises(ValueError) as e:
        PiBB.from_json(json.dumps(v))
    msg = str(e.value)
    assert msg.startswith("invalid PI^BB state: history[0]: 3 samples, 3 costs, 1 weights"), msg
    assert msg.count("invalid PI^BB state") == 1
    v = json.loads(o.to_json())
    v["history"][1]["covariance"] = [[], 1 << 32, 1 << 32]
    with pytest.raises(ValueError) as e:
        PiBB.from_json(json.dumps(v))
    assert "a 4294967296 × 4294967296 matrix has more entries than usize can count" in str(e.value)
