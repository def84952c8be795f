#!/usr/bin/env python3
"""Prints the GLMM_STUDY.md seed table from the study's summary.json files (no hand copying).

usage: python3 docs/scripts/glmm_seed_table.py DIR_SEED0 DIR_SEED1 ...   (each holding summary.json)
"""
import json
import sys

ALGS = ["VAE", "G-VAE", "GLMM"]


def f2(x):
    return "—" if x is None else f"{x:.2f}".replace("0.", ".", 1)


def p(x):
    return "—" if x is None else (f"{x:.2f}".replace("0.", ".", 1) if x >= 0.01 else f"{x:.1e}")


print("| seed | success VAE / G-VAE / GLMM | Eq. 8 legibility VAE / G-VAE / GLMM (mean ± std) "
      "| Welch p, GLMM vs VAE / G-VAE | failures (timeout + table) VAE / G-VAE / GLMM |")
print("|---|---|---|---|---|")
for d in sys.argv[1:]:
    s = json.load(open(f"{d}/summary.json"))
    a = s["algorithms"]
    comp = {(c["a"], c["b"]): c["p_value"] for c in s["comparisons"]}
    fails = []
    for n in ALGS:
        f = a[n].get("failures", {})
        fails.append(f"{f.get('timeout', '?')} + {f.get('table_penetration', '?')}")
    print(
        f"| {s['seed']} | {' / '.join(f2(a[n]['success_rate']) for n in ALGS)} "
        f"| {' / '.join(f2(a[n]['legibility_mean']) + ' ± ' + f2(a[n]['legibility_std']) for n in ALGS)} "
        f"| {p(comp.get(('GLMM', 'VAE')))} / {p(comp.get(('GLMM', 'G-VAE')))} "
        f"| {' / '.join(fails)} |"
    )
