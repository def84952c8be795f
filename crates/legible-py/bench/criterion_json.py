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
"""

from __future__ import annotations

import argparse
import json
import os

import bench_common as bc

BENCHES = ("env_step", "env_batch_step_16", "env_batch_step_16_pool2", "env_batch_step_16_rayon2")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--criterion", required=True, help="the target/criterion folder")
    p.add_argument("--started", type=float, help="the bench's start (seconds since the epoch)")
    p.add_argument("--command", help="the cargo bench command, for the record")
    p.add_argument("--out", help="write the JSON record here (default: stdout)")
    p.add_argument("--benches", default=",".join(BENCHES), help="comma-separated bench names")
    p.add_argument("--md", help="also write the medians as a markdown table here")
    args = p.parse_args()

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
        lines = [
            f"Record: {os.path.relpath(args.out) if args.out else 'stdout'}; {record['date']}, load "
            f"{record['load_before']['loadavg'][0]:.2f} before; `{args.command}`",
            "",
            "| bench | median | 95 % CI of the median |",
            "|---|---|---|",
        ]
        for name in names:
            b = benches[name]
            lo, hi = b["median_ci_ns"]
            lines.append(f"| `{name}` | {b['median_ns'] / 1e3:.1f} µs | {lo / 1e3:.1f}–{hi / 1e3:.1f} µs |")
        tmp = f"{args.md}.tmp{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")
        os.replace(tmp, args.md)


if __name__ == "__main__":
    main()
