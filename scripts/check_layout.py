#!/usr/bin/env python3
"""The layout checks CI runs (`.ci/run`), from `cargo metadata` and the sources; standard library only.

1. The crate tables of README.md ("depends on (workspace crates)") and docs/ARCHITECTURE.md
   ("depends on (workspace)") list every workspace crate with exactly its normal workspace
   dependencies (`cargo metadata`).
2. The layer diagram of docs/ARCHITECTURE.md (lines `layer N   crate crate …`) puts every crate in
   its layer: 0 for a crate with no workspace dependency, else 1 + the highest layer it depends on,
   so no crate depends on one in its own layer or above.
3. Every crate whose `src/` holds no `unsafe` says `#![forbid(unsafe_code)]` in its root file.
4. The modules of the crates in ACYCLIC import each other without a circle (`use crate::m`,
   `crate::m::` paths, `super::` inside a module counts as its parent).

Exit 1 naming every difference; exit 0 prints a one-line summary per check.
"""

import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# crates whose module graph must be acyclic (issue 28: the GLMM study as a one-way pipeline)
ACYCLIC = ["glmm-study"]


def metadata():
    out = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout
    meta = json.loads(out)
    names = {p["name"] for p in meta["packages"]}
    deps, dirs = {}, {}
    for p in meta["packages"]:
        deps[p["name"]] = sorted(
            {d["name"] for d in p["dependencies"]
             if d["name"] in names and d.get("kind") is None}
        )
        dirs[p["name"]] = os.path.dirname(p["manifest_path"])
    return deps, dirs


def layers(deps):
    memo = {}

    def layer(c):
        if c not in memo:
            memo[c] = 0 if not deps[c] else 1 + max(layer(d) for d in deps[c])
        return memo[c]

    return {c: layer(c) for c in deps}


