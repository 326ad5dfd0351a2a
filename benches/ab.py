#!/usr/bin/env python3
"""Interleaved A/B runs of `rili bench update` for several builds of rili.

Each round runs every build once per method, in turn, so that a busy spell on this shared
machine hits all builds alike. Prints a Markdown table of the median over rounds of each
run's median milliseconds per update, and each build's ratio to the first one, and (for builds
that report it) the median of the runs' one-thread matrix product rates.

    python3 benches/ab.py --rounds 5 --iters 100 \\
        before=/tmp/rili-before after=target/release/rili [ENV=VALUE ...]

`--warmup N` gives every build N untimed updates first, to time trained networks rather than
fresh ones (see the README on subnormal floats).

A build is `label=path`; `label=path@VAR=value,--flag=value` runs it with extra environment
variables and extra `bench update` arguments.
"""

import argparse
import json
import os
import statistics
import subprocess


def run(path, env, args, method, bench_env, iters, warmup):
    extra = [] if warmup is None else ["--warmup", str(warmup)]
    out = subprocess.run(
        [path, "bench", "update", "--method", method, "--env", bench_env, "--iters", str(iters)]
        + extra
        + args,
        check=True,
        capture_output=True,
        text=True,
        env=env,
    ).stdout
    report = json.loads(out.strip().splitlines()[-1])
    return report["ms_per_update"], report.get("matmul_gflops")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("builds", nargs="+", help="label=path[@VAR=value,...]")
    ap.add_argument("--methods", default="rili,lili,sac")
    ap.add_argument("--env", default="circle")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument(
        "--warmup",
        type=int,
        help="untimed updates before the timed ones (builds without `--warmup` do 10)",
    )
    args = ap.parse_args()

    builds = []
    for b in args.builds:
        label, rest = b.split("=", 1)
        path, _, extra = rest.partition("@")
        env, flags = dict(os.environ), []
        for kv in filter(None, extra.split(",")):
            if kv.startswith("--"):
                flags.append(kv)
                continue
            k, v = kv.split("=", 1)
            env[k] = v
        builds.append((label, path, env, flags))
    methods = args.methods.split(",")

    times = {(label, m): [] for label, *_ in builds for m in methods}
    rates = {label: [] for label, *_ in builds}
    for r in range(args.rounds):
        for m in methods:
            for label, path, env, extra_args in builds:
                t, gflops = run(path, env, extra_args, m, args.env, args.iters, args.warmup)
                times[(label, m)].append(t)
                if gflops is not None:
                    rates[label].append(gflops)
                print(f"round {r + 1} {m} {label}: {t:.2f} ms", flush=True)

    base = builds[0][0]
    print()
    print("| method | " + " | ".join(label for label, *_ in builds) + " |")
    print("|---|" + "---|" * len(builds))
    for m in methods:
        b = statistics.median(times[(base, m)])
        cells = []
        for label, *_ in builds:
            t = statistics.median(times[(label, m)])
            cells.append(f"{t:.1f} ms" + ("" if label == base else f" ({b / t:.2f}×)"))
        print(f"| {m} | " + " | ".join(cells) + " |")
    if any(rates.values()):
        # Builds from before `matmul_gflops` was reported have no rate.
        cells = [f"{statistics.median(rates[label]):.0f}" if rates[label] else "–" for label, *_ in builds]
        print("| matrix product, GFLOP/s (median of runs) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
