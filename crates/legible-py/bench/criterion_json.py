"""The Rust side of the overhead: criterion's medians of ``env_step`` (one two-block step, random
actions), ``env_batch_step_16`` (one step of a TwoBlockBatch of 16, sequential), and the same
batch on two threads, ``env_batch_step_16_pool2`` (the lockstep pool the vector env uses) and
``env_batch_step_16_rayon2`` (the rayon split it replaced), read from
``<target>/criterion/<name>/new/estimates.json`` (``median.point_estimate``, ns), as a record
beside the Python ones. Run right after the bench (run.sh does):

    RAYON_NUM_THREADS=1 cargo bench -p glmm-sim --bench sim -- '^env_step$|^env_batch_step_16(_pool2|_rayon2)?$'
    python criterion_json.py --criterion target/criterion --started UNIX_TIME --out crit.json

``--started``: estimates older than this are refused (left over from an earlier run).
``--benches a,b,…`` records other benches (default: the four above); ``--md PATH`` also writes
their medians as a markdown table (atomically), for a doc to include as a generated block.
``--check RECORD.json MD`` writes nothing: it rebuilds the table from the committed record and
fails, naming both files, when the committed markdown differs (CI runs it on every pair).
"""

from __future__ import annotations

import argparse
import json
import os

BENCHES = ("env_step", "env_batch_step_16", "env_batch_step_16_pool2", "env_batch_step_16_rayon2")


def md_text(record: dict, record_path: str) -> str:
    """The markdown table of a record's medians, in the record's bench order; ``record_path`` is
    named in its first line as given (relative to where the command runs)."""
    lines = [
        f"Record: {record_path}; {record['date']}, load "
        f"{record['load_before']['loadavg'][0]:.2f} before; `{record['command']}`",
        "",
        "| bench | median | 95 % CI of the median |",
        "|---|---|---|",
    ]
    for name, b in record["benches"].items():
        lo, hi = b["median_ci_ns"]
        lines.append(f"| `{name}` | {b['median_ns'] / 1e3:.1f} µs | {lo / 1e3:.1f}–{hi / 1e3:.1f} µs |")
    return "\n".join(lines) + "\n"


def check(record_path: str, md_path: str) -> None:
    with open(record_path, encoding="utf-8") as f:
        record = json.load(f)
    with open(md_path, encoding="utf-8") as f:
        committed = f.read()
    if committed != md_text(record, record_path):
        raise SystemExit(f"{md_path} differs from the table its record {record_path} gives")
    print(f"{md_path} equals the table of {record_path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", nargs=2, metavar=("RECORD", "MD"), help="compare MD with RECORD's table")
    p.add_argument("--criterion", help="the target/criterion folder")
    p.add_argument("--started", type=float, help="the bench's start (seconds since the epoch)")
    p.add_argument("--command", help="the cargo bench command, for the record")
    p.add_argument("--out", help="write the JSON record here (default: stdout)")
    p.add_argument("--benches", default=",".join(BENCHES), help="comma-separated bench names")
    p.add_argument("--md", help="also write the medians as a markdown table here")
    args = p.parse_args()
    if args.check:
        check(*args.check)
        return
    if not args.criterion:
        p.error("--criterion is required (unless --check)")
    import bench_common as bc  # numpy: only the recording side needs the bench venv

    record = bc.provenance("criterion")
    record["command"] = args.command
    record["git"] = bc.git_commit(os.path.dirname(os.path.abspath(__file__)))
    benches = {}
    names = [b for b in args.benches.split(",") if b]
    for name in names:
        path = os.path.join(args.criterion, name, "new", "estimates.json")
        mtime = os.path.getmtime(path)
        if args.started is not None and mtime < args.started:
            raise SystemExit(f"{path} is older than this run's bench (stale)")
        with open(path) as f:
            est = json.load(f)
        benches[name] = {
            "median_ns": est["median"]["point_estimate"],
            "median_ci_ns": [
                est["median"]["confidence_interval"]["lower_bound"],
                est["median"]["confidence_interval"]["upper_bound"],
            ],
            "mean_ns": est["mean"]["point_estimate"],
        }
    record["benches"] = benches
    bc.finish(record, args.out)
    if args.md:
        text = md_text(record, os.path.relpath(args.out) if args.out else "stdout")
        tmp = f"{args.md}.tmp{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, args.md)


if __name__ == "__main__":
    main()
