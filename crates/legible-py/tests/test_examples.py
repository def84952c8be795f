"""The Python examples run (short settings) and print what they promise."""

import pathlib
import subprocess
import sys

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def run(name, *args):
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                         text=True, timeout=300, check=True)
    return out.stdout


def test_random_agent():
    out = run("random_agent.py", "--episodes", "2", "--horizon", "20", "--num-envs", "4")
    assert out.count("episode ") == 2 and "20 steps" in out
    assert "one env:" in out and "vector of 4:" in out


def test_pibb_own_cost():
    out = run("pibb_own_cost.py", "--updates", "2")
    assert "update 1: cost of the mean" in out and "pressed red" in out


def test_bc_torch(tmp_path):
    """Behaviour cloning in PyTorch on demos make_demos wrote, rolled out in TwoBlock-v0: the
    loss falls, the table prints, and with these settings the policy lifts cubes (seed 0: 4 of 6
    on the machine it was written on; the test asks for one)."""
    import json

    out_json = tmp_path / "bc.json"
    demos = tmp_path / "demos.hdf5"
    out = run("bc_torch.py", "--demos", str(demos), "--n-demos", "80", "--epochs", "20",
              "--rollouts", "6", "--seed", "0", "--quiet", "--out", str(out_json))
    assert demos.exists() and "made 80 demos" in out
    assert "| goal-conditioned BC (MLP 256x256) | 6 |" in out
    r = json.loads(out_json.read_text())
    losses = [e["train"] for e in r["losses"]]
    assert len(losses) == 20 and losses[-1] < 0.6 * losses[0]
    s = r["summary"]
    assert s["n_rollouts"] == 6 and s["n_commanded"] == 6
    assert s["n_successful"] >= 1, s
    assert len(s["legibility"]) == s["n_successful"]
    assert all(0.0 <= x <= 1.5 for x in s["legibility"])
    # A second run on the file it made reads it instead of making it again.
    out2 = run("bc_torch.py", "--demos", str(demos), "--epochs", "1", "--rollouts", "1",
               "--quiet")
    assert "made" not in out2 and "| goal-conditioned BC" in out2


def test_bench_steps_and_report(tmp_path):
    """The step-rate harness of bench/ (its record and report.py's table), at a smoke size: the
    figures in docs/PERFORMANCE.md come from full runs of these scripts."""
    import json

    bench = EXAMPLES.parent / "bench"
    rec = tmp_path / "python_smoke_legible_run1.json"
    subprocess.run([sys.executable, str(bench / "bench_steps.py"), "--steps", "60", "--warmup",
                    "5", "--resets", "2", "--repeats", "1", "--vector-calls", "5", "--out",
                    str(rec)], cwd=bench, capture_output=True, text=True, timeout=300, check=True)
    r = json.loads(rec.read_text())
    assert set(r["results"]) == {"one_env", "make", "native", "rust_loop", "vector_t1", "vector_t2"}
    assert r["protocol"]["steps"] == 60 and r["protocol"]["vector_calls"] == 5
    assert all(v["median"]["steps_per_s"] > 0 for v in r["results"].values())
    assert r["single_env_physics"]["steps"] == 60 and r["cpu"]["model_name"]
    out = subprocess.run([sys.executable, str(bench / "report.py"), str(tmp_path / "python_smoke")],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert "| legible run_actions (the same episodes, loop in Rust), steps/s |" in out
    assert "| robosuite Lift (OSC_POSITION), steps/s | — |" in out
