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
