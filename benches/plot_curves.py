#!/usr/bin/env python3
"""Plots learning curves from `rili simulate` runs: mean reward per interaction, smoothed.

Usage: plot_curves.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...] [--ref LABEL=VALUE ...]
Each RUN_DIR holds the interactions.csv that `rili simulate --out RUN_DIR` wrote.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def rewards(run_dir):
    with open(f"{run_dir}/interactions.csv") as f:
        return [float(r["reward"]) for r in csv.DictReader(f)]


def smooth(xs, window=100):
    out, total = [], 0.0
    for i, x in enumerate(xs):
        total += x
        if i >= window:
            total -= xs[i - window]
        out.append(total / min(i + 1, window))
    return out


def main(argv):
    out, runs, refs = argv[0], [], []
    args = iter(argv[1:])
    for a in args:
        if a == "--ref":
            label, value = next(args).split("=", 1)
            refs.append((label, float(value)))
        else:
            label, path = a.split("=", 1)
            runs.append((label, rewards(path)))
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for label, rs in runs:
        ax.plot(range(1, len(rs) + 1), smooth(rs), label=label, linewidth=1.4)
    for label, value in refs:
        ax.axhline(value, linestyle="--", linewidth=0.9, color="grey")
        ax.annotate(label, (0, value), textcoords="offset points", xytext=(4, 3), fontsize=8, color="grey")
    ax.set_xlabel("interaction")
    ax.set_ylabel("reward per interaction (mean of the last 100)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    main(sys.argv[1:])