def table_rows(path, header_cell):
    """{crate: set(deps)} from the markdown table whose header has `header_cell` in column 3 or 2."""
    rows, inside, col = {}, False, None
    for line in open(path, encoding="utf-8"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and any(c.startswith(header_cell) for c in cells):
            inside, col = True, next(i for i, c in enumerate(cells) if c.startswith(header_cell))
            continue
        if inside and not line.startswith("|"):
            break
        if inside and set(cells[0]) <= set("-: "):
            continue
        if inside:
            crates = re.findall(r"`(?:crates/)?([a-z][a-z0-9-]*)`", cells[0])
            dep_cell = re.sub(r"\([^)]*\)", "", cells[col])  # drop "(rapier3d, …)" asides
            found = set(re.findall(r"[a-z][a-z0-9]*(?:-[a-z0-9]+)*", dep_cell))
            for c in crates:
                rows[c] = found
    return rows


def check_tables(deps, errors):
    for path, header in [("README.md", "depends on (workspace crates)"),
                         ("docs/ARCHITECTURE.md", "depends on (workspace)")]:
        rows = table_rows(os.path.join(ROOT, path), header)
        if not rows:
            errors.append(f"{path}: no table with a '{header}' column")
            continue
        for c, ds in sorted(deps.items()):
            if c not in rows:
                errors.append(f"{path}: crate `{c}` missing from the '{header}' table")
                continue
            listed = {d for d in rows[c] if d in deps}
            if listed != set(ds):
                errors.append(
                    f"{path}: `{c}` lists {sorted(listed)}, Cargo.toml says {ds}")
        for c in rows:
            if c not in deps:
                errors.append(f"{path}: table names `{c}`, which is not a workspace crate")
        print(f"tables: {path}: {len(rows)} crates checked")


def check_diagram(deps, lay, errors):
    """The fenced block under '## Crate graph': `layer N   crate   description` lines, and lines
    indented to the crate column continuing layer N; columns are separated by two or more blanks."""
    path = os.path.join(ROOT, "docs/ARCHITECTURE.md")
    text = open(path, encoding="utf-8").read()
    block = text.split("## Crate graph", 1)[-1].split("```", 2)[1] if "## Crate graph" in text else ""
    placed, current = {}, None
    for line in block.splitlines():
        m = re.match(r"\s*layer (\d+)\s+(.*)", line)
        if m:
            current, rest = int(m.group(1)), m.group(2)
        elif current is not None and line.strip():
            rest = line.strip()
        else:
            continue
        for token in re.split(r"\s{2,}", rest.strip()):
            if token in deps:
                if token in placed:
                    errors.append(f"docs/ARCHITECTURE.md: the diagram places `{token}` twice")
                placed[token] = current
    for c in sorted(deps):
        if c not in placed:
            errors.append(f"docs/ARCHITECTURE.md: the layer diagram does not place `{c}`")
        elif placed[c] != lay[c]:
            errors.append(
                f"docs/ARCHITECTURE.md: the diagram puts `{c}` in layer {placed[c]}, its "
                f"dependencies put it in layer {lay[c]} ({', '.join(deps[c]) or 'none'})")
    print(f"diagram: {len(placed)} crates placed")


def rust_files(d):
    for base, _, files in os.walk(d):
        for f in files:
            if f.endswith(".rs"):
                yield os.path.join(base, f)


def strip_comments(src):
    src = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    return re.sub(r"//[^\n]*", "", src)


def check_unsafe(dirs, errors):
    n = 0
    for c, d in sorted(dirs.items()):
        src = os.path.join(d, "src")
        uses_unsafe = any(re.search(r"\bunsafe\b", strip_comments(open(f, encoding="utf-8").read()))
                          for f in rust_files(src))
        root = os.path.join(src, "lib.rs")
        if not os.path.exists(root):
            root = os.path.join(src, "main.rs")
        forbids = "#![forbid(unsafe_code)]" in open(root, encoding="utf-8").read()
        if not uses_unsafe and not forbids:
            errors.append(f"{os.path.relpath(root, ROOT)}: no `unsafe` in `{c}`, but no "
                          "#![forbid(unsafe_code)]")
        if uses_unsafe and forbids:
            errors.append(f"{os.path.relpath(root, ROOT)}: forbids unsafe_code but `{c}` uses it")
        n += not uses_unsafe
    print(f"unsafe: {n} crates without unsafe, each forbids it")


def module_of(src_dir, path):
    rel = os.path.relpath(path, src_dir)
    first = rel.split(os.sep)[0]
    if first in ("lib.rs", "main.rs"):
        return None
    return first[:-3] if first.endswith(".rs") else first


def find_cycle(graph):
    state, stack = {}, []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state:
                cyc = visit(v)
                if cyc:
                    return cyc
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            cyc = visit(u)
            if cyc:
                return cyc
    return None


def check_acyclic(dirs, errors):
    for c in ACYCLIC:
        src = os.path.join(dirs[c], "src")
        graph = {}
        for f in rust_files(src):
            m = module_of(src, f)
            if m is None:
                continue
            text = strip_comments(open(f, encoding="utf-8").read())
            # test modules may reach anywhere in the crate
            text = re.split(r"#\[cfg\(test\)\]", text)[0]
            used = set(re.findall(r"\bcrate::([a-z_][a-z0-9_]*)", text))
            for group in re.findall(r"\bcrate::\{([^}]*)\}", text):
                used |= set(re.findall(r"(?:^|,)\s*([a-z_][a-z0-9_]*)", group))
            graph.setdefault(m, set()).update(u for u in used if u != m)
        modules = set(graph)
        graph = {m: {u for u in us if u in modules} for m, us in graph.items()}
        cyc = find_cycle(graph)
        if cyc:
            errors.append(f"crates/{c}: modules import each other in a circle: "
                          + " → ".join(cyc))
        print(f"acyclic: {c}: {len(graph)} modules, "
              f"{sum(len(v) for v in graph.values())} imports, "
              f"{'a circle' if cyc else 'no circle'}")


def main():
    deps, dirs = metadata()
    lay = layers(deps)
    errors = []
    check_tables(deps, errors)
    check_diagram(deps, lay, errors)
    check_unsafe(dirs, errors)
    check_acyclic(dirs, errors)
    if errors:
        print("\n".join(["layout check failed:"] + ["  " + e for e in errors]), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
