"""Figures for the results pages, made from the committed data.

  plots.py bins --table T.json --out DIR [--embed PAGE.md] [--title TEXT]
      T.json from `duqim-planner table --runs EPISODES --json T.json`: per row,
      grasp success, action efficiency and order error (mean over episodes with
      its 95 % bootstrap interval, as the table gives them) beside the paper's
      values; and H_max at Alg. 1's decisions by the number of views already
      taken. Writes DIR/rates.png and DIR/h_max_by_views.png.
  plots.py latency --page results/latency.md --out DIR [--embed]
      A CDF through the percentiles of every latency table of the page (its
      columns p50 … max); writes DIR/latency_cdf.png.

With --embed the page gets (or has replaced) a "Figures" block between
<!-- figures --> and <!-- /figures --> that links the PNGs, so the page and
its figures come from the same data. Exit codes: 0 written, 2 bad usage or
input (the message says what was wrong).
"""

import argparse
import json
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

NAMES = {"duqim": "DUQIM-Net", "duqim-target": "DUQIM-Net, target rule", "baseline": "grasp quality only"}
RATES = [("grasp_success_pct", "grasp success %"), ("action_efficiency_pct", "action efficiency %"),
         ("order_error_pct", "order error %")]
QUANTILES = {"p50": 0.5, "p90": 0.9, "p99": 0.99, "p99.9": 0.999, "max": 1.0}


class Bad(Exception):
    """Input the script cannot use; the message says why."""


def save(fig, out, name):
    """Lays out, writes and closes `fig` as DIR/name; returns the path."""
    fig.tight_layout()
    path = os.path.join(out, name)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def load_table(path):
    try:
        with open(path) as f:
            table = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise Bad(f"{path}: {e}; write it with `duqim-planner table --runs DIR --json {path}`")
    if not isinstance(table, dict) or not isinstance(table.get("rows"), list) or not table["rows"]:
        raise Bad(f"{path}: no rows; is it the output of `duqim-planner table --json`?")
    for r in table["rows"]:
        for key, _ in RATES:
            e = r.get(key, {})
            values = [e.get("mean")] + list(e.get("mean_ci", []))
            if len(values) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                raise Bad(f"{path}: row {r.get('policy')} / {r.get('family')}: {key} is not a finite mean with its interval")
    return table


def label(r):
    model = r.get("grasp_model", "–")
    return f"{r['perception']} · {r['family']} · {NAMES.get(r['policy'], r['policy'])} · {model}"


def plot_rates(table, out, title):
    rows, paper = table["rows"], table.get("paper", [])
    fig, axes = plt.subplots(1, 3, figsize=(15, 0.55 * (len(rows) + len(paper)) + 1.8), sharey=True)
    labels = [label(r) for r in rows] + [f"paper (real robot) · {p['family']} · {NAMES.get(p['policy'], p['policy'])}"
                                         for p in paper]
    ys = list(range(len(labels)))
    for ax, (key, name) in zip(axes, RATES):
        for y, r in zip(ys, rows):
            e = r[key]
            lo, hi = e["mean_ci"]
            ax.errorbar(e["mean"], y, xerr=[[e["mean"] - lo], [hi - e["mean"]]], fmt="o", color="tab:blue", capsize=3)
        for y, p in zip(ys[len(rows):], paper):
            ax.plot(p[key], y, marker="D", color="tab:red", linestyle="none")
        ax.set_xlim(0, 100)
        ax.set_xlabel(name)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(ys, labels)
    axes[0].invert_yaxis()
    fig.suptitle(f"{title}: mean over episodes with its 95 % bootstrap interval (blue), the paper's figure (red)")
    return save(fig, out, "rates.png")


