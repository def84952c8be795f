#!/usr/bin/env python3
"""Checks that every table and figure the docs scripts made for docs/GLMM_STUDY.md is what the
committed records give, by the command the doc names.

Every `python3 docs/scripts/<script>.py ARGS` the doc names (a command with a placeholder such as
CONFIG_ID is a usage line and skipped) is run from a scratch copy of the repository's `docs/sweeps`
(nothing committed is written). Then:
  * every table row the script prints (`| … |`, and the `Rule:` and `pooled ECE` lines) is a line
    of the doc;
  * every figure it writes is a committed file: the PNG byte for byte, the SVG but for its date and
    matplotlib's element ids (which older matplotlib runs drew at random);
  * every committed script figure (`docs/sweeps/*/q<N>_*.{svg,png}` and `docs/sweeps/*/unet_*.{svg,png}`)
    is written by some command.

usage: python3 docs/scripts/check.py        (exit 1 naming what differs)
"""
import filecmp
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DOC = os.path.join("docs", "GLMM_STUDY.md")
CHECKED = ("|", "Rule:", "pooled ECE")


def commands(text):
    """(script, args) of every command the doc names in a code span."""
    out = []
    for m in re.finditer(r"`python3 (docs/scripts/\w+\.py)\s+([^`]*)`", text):
        args = m.group(2).replace("\n", " ")
        if any(w in args for w in ("SWEEP_DIR", "CONFIG_ID", "FIGURE_STEM")):
            continue  # a usage line
        out.append((m.group(1), shlex.split(args)))
    return out


def svg_normalised(path):
    with open(path) as f:
        s = f.read()
    s = re.sub(r"\n *<dc:date>[^<]*</dc:date>", "", s)
    ids = {}
    return re.sub(r"\b([a-z][0-9a-f]{10})\b", lambda m: ids.setdefault(m.group(1), f"id{len(ids)}"), s)


def main():
    with open(os.path.join(ROOT, DOC)) as f:
        text = f.read()
    doc_lines = set(text.splitlines())
    cmds = commands(text)
    errors, written = [], set()
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(os.path.join(ROOT, "docs", "sweeps"), os.path.join(tmp, "docs", "sweeps"))
        for script, args in cmds:
            shown = " ".join(["python3", script] + [shlex.quote(a) for a in args])
            p = subprocess.run([sys.executable, os.path.join(ROOT, script)] + args, cwd=tmp,
                               capture_output=True, text=True)
            if p.returncode != 0:
                errors.append(f"{shown}: exit {p.returncode}\n{p.stderr}")
                continue
            for line in p.stdout.splitlines():
                if line.startswith(CHECKED) and line not in doc_lines:
                    errors.append(f"{shown}: printed a line that is not in {DOC}:\n  {line}")
            files = [f for m in re.finditer(r"^wrote (\S+) and (\S+)$", p.stderr, re.M) for f in m.groups()]
            if not files:
                errors.append(f"{shown}: wrote no figure\n{p.stderr}")
            for rel in files:
                rel = os.path.normpath(rel)
                written.add(rel)
                new, old = os.path.join(tmp, rel), os.path.join(ROOT, rel)
                if not os.path.isfile(old):
                    errors.append(f"{shown}: wrote {rel}, which is not committed")
                elif rel.endswith(".svg"):
                    if svg_normalised(new) != svg_normalised(old):
                        errors.append(f"{shown}: {rel} differs from the committed figure")
                elif not filecmp.cmp(new, old, shallow=False):
                    errors.append(f"{shown}: {rel} differs from the committed figure")
    script_figures = [f for pattern in ("q[0-9]*_*.*", "unet_*.*")
                      for f in glob.glob(os.path.join(ROOT, "docs", "sweeps", "*", pattern))]
    for f in sorted(script_figures):
        rel = os.path.relpath(f, ROOT)
        if rel.endswith((".svg", ".png")) and rel not in written:
            errors.append(f"{rel}: no command in {DOC} makes it")
    for e in errors:
        print(e, file=sys.stderr)
    if errors:
        sys.exit(1)
    print(f"{len(cmds)} commands of {DOC}: every printed table row is in the doc, every figure "
          f"({len(written)} files) is the committed one")


if __name__ == "__main__":
    main()
