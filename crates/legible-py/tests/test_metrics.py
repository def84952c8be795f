"""legible.metrics against glmm-metrics: the values in fixtures/glmm_metrics.json were computed by
crates/glmm-metrics/tests/python_fixtures.rs (LEGIBLE_BLESS=1 regenerates them) and are compared
here bit for bit (hex of the f64 bits). Bad arguments must raise ValueError with the Rust message."""

import json
import math
import pathlib

import numpy as np
import pytest

import legible
from legible import metrics

FIXTURE = json.loads(
    (pathlib.Path(__file__).parent / "fixtures" / "glmm_metrics.json").read_text()
)


def bits(x):
    """The f64 bits of a float or an array, as uint64."""
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def expected(h):
    """Hex strings (nested lists allowed) -> uint64 array."""
    return np.vectorize(lambda s: int(s, 16), otypes=[np.uint64])(np.asarray(h))


def assert_bits(actual, hexes):
    np.testing.assert_array_equal(bits(actual), expected(hexes))


def test_version():
    assert legible.__version__ == "0.1.0"
    assert issubclass(legible.LegibleError, ValueError)


@pytest.mark.parametrize("case", FIXTURE["eq8"], ids=lambda c: f"n{len(c['path'])}_g{len(c['goals'])}")
def test_eq8_fixture(case):
    path, goals = np.array(case["path"]), np.array(case["goals"])
    for t in case["targets"]:
        assert_bits(metrics.distance_legibility(path, goals, t["target"]), t["distance_legibility"])
        assert_bits(metrics.start_term(path, goals, t["target"]), t["start_term"])
        # lists, Fortran order and numpy integer targets give the same bits
        assert_bits(metrics.distance_legibility(case["path"], case["goals"], np.int64(t["target"])),
                    t["distance_legibility"])
        assert_bits(metrics.distance_legibility(np.asfortranarray(path), goals, t["target"]),
                    t["distance_legibility"])


def test_eq8_non_contiguous_view():
    case = next(c for c in FIXTURE["eq8"] if len(c["path"]) >= 37)
    path, goals = np.array(case["path"]), np.array(case["goals"])
    wide = np.zeros((len(path), 5))
    wide[:, 1:4] = path
    view = wide[:, 1:4]  # not contiguous
    assert not view.flags.c_contiguous
    assert_bits(metrics.distance_legibility(view, goals, 0), case["targets"][0]["distance_legibility"])


def test_normaliser_fixture():
    n = FIXTURE["normaliser"]
    g = metrics.Eq8Normaliser.fit_global(np.array(n["scores"]))
    assert g.mode == "global"
    assert_bits(g.range(0), n["global"]["range"])
    for q in n["global"]["queries"]:
        assert_bits(g.normalise(q["score"], q["target"]), q["normalised"])
    p = metrics.Eq8Normaliser.fit_per_target(n["scores"], np.array(n["targets"]), n["n_targets"])
    assert p.mode == "per_target"
    for t, r in enumerate(n["per_target"]["ranges"]):
        assert_bits(p.range(t), r)
    for q in n["per_target"]["queries"]:
        assert_bits(p.normalise(q["score"], q["target"]), q["normalised"])


@pytest.mark.parametrize("case", FIXTURE["posterior"], ids=lambda c: json.dumps(c["kwargs"], sort_keys=True))
def test_posterior_fixture(case):
    prior = None if case["prior"] is None else np.array(case["prior"])
    obs = metrics.GoalPosterior(np.array(case["goals"]), prior, **case["kwargs"])
    assert_bits(obs.prior, case["normalised_prior"])
    assert_bits(obs.goals, np.vectorize(lambda x: f"{np.float64(x).view(np.uint64):016x}")(case["goals"]))
    times, positions = np.array(case["times"]), np.array(case["positions"])
    probabilities, path_cost = obs.curves(times, positions)
    assert probabilities.shape == (len(times), len(case["goals"]))
    assert_bits(probabilities, case["probabilities"])
    assert_bits(path_cost, case["path_cost"])
    for g, h in enumerate(case["legibility"]):
        assert_bits(obs.legibility(times, positions, g), h)
    post = case["posterior"]
    assert_bits(obs.posterior(post["start"], post["q"]), post["p"])
    for g, h in enumerate(case["optimal_cost"]["costs"]):
        assert_bits(obs.optimal_cost(case["optimal_cost"]["x"], g), h)


def test_completion_fixture():
    for c in FIXTURE["completion"]:
        assert_bits(metrics.trajectory_completion(c["t_robot"], c["t_subject"]), c["completion"])