def plot_h_max(table, out, title):
    rows = [r for r in table["rows"] if r.get("h_max_by_views")]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in rows:
        by = {}
        for views, h in r["h_max_by_views"]:
            by.setdefault(int(views), []).append(float(h))
        xs = sorted(by)
        med = [sorted(by[x])[len(by[x]) // 2] for x in xs]
        ax.plot(xs, med, marker="o", label=f"{label(r)} ({sum(len(v) for v in by.values())} decisions)")
    ax.axhline(0.45, color="gray", linestyle="--", label="H_th = 0.45")
    ax.axhline(math.log(2), color="gray", linestyle=":", label="ln 2 (nothing known)")
    ax.set_xlabel("views already taken for the decision")
    ax.set_ylabel("median H_max (nats)")
    ax.set_title(f"{title}: Alg. 1's certainty by views")
    if rows:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no decision computed H_max", ha="center", transform=ax.transAxes)
    return save(fig, out, "h_max_by_views.png")


def latency_tables(page):
    """(table title, unit, [(row name, [(quantile, value)])]) for every table with percentile columns."""
    try:
        with open(page) as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise Bad(f"{page}: {e}")
    out, heading, i = [], "", 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("# ").strip()
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("|") else []
        cols = [(k, QUANTILES[c]) for k, c in enumerate(cells) if c in QUANTILES]
        if len(cols) >= 3 and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            unit, rows, i = cells[0], [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                r = [c.strip().strip("*") for c in lines[i].strip().strip("|").split("|")]
                try:
                    pts = [(q, float(r[k])) for k, q in cols]
                except (ValueError, IndexError):
                    pts = []
                if pts:
                    rows.append((r[0].strip("*"), pts))
                i += 1
            if rows:
                out.append((heading, unit, rows))
            continue
        i += 1
    if not out:
        raise Bad(f"{page}: no table with percentile columns ({', '.join(QUANTILES)})")
    return out


def plot_latency(tables, out):
    fig, axes = plt.subplots(len(tables), 1, figsize=(9, 3.2 * len(tables)), squeeze=False)
    for ax, (heading, unit, rows) in zip(axes[:, 0], tables):
        for name, pts in rows:
            xs = [v for _, v in pts]
            ys = [1.0 - q for q, _ in pts]
            ax.step(xs, ys, where="post", marker="o", label=name)
        ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_ylim(5e-4, 1)
        ax.set_ylabel("share slower")
        ax.set_xlabel(unit)
        ax.set_title(heading, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Latency tails through the tables' percentiles (p50, p90, p99, p99.9, max)")
    return save(fig, out, "latency_cdf.png")


def embed(page, paths, note):
    start, end = "<!-- figures -->", "<!-- /figures -->"
    with open(page) as f:
        text = f.read()
    here = os.path.dirname(os.path.abspath(page))
    links = "\n\n".join(f"![{os.path.basename(p)}]({os.path.relpath(os.path.abspath(p), here)})" for p in paths)
    block = f"{start}\n## Figures\n\n{note}\n\n{links}\n{end}"
    if start in text and end in text:
        text = text[: text.index(start)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    with open(page, "w") as f:
        f.write(text)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("bins")
    b.add_argument("--table", required=True)
    b.add_argument("--out", required=True)
    b.add_argument("--embed")
    b.add_argument("--title", default="Bin clearing")
    lt = sub.add_parser("latency")
    lt.add_argument("--page", required=True)
    lt.add_argument("--out", required=True)
    lt.add_argument("--embed", action="store_true")
    a = ap.parse_args(argv)
    try:
        os.makedirs(a.out, exist_ok=True)
        if a.what == "bins":
            table = load_table(a.table)
            paths = [plot_rates(table, a.out, a.title), plot_h_max(table, a.out, a.title)]
            if a.embed:
                embed(a.embed, paths, f"Made by `python scripts/plots.py bins --table {a.table} --out {a.out}` "
                      "from the table's JSON (`duqim-planner table --json`), the same episodes as the table.")
        else:
            paths = [plot_latency(latency_tables(a.page), a.out)]
            if a.embed:
                embed(a.page, paths, f"Made by `python scripts/plots.py latency --page {a.page} --out {a.out}` "
                      "from the percentile columns of the tables above.")
    except Bad as e:
        print(f"plots.py: {e}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
