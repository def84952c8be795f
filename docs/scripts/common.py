"""What the docs scripts share: reading a sweep's records, the mean ± t interval over seeds, table
cells and rows, and writing a figure.

Numbers that `sweep aggregate` computes (a metric's mean and 95 % t interval over seeds, the tests
across seeds) are read from its `sweep_summary.json`, not computed again. `mean_ci` and
`wilcoxon_p` are for what the sweep does not aggregate (a mean of three algorithms per seed, the
diagnostics' per-seed rows); they are the same statistics as `glmm_metrics::stats::{mean_ci,
wilcoxon_signed_rank}`, which the workspace checks against scipy.
"""
import json
import math
import os
import sys

# The GLMM study's paper algorithms, in the paper's order.
ALGS = ["VAE", "G-VAE", "GLMM"]


def load_json(path):
    with open(path) as f:
        return json.load(f)


def sweep_summary(sweep_dir):
    """The sweep's `sweep_summary.json` (written by `sweep aggregate`)."""
    return load_json(os.path.join(sweep_dir, "sweep_summary.json"))


def configuration(summary, config_id):
    """The configuration `config_id` of a sweep summary."""
    return next(c for c in summary["configurations"] if c["id"] == config_id)


def metric(c, path):
    """(mean, half width of the 95 % t interval) of one metric of a configuration; (None, None) when
    the sweep has no mean of it."""
    m = c["metrics"].get(path)
    if not m or m.get("mean") is None:
        return None, None
    return m["mean"], (m["ci"]["half_width"] if m.get("ci") else None)


def run_summaries(sweep_dir, config_id):
    """[(seed, summary)] of CONFIG_ID's runs, by seed: the `summary.json` of every
    `runs/<CONFIG_ID>,seed=<s>[-<hash>]/` of a sweep folder or its `sweep export` records (ids hold
    glob characters: no glob)."""
    prefix = f"{config_id},seed="
    for root in [os.path.join(sweep_dir, "runs"), sweep_dir]:
        if not os.path.isdir(root):
            continue
        seeded = []
        for name in os.listdir(root):
            f = os.path.join(root, name, "summary.json")
            # run folders are `<id>,seed=<s>`, with `-<hash>` appended when the id was slugged
            seed = name[len(prefix):].split("-")[0]
            if name.startswith(prefix) and seed.isdigit() and os.path.isfile(f):
                seeded.append((int(seed), load_json(f)))
        if seeded:
            return sorted(seeded, key=lambda x: x[0])
    sys.exit(f"no runs of {config_id} under {sweep_dir}")


def mean_ci(xs):
    """(mean, half width of the 95 % Student-t interval, n) over the values that are not None or
    NaN; the half width is None below two values, everything None without values."""
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    n = len(xs)
    if n == 0:
        return None, None, 0
    m = sum(xs) / n
    if n < 2:
        return m, None, n
    from scipy import stats

    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    return m, stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n), n


def wilcoxon_p(xs):
    """The exact two-sided Wilcoxon signed-rank p of the values (not None) against 0, as text;
    "n/a" below two values or when all are 0."""
    xs = [x for x in xs if x is not None]
    if len(xs) < 2 or all(x == 0 for x in xs):
        return "n/a"
    from scipy import stats

    return f"{stats.wilcoxon(xs, method='exact').pvalue:.3g}"


def cell(mh, digits=3):
    """A (mean, half width) pair as `m ± h`, `m` without an interval, `n/a` without a mean."""
    m, h = mh[0], mh[1]
    if m is None:
        return "n/a"
    return f"{m:.{digits}f}" if h is None else f"{m:.{digits}f} ± {h:.{digits}f}"


def row(cells):
    """A Markdown table row; an empty cell is written `| |`."""
    return "|" + "".join(f" {c} |" if c != "" else " |" for c in cells)


def print_table(header, rows):
    """A Markdown table: the header, its rule and the rows (lists of cells)."""
    print(row(header))
    print("|" + "---|" * len(header))
    for r in rows:
        print(row(r))


def figure_stem(sweep_dir, arg, default):
    """Where a figure goes: FIGURE_STEM as given when it names a directory, a bare name inside
    SWEEP_DIR, and SWEEP_DIR/DEFAULT without one."""
    if arg is None:
        return os.path.join(sweep_dir, default)
    return arg if os.path.dirname(arg) else os.path.join(sweep_dir, arg)


def pyplot():
    """matplotlib's pyplot on the Agg backend, with SVG ids that do not change from run to run; None
    (and a note on stderr) without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib not installed: no figure)", file=sys.stderr)
        return None
    matplotlib.rcParams["svg.hashsalt"] = "legible-docs"
    return plt


def save_figure(fig, stem):
    """STEM.svg (without a date, so that the same records give the same bytes) and STEM.png."""
    fig.savefig(f"{stem}.svg", dpi=110, metadata={"Date": None})
    fig.savefig(f"{stem}.png", dpi=110)
    print(f"wrote {stem}.svg and {stem}.png", file=sys.stderr)