@pytest.mark.parametrize("mode", ["global", "per_target"])
def test_rollouts_fixture(mode):
    r = FIXTURE["rollouts"]
    want = r["fitted"][mode]
    norm = metrics.Eq8Normaliser.fit_rollouts(r["rollouts"], mode)
    assert norm.mode == mode
    for t, rng in enumerate(want["ranges"]):
        assert_bits(norm.range(t), rng)
    # numpy arrays and a missing "commanded" key (= None) give the same summary
    rollouts = [
        {k: (np.array(v) if k in ("path", "goals") else v) for k, v in x.items() if not (k == "commanded" and v is None)}
        for x in r["rollouts"]
    ]
    for given in (r["rollouts"], rollouts):
        got = metrics.summarise_rollouts(given, norm)
        w = want["summary"]
        assert set(got) == set(w)
        for k in ("n_rollouts", "n_successful", "scored", "n_commanded", "n_commanded_successful", "n_goal_correct"):
            assert got[k] == w[k], k
        for k in ("success_rate", "raw", "legibility", "goal_accuracy", "commanded_success_rate"):
            assert_bits(got[k], w[k])
        assert got["raw"].dtype == np.float64


GOALS = [[0.5, 0.1, 0.8], [0.5, -0.1, 0.8]]
PATH = [[0.3, 0.0, 1.0], [0.4, 0.05, 0.9], [0.5, 0.1, 0.8]]
TIMES = [0.0, 0.5, 1.0]
NAN_PATH = [[0.3, 0.0, 1.0], [0.4, math.nan, 0.9]]


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: metrics.distance_legibility([[0.0, 0.0]], GOALS, 0), "`path` must have shape (n, 3), got [1, 2]"),
        (lambda: metrics.distance_legibility([0.0, 0.0, 1.0], GOALS, 0), "`path` must have shape (n, 3), got [3]"),
        (lambda: metrics.distance_legibility(PATH, [[0.0, 0.0, 0.0, 0.0]], 0), "`goals` must have shape (n, 3)"),
        (lambda: metrics.distance_legibility(NAN_PATH, GOALS, 0), "`path` element 4 is not finite (NaN)"),
        (lambda: metrics.distance_legibility(PATH, [[0.5, math.inf, 0.8]], 0), "`goals` element 1 is not finite (inf)"),
        (lambda: metrics.distance_legibility(np.empty((0, 3)), GOALS, 0), "`path` is empty"),
        (lambda: metrics.distance_legibility(PATH, GOALS, 2), "`target` = 2 is out of range for 2 goals"),
        (lambda: metrics.distance_legibility(PATH, GOALS, -1), "`target` must be a non-negative integer, got -1"),
        (lambda: metrics.distance_legibility(PATH, GOALS, 2**64), "`target` must be a non-negative integer"),
        (lambda: metrics.distance_legibility(PATH, GOALS, 0.5), "`target` must be a non-negative integer, got 0.5"),
        (lambda: metrics.distance_legibility(PATH, None, 0), "`goals` must have shape (n, 3), got []"),
        (lambda: metrics.start_term(NAN_PATH, GOALS, 0), "`path` element 4 is not finite (NaN)"),
        (lambda: metrics.start_term(PATH, GOALS, 5), "`target` = 5 is out of range for 2 goals"),
        (lambda: metrics.Eq8Normaliser.fit_global([]), "`scores` is empty"),
        (lambda: metrics.Eq8Normaliser.fit_global([1.0, 1.0]), "is undefined"),
        (lambda: metrics.Eq8Normaliser.fit_global([[1.0, 2.0]]), "`scores` must have shape (n,)"),
        (lambda: metrics.Eq8Normaliser.fit_global([1.0, math.nan]), "`scores` element 1 is not finite (NaN)"),
        (lambda: metrics.Eq8Normaliser.fit_per_target([1.0, 2.0], [0, -1], 2), "`targets` must be a non-negative integer, got -1"),
        (lambda: metrics.Eq8Normaliser.fit_per_target([1.0, 2.0], [0.0, 1.0], 2), "`targets` must be a non-negative integer"),
        (lambda: metrics.Eq8Normaliser.fit_per_target([1.0, 2.0], [0], 1), "`targets` has length 1, expected 2"),
        (lambda: metrics.Eq8Normaliser.fit_global([0.0, 1.0]).normalise(math.nan, 0), "`score` element 0 is not finite (NaN)"),
        (lambda: metrics.GoalPosterior([]), "`goals` must have shape (n, 3), got [0]"),
        (lambda: metrics.GoalPosterior(np.empty((0, 3))), "empty"),
        (lambda: metrics.GoalPosterior(GOALS, [1.0]), "`prior`"),
        (lambda: metrics.GoalPosterior(GOALS, beta=-1.0), "invalid `beta` = -1: must be finite and >= 0"),
        (lambda: metrics.GoalPosterior(GOALS, duration=0.0), "invalid `optimal_path.duration` = 0"),
        (lambda: metrics.GoalPosterior(GOALS, duration=1.0, speed=1.0), "give at most one of `duration` and `speed`"),
        (lambda: metrics.GoalPosterior(GOALS, weighting="linear"), 'invalid `weighting` = "linear"'),
        (lambda: metrics.GoalPosterior(GOALS, weighting="exponential"), "needs a `rate`"),
        (lambda: metrics.GoalPosterior(GOALS, weighting="uniform", rate=1.0), "only the exponential weighting"),
        (lambda: metrics.GoalPosterior(GOALS, weighting="exponential", rate=-1.0), "invalid `weighting.rate` = -1"),
        (lambda: metrics.GoalPosterior(GOALS).posterior([0.0, 0.0], [0.0, 0.0, 0.0]), "`start` must have shape (3,), got [2]"),
        (lambda: metrics.GoalPosterior(GOALS).posterior([0.0, 0.0, math.nan], [0.0, 0.0, 0.0]), "`start` element 2 is not finite (NaN)"),
        (lambda: metrics.GoalPosterior(GOALS).optimal_cost([0.0, 0.0, 0.0], 3), "`goal` = 3 is out of range for 2 goals"),
        (lambda: metrics.GoalPosterior(GOALS).curves(TIMES, PATH[:2]), "length"),
        (lambda: metrics.GoalPosterior(GOALS).curves([0.0, 1.0, 1.0], PATH), "`times` must be strictly increasing"),
        (lambda: metrics.GoalPosterior(GOALS).curves([[0.0, 1.0, 2.0]], PATH), "`times` must have shape (n,)"),
        (lambda: metrics.GoalPosterior(GOALS).curves(TIMES, NAN_PATH + [[0.0, 0.0, 0.0]]), "not finite"),
        (lambda: metrics.GoalPosterior(GOALS).legibility(TIMES, PATH, 2), "`target` = 2 is out of range for 2 goals"),
        (lambda: metrics.summarise_rollouts([], metrics.Eq8Normaliser.fit_global([0.0, 1.0])), "`rollouts` is empty"),
        (lambda: metrics.summarise_rollouts([{"path": PATH, "goals": GOALS}], metrics.Eq8Normaliser.fit_global([0.0, 1.0])),
         '`rollouts[0]`: has no key "lifted"'),
        (lambda: metrics.summarise_rollouts([{"path": PATH, "goals": GOALS, "lifted": 0}, {"path": NAN_PATH, "goals": GOALS, "lifted": 1}],
                                            metrics.Eq8Normaliser.fit_global([0.0, 1.0])), "`path` element 4 is not finite (NaN)"),
        (lambda: metrics.summarise_rollouts([{"path": [[0.0, 1.0]], "goals": GOALS, "lifted": 0}], metrics.Eq8Normaliser.fit_global([0.0, 1.0])),
         "`rollouts[0]`: `path` must have shape (n, 3), got [1, 2]"),
        (lambda: metrics.summarise_rollouts([{"path": PATH, "goals": GOALS, "lifted": -2}], metrics.Eq8Normaliser.fit_global([0.0, 1.0])),
         "`rollouts[0]`: `lifted` must be a non-negative integer, got -2"),
        (lambda: metrics.summarise_rollouts([{"path": PATH, "goals": GOALS, "lifted": 0, "commanded": 7}], metrics.Eq8Normaliser.fit_global([0.0, 1.0])),
         "`commanded` = 7 is out of range for 2 goals"),
        (lambda: metrics.Eq8Normaliser.fit_rollouts([{"path": PATH, "goals": GOALS, "lifted": None}]), "`successful rollouts` is empty"),
        (lambda: metrics.Eq8Normaliser.fit_rollouts([{"path": PATH, "goals": GOALS, "lifted": 0}], "median"), 'invalid `mode` = "median"'),
        (lambda: metrics.trajectory_completion(0.0, 1.0), "invalid `t_robot` = 0: must be finite and > 0"),
        (lambda: metrics.trajectory_completion(1.0, math.nan), "invalid `t_subject` = NaN"),
    ],
)
def test_bad_arguments_raise_value_error(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert message in str(info.value), str(info.value)


def test_errors_are_legible_errors():
    with pytest.raises(legible.LegibleError):
        metrics.distance_legibility(NAN_PATH, GOALS, 0)


def test_stub_names_match_native():
    import ast

    from legible import _native

    stub = ast.parse((pathlib.Path(legible.__file__).parent / "_native.pyi").read_text())
    stubbed = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stubbed |= {t.id for n in stub.body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    public = {n for n in dir(_native) if not n.startswith("_")} | {"__version__"}
    assert {n for n in stubbed if not n.startswith("_") or n == "__version__"} == public


@pytest.mark.parametrize("name", metrics.__all__)
def test_public_docstrings(name):
    obj = getattr(metrics, name)
    assert obj.__doc__ and len(obj.__doc__) > 40
    for attr in dir(obj):
        if not attr.startswith("_"):
            assert getattr(obj, attr).__doc__, f"{name}.{attr} has no docstring"
