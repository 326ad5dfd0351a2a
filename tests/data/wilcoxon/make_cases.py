"""Reference cases for rili's Wilcoxon signed-rank test, computed with SciPy.

Run from this directory with `python3 make_cases.py`; it rewrites case_NN.csv (header `x,y`)
and expected.json. The committed files were made with SciPy 1.17.1 and NumPy 2.4.6
(the versions are also recorded in expected.json).

SciPy's defaults are two-sided, zero_method="wilcox", correction=False, method="auto". In
SciPy 1.17, "auto" uses the exact null distribution when n <= 50 and there are no ties and no
zeros, a permutation test when there are ties or zeros and n <= 13, and the normal
approximation otherwise. rili reports both numbers, so each is taken from the matching
explicit method rather than from "auto":

- p_approx and z from method="asymptotic" (z is `res.zstatistic`, SciPy's -|Z|);
- p_exact from method="exact", only when n <= 50 with no ties and no zeros, else null;
- w_plus and w_minus from scipy.stats.rankdata of |d| over the non-zero differences.
"""

import json
import sys

import numpy as np
import scipy
from scipy import stats

SEED = 20240611
rng = np.random.default_rng(SEED)


def continuous(n, shift, scale=1.0):
    """x ~ N(10, 2), y = x - shift + N(0, scale), rounded to 9 decimals (no ties expected)."""
    x = rng.normal(10.0, 2.0, n)
    y = x - shift + rng.normal(0.0, scale, n)
    return np.round(x, 9), np.round(y, 9)


def halves(n, shift, scale=1.5, zeros=False):
    """Multiples of 0.5, so that differences are exact and tie often; zero differences are
    moved to -0.5 unless `zeros`."""
    x = np.round(rng.normal(10.0, 2.0, n) * 2.0) / 2.0
    y = np.round((x - shift + rng.normal(0.0, scale, n)) * 2.0) / 2.0
    if not zeros:
        y[x == y] += 0.5
    return x, y


def with_zeros(n, shift, zeros):
    """Continuous data where `zeros` pairs have y == x."""
    x, y = continuous(n, shift)
    idx = rng.choice(n, zeros, replace=False)
    y[idx] = x[idx]
    return x, y


def one_sided(n, sign):
    """Every difference has the given sign (sign * |N(1, 0.5)| + 0.01)."""
    x = np.round(rng.normal(10.0, 2.0, n), 6)
    y = np.round(x - sign * (np.abs(rng.normal(1.0, 0.5, n)) + 0.01), 6)
    return x, y


# (description, (x, y), ties expected, zero differences expected)
CASES = [
    ("n = 5, no ties: exact p", continuous(5, 0.8), False, False),
    ("n = 8, no ties: exact p", continuous(8, 0.3), False, False),
    ("n = 10, no ties: exact p", continuous(10, 0.6), False, False),
    ("n = 20, no ties: exact p", continuous(20, 0.4), False, False),
    ("n = 50, no ties: exact p (the largest exact n)", continuous(50, 0.3), False, False),
    ("n = 51, no ties: normal approximation only", continuous(51, 0.3), False, False),
    ("n = 200, no ties: normal approximation only", continuous(200, 0.15), False, False),
    ("n = 30 in steps of 0.5: ties, no zeros", halves(30, 0.5), True, False),
    ("n = 12 in steps of 0.5: ties in a small sample", halves(12, 0.8), True, False),
    ("25 pairs, 4 of them zero differences", with_zeros(25, 0.5, 4), False, True),
    ("40 pairs in steps of 0.5: ties and zero differences",
     halves(40, 0.3, scale=1.0, zeros=True), True, True),
    ("n = 12, all differences positive: exact p = 2 / 2^12", one_sided(12, +1), False, False),
    ("n = 15, all differences negative", one_sided(15, -1), False, False),
    ("n = 400, all differences negative: p far in the tail", one_sided(400, -1), False, False),
    ("n = 1: the smallest test", continuous(1, 1.0), False, False),
    ("n = 2000, no ties: normal approximation", continuous(2000, 0.05), False, False),
]


def expected(x, y):
    d = x - y
    nz = d[d != 0]
    n = len(nz)
    ranks = stats.rankdata(np.abs(nz))
    ties = len(np.unique(np.abs(nz))) < n
    zeros = n < len(d)
    w_plus = float(ranks[nz > 0].sum())
    w_minus = float(ranks[nz < 0].sum())

    approx = stats.wilcoxon(x, y, method="asymptotic")
    assert float(approx.statistic) == min(w_plus, w_minus)
    p_exact = None
    if n <= 50 and not ties and not zeros:
        exact = stats.wilcoxon(x, y, method="exact")
        assert float(exact.statistic) == min(w_plus, w_minus)
        p_exact = float(exact.pvalue)
        # SciPy's own default agrees with the explicit exact method here.
        assert float(stats.wilcoxon(x, y).pvalue) == p_exact
    return {
        "pairs": len(d),
        "n": n,
        "ties": bool(ties),
        "zeros": int(len(d) - n),
        "w_plus": w_plus,
        "w_minus": w_minus,
        "statistic": float(approx.statistic),
        "z": float(approx.zstatistic),
        "p_approx": float(approx.pvalue),
        "p_exact": p_exact,
    }


def main():
    cases = []
    for i, (description, (x, y), ties, zeros) in enumerate(CASES, start=1):
        name = f"case_{i:02}.csv"
        with open(name, "w") as f:
            f.write("x,y\n")
            for a, b in zip(x, y):
                f.write(f"{float(a)!r},{float(b)!r}\n")
        # Read back what was written, so the expectations are of the file's numbers.
        data = np.loadtxt(name, delimiter=",", skiprows=1, ndmin=2)
        case = {"file": name, "description": description}
        case.update(expected(data[:, 0], data[:, 1]))
        assert case["ties"] == ties and (case["zeros"] > 0) == zeros, (name, case)
        cases.append(case)
        print(f"{name}: {description}: n = {case['n']}, p_approx = {case['p_approx']:.3e}, "
              f"p_exact = {case['p_exact']}", file=sys.stderr)

    out = {
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "call": "scipy.stats.wilcoxon(x, y) defaults: two-sided, zero_method='wilcox', "
                "correction=False; p_approx and z from method='asymptotic', "
                "p_exact from method='exact'",
        "cases": cases,
    }
    with open("expected.json", "w") as f:
        json.dump(out, f, indent=2)
        f.write("\n")


if __name__ == "__main__":
    main()
