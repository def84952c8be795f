"""The markdown table of a run.sh session, from its JSON records (so it can be re-made from the
committed ones):

    python report.py docs/perf/python_2026-12-24            # print the table
    python report.py --write docs/perf/python_2026-12-24    # also write <prefix>_report.md (atomic)
    python report.py --check docs/perf/python_2026-12-24    # exit 1 unless <prefix>_report.md is it

reads ``<prefix>_legible_run<k>.json`` and ``<prefix>_robosuite_run<k>.json`` (k = 1, 2, ...) and,
if present, ``<prefix>_criterion.json``; one column per run. ``<prefix>_report.md`` is what
docs/PERFORMANCE.md includes (a ``generated: file`` block, which ``sweep docs --check`` compares), and CI
runs ``--check`` on every committed prefix, so the tables there are the records'. Standard library only.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import re
from typing import Any, Dict, List, Optional


def load(path: str) -> Optional[Dict[str, Any]]:
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def fmt(x: Optional[float], digits: int = 0) -> str:
    if x is None:
        return "—"
    return f"{x:,.{digits}f}"


def steps(rec: Dict[str, Any], case: str) -> Optional[float]:
    r = rec.get("results", {}).get(case)
    return r["median"]["steps_per_s"] if r else None


def us(steps_per_s: Optional[float]) -> Optional[float]:
    return None if not steps_per_s else 1e6 / steps_per_s


def minus(a: Optional[float], b: Optional[float]) -> Optional[float]:
    return None if a is None or b is None else a - b


def ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    return None if a is None or not b else a / b


def load_1min(rec: Optional[Dict[str, Any]]) -> str:
    if not rec:
        return "—"
    return f"{rec['load_before']['loadavg'][0]:.2f} → {rec['load_after']['loadavg'][0]:.2f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("prefix", nargs="+", help="e.g. docs/perf/python_2026-12-24")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="write <prefix>_report.md (atomically)")
    mode.add_argument("--check", action="store_true",
                      help="exit 1 unless <prefix>_report.md equals the table the records give")
    args = p.parse_args()
    stale = []
    for prefix in args.prefix:
        text = report(prefix)
        out = f"{prefix}_report.md"
        if args.check:
            old = open(out, encoding="utf-8").read() if os.path.exists(out) else None
            if old != text:
                stale.append(out)
                what = "is missing" if old is None else f"is not what {prefix}_*.json give"
                print(f"report.py: {out} {what} (re-make it: report.py --write {prefix})")
            continue
        print(text, end="")
        if args.write:
            tmp = f"{out}.tmp{os.getpid()}"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, out)
    if stale:
        raise SystemExit(1)
    if args.check:
        print(f"report.py: {len(args.prefix)} report(s) equal their records")


def report(prefix: str) -> str:
    """The markdown of one run.sh session's records at ``prefix``."""
    args = argparse.Namespace(prefix=prefix)

    runs: List[int] = sorted(
        int(m.group(1))
        for f in glob.glob(f"{glob.escape(args.prefix)}_legible_run*.json")
        if (m := re.search(r"_legible_run(\d+)\.json$", f))
    )
    if not runs:
        raise SystemExit(f"no {args.prefix}_legible_run<k>.json")
    leg = {k: load(f"{args.prefix}_legible_run{k}.json") for k in runs}
    rob = {k: load(f"{args.prefix}_robosuite_run{k}.json") for k in runs}
    crit = load(f"{args.prefix}_criterion.json")
    rust_step = rust_batch = rust_pool2 = rust_rayon2 = None
    if crit:
        rust_step = crit["benches"]["env_step"]["median_ns"] / 1e3
        rust_batch = crit["benches"]["env_batch_step_16"]["median_ns"] / 1e3
        # Records before the lockstep pool (2026-12-24) have neither two-thread bench.
        if "env_batch_step_16_pool2" in crit["benches"]:
            rust_pool2 = crit["benches"]["env_batch_step_16_pool2"]["median_ns"] / 1e3
            rust_rayon2 = crit["benches"]["env_batch_step_16_rayon2"]["median_ns"] / 1e3

    first = leg[runs[0]]
    rows: List[List[str]] = []

    def row(label: str, values: List[str]) -> None:
        rows.append([label] + values)

    row("machine (lscpu model name)", [first["cpu"]["model_name"] or "?"] + [""] * (len(runs) - 1))
    flags = first["cpu"]["flags"]
    row("avx2 / avx512f", [f"{flags['avx2']} / {flags['avx512f']}"] + [""] * (len(runs) - 1))
    row("load, 1 min (legible: before → after)", [load_1min(leg[k]) for k in runs])
    row("load, 1 min (robosuite: before → after)", [load_1min(rob[k]) for k in runs])

    def rs(k: int) -> Optional[float]:
        return rob[k]["median"]["steps_per_s"] if rob[k] else None

    row("robosuite Lift (OSC_POSITION), steps/s", [fmt(rs(k)) for k in runs])
    row("robosuite soft reset, ms", [fmt(rob[k]["median"]["reset_ms"], 2) if rob[k] else "—" for k in runs])
    row("legible TwoBlock(), steps/s", [fmt(steps(leg[k], "one_env")) for k in runs])
    row('legible gymnasium.make("legible/TwoBlock-v0"), steps/s', [fmt(steps(leg[k], "make")) for k in runs])
    row("legible TwoBlockVectorEnv(16), 1 thread, steps/s", [fmt(steps(leg[k], "vector_t1")) for k in runs])
    row("legible TwoBlockVectorEnv(16), 2 threads, steps/s", [fmt(steps(leg[k], "vector_t2")) for k in runs])
    row("legible _native.TwoBlockEnv, steps/s", [fmt(steps(leg[k], "native")) for k in runs])
    row("legible run_actions (the same episodes, loop in Rust), steps/s",
        [fmt(steps(leg[k], "rust_loop")) for k in runs])

    def reset_us(k: int) -> Optional[float]:
        r = leg[k].get("results", {}).get("one_env")
        return 1e3 * r["median"]["reset_ms"] if r and "reset_ms" in r["median"] else None

    row("legible TwoBlock().reset(), µs", [fmt(reset_us(k), 1) for k in runs])

    def physics(k: int) -> str:
        ph = leg[k].get("single_env_physics")
        return f"{100 * ph['share']:.1f} % of {ph['steps']:,}" if ph else "—"

    row("legible single-env steps that ran physics", [physics(k) for k in runs])
    row("Rust env_step (criterion median), µs", [fmt(rust_step, 2)] + [""] * (len(runs) - 1))
    row(
        "Rust env_batch_step_16 / 16 (criterion median), µs",
        [fmt(None if rust_batch is None else rust_batch / 16, 2)] + [""] * (len(runs) - 1),
    )
    if rust_pool2 is not None:
        for label, v in (("env_batch_step_16_pool2 (lockstep, 2 threads)", rust_pool2),
                         ("env_batch_step_16_rayon2 (the old rayon split)", rust_rayon2)):
            row(f"Rust {label} / 16, µs; speed-up over sequential",
                [f"{fmt(v / 16, 2)}; {rust_batch / v:.2f}×"] + [""] * (len(runs) - 1))
    # Interleaved records (protocol.order, since 2026-12-25) pair each repeat's pass of a case
    # with the run_actions pass of the same repeat, seconds apart, and take the median of those
    # differences: the machine's speed drifts by a third within seconds on these VMs, so a
    # difference of two medians taken at other moments can be off by more than the overhead.
    interleaved = all("order" in leg[k].get("protocol", {}) for k in runs)

    def overhead(k: int, case: str) -> Optional[float]:
        if not interleaved:
            return minus(us(steps(leg[k], case)), us(steps(leg[k], "rust_loop")))
        res = leg[k].get("results", {})
        if case not in res or "rust_loop" not in res:
            return None
        pairs = zip(res[case]["repeats"]["steps_per_s"], res["rust_loop"]["repeats"]["steps_per_s"])
        diffs = sorted(1e6 / a - 1e6 / b for a, b in pairs)
        n = len(diffs)
        return diffs[n // 2] if n % 2 else (diffs[n // 2 - 1] + diffs[n // 2]) / 2

    paired = ", median of per-repeat pairs" if interleaved else ""
    for label, case in (("TwoBlock()", "one_env"), ("make", "make"), ("_native", "native")):
        row(
            f"overhead per step, {label} − run_actions (same episodes{paired}), µs",
            [fmt(overhead(k, case), 2) for k in runs],
        )
    for label, case in (("TwoBlock()", "one_env"), ("make", "make"), ("_native", "native")):
        row(
            f"overhead per step, {label} − env_step, µs",
            [fmt(minus(us(steps(leg[k], case)), rust_step), 2) for k in runs],
        )
    # No "vector − env_batch_step_16" overhead row: criterion's batch steps its own action table,
    # and the cost of a step depends on how many run physics, so the difference of the two is not
    # the bindings' cost (it came out negative, -34 to -116 µs a call). The vector's cost per
    # environment step reads against run_actions' per-step figure instead.
    row("ratio TwoBlock() / robosuite (goal ≥ 100)", [fmt(ratio(steps(leg[k], "one_env"), rs(k)), 1) for k in runs])
    for t in (1, 2):
        row(
            f"ratio vector 16, {t} thread{'s' if t > 1 else ''} / robosuite (goal ≥ 1000)",
            [fmt(ratio(steps(leg[k], f"vector_t{t}"), rs(k)), 1) for k in runs],
        )

    lines = [f"Records: {args.prefix}_*.json; legible {first['versions']['legible']} at "
             f"{(first.get('git') or {}).get('commit')} (dirty: {(first.get('git') or {}).get('dirty')}), "
             f"{first['date']}"]
    if crit:
        lines.append(f"Rust: {args.prefix}_criterion.json, {crit['date']}, load {load_1min(crit)}: "
                     f"{crit.get('command')}")
    lines.append("")
    lines.append("| | " + " | ".join(f"run {k}" for k in runs) + " |")
    lines.append("|---|" + "---|" * len(runs))
    for r in rows:
        lines.append("| " + " | ".join(r) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
