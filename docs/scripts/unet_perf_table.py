#!/usr/bin/env python3
"""The table of docs/PERFORMANCE.md's "The U-Net diffusion actor beside diffusion_policy's own"
(issue 31), from its committed records: ours, criterion's text output
(`docs/perf/unet_ours_<DATE>_run<K>.txt`, the median of `time: [low median high]`), and the
PyTorch peer's JSON (`docs/perf/unet_peer_<DATE>_run<K>.json`, written by unet_peer_bench.py:
the median of its timed steps and plans).

A bench missing from one of our runs (run 2 re-ran only the targets' benches) is shown once, and
its speed-ups against both peer runs use the run that has it. The issue's targets (>= 2x the
peer's training steps per second and >= 2x its action rate, one core, the default widths
[32, 64], the action being one DDIM-10 plan with CG) are marked on their rows by the smaller of
the two runs' ratios.

usage: python3 docs/scripts/unet_perf_table.py --write DATE   (writes docs/perf/unet_DATE_table.md)
       python3 docs/scripts/unet_perf_table.py --check DATE   (exit 1 when the committed md differs)
Standard library only (CI runs it with the system python3).
"""
import argparse
import json
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UNITS = {"ns": 1e-6, "µs": 1e-3, "us": 1e-3, "ms": 1.0, "s": 1e3}
WIDTHS = ("32-64", "32-64-128")
TARGET = 2.0
# (row label, our bench name pattern, the peer's key in widths[w] or None, target row at [32, 64])
ROWS = (
    ("train step, batch 100", "unet_train_step/{w}", "train", True),
    ("DDIM-10 plan, unguided", "unet_act/{w}/unguided_1", "act_unguided", False),
    ("DDIM-10 plan, CG (w = 1)", "unet_act/{w}/cg_1", "act_cg", True),
    ("DDIM-10 plan, CFG (scale 1)", "unet_act/{w}/cfg_1", None, False),
    ("noise-aware classifier train step", "unet_classifier_train_step/{w}", None, False),
)


def criterion_medians(path):
    """Bench name -> median (ms) of a criterion text output: the `time:` line that follows the
    name, on its line or the next (the `time:` under `change:` follows no name and is in percent,
    so it never matches)."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    out = {}
    pat = re.compile(r"^(unet_\S+)\s+time:\s+\[(\S+) (\S+) (\S+) (\S+) (\S+) (\S+)\]", re.M)
    for m in pat.finditer(re.sub(r"^(unet_\S+)\n\s+time:", r"\1 time:", text, flags=re.M)):
        name, med, unit = m.group(1), float(m.group(4)), m.group(5)
        if unit not in UNITS:
            raise SystemExit(f"{path}: {name}: unit {unit!r} is not a time")
        out.setdefault(name, med * UNITS[unit])
    if not out:
        raise SystemExit(f"{path}: no criterion result")
    return out


def peer_median_ms(record, width, key):
    w = record["widths"][width][key]
    return w["median_ms"] if key == "train" else w["ms_per_plan_median"]


def fmt_ms(v):
    return f"{v:.3f} ms" if v < 1 else (f"{v:.2f} ms" if v < 10 else f"{v:.1f} ms")


def table(date):
    perf = os.path.join("docs", "perf")
    ours = [
        criterion_medians(os.path.join(ROOT, perf, f"unet_ours_{date}_run{k}.txt")) for k in (1, 2)
    ]
    peer = []
    for k in (1, 2):
        with open(os.path.join(ROOT, perf, f"unet_peer_{date}_run{k}.json"), encoding="utf-8") as f:
            peer.append(json.load(f))
    lines = [
        f"Records: `{perf}/unet_ours_{date}_run{{1,2}}.txt` (criterion medians), "
        f"`{perf}/unet_peer_{date}_run{{1,2}}.json` (the peer's medians; torch "
        f"{peer[0]['torch']}, {peer[0]['torch_num_threads']} thread, {peer[0]['cpu_model']}); "
        f"`python3 docs/scripts/unet_perf_table.py --write {date}`",
        "",
        "| bench (widths) | ours, run 1 / run 2 | PyTorch peer, run 1 / run 2 | speed, ours / peer |",
        "|---|---|---|---|",
    ]
    for label, pattern, peer_key, target in ROWS:
        for w in WIDTHS:
            name = pattern.format(w=w)
            mine = [o.get(name) for o in ours]
            if mine[0] is None and mine[1] is None:
                continue
            shown = " / ".join(fmt_ms(v) for v in mine if v is not None)
            if label.startswith("train"):
                shown += " = " + " / ".join(f"{1e3 / v:.1f}" for v in mine if v is not None) + " steps/s"
            widths = "[" + ", ".join(w.split("-")) + "]"
            if peer_key is None:
                lines.append(f"| {label} ({widths}) | {shown} | — | — |")
                continue
            theirs = [peer_median_ms(p, w, peer_key) for p in peer]
            ratios = [t / (m if m is not None else mine[0] or mine[1]) for t, m in zip(theirs, mine)]
            peer_cell = " / ".join(fmt_ms(t) for t in theirs)
            if label.startswith("train"):
                peer_cell += " = " + " / ".join(f"{1e3 / t:.1f}" for t in theirs) + " steps/s"
            speed = " / ".join(f"{r:.2f}×" for r in ratios)
            if target and w == WIDTHS[0]:
                speed += f": goal ≥ {TARGET:g}× " + ("met" if min(ratios) >= TARGET else "**not met**")
            lines.append(f"| {label} ({widths}) | {shown} | {peer_cell} | {speed} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="DATE")
    g.add_argument("--check", metavar="DATE")
    a = ap.parse_args()
    date = a.write or a.check
    md = os.path.join(ROOT, "docs", "perf", f"unet_{date}_table.md")
    text = table(date)
    if a.write:
        tmp = f"{md}.tmp{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, md)
        sys.stdout.write(text)
        return
    try:
        with open(md, encoding="utf-8") as f:
            committed = f.read()
    except FileNotFoundError:
        raise SystemExit(f"{md}: missing (run --write {date})")
    if committed != text:
        raise SystemExit(f"{md} differs from the table its records give (run --write {date})")
    print(f"{os.path.relpath(md, ROOT)} equals the table of its records")


if __name__ == "__main__":
    main()
