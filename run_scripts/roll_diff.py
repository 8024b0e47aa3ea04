#!/usr/bin/env python3
"""Roll difference between two runs whose steps differ (CFL step, tolerance): both series' phi (and the
fluid moment q_fluid) are interpolated linearly onto a common 1 ms grid over the time both cover. The
fluid moment carries impulsive spikes from single particles, so it is compared after a 20 ms box
average (`--smooth`).
Prints the RMS and largest |phi_a - phi_b| in degrees, the same for q_fluid in N m, and each run's RMS
roll, so a difference can be read against the size of the signal.

    run_scripts/roll_diff.py A/series.csv B/series.csv [--from T0]
"""
import argparse
import csv
import math


def load(path):
    t, phi, q = [], [], []
    with open(path) as f:
        # A run that stopped ends its series with a "# status" line.
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            t.append(float(row["t"]))
            phi.append(math.degrees(float(row["phi"])))
            q.append(float(row["q_fluid"]))
    return t, phi, q


def interp(ts, xs, t):
    """Linear interpolation of the samples (ts, xs) at the sorted times t."""
    out, k = [], 0
    for tt in t:
        while k + 1 < len(ts) - 1 and ts[k + 1] < tt:
            k += 1
        t0, t1 = ts[k], ts[k + 1]
        w = 0.0 if t1 == t0 else (tt - t0) / (t1 - t0)
        out.append(xs[k] + w * (xs[k + 1] - xs[k]))
    return out


def box(x, w):
    """Centred moving average over w + 1 samples (shorter at the ends)."""
    if w < 1:
        return x
    c = [0.0]
    for v in x:
        c.append(c[-1] + v)
    h = w // 2
    return [(c[min(len(x), i + h + 1)] - c[max(0, i - h)]) / (min(len(x), i + h + 1) - max(0, i - h)) for i in range(len(x))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--smooth", type=float, default=0.02, help="box average of q_fluid, s")
    args = ap.parse_args()
    ta, pa, qa = load(args.a)
    tb, pb, qb = load(args.b)
    lo, hi = max(ta[0], tb[0], args.t0), min(ta[-1], tb[-1])
    n = int((hi - lo) / 1e-3)
    if n < 2:
        raise SystemExit(f"the runs share less than 2 ms ({lo}..{hi} s)")
    grid = [lo + i * 1e-3 for i in range(n + 1)]
    for name, xa, xb, unit in (("phi", pa, pb, "deg"), ("q_fluid", qa, qb, "N m")):
        ya, yb = interp(ta, xa, grid), interp(tb, xb, grid)
        if name == "q_fluid":
            ya, yb = box(ya, int(args.smooth / 1e-3)), box(yb, int(args.smooth / 1e-3))
        d = [u - v for u, v in zip(ya, yb)]
        rms = math.sqrt(sum(x * x for x in d) / len(d))
        big = max(range(len(d)), key=lambda i: abs(d[i]))
        size = math.sqrt(sum(x * x for x in ya) / len(ya))
        print(
            f"{name}: {lo:.3f}..{hi:.3f} s, RMS difference {rms:.4g} {unit}, largest {d[big]:+.4g} {unit} "
            f"at t = {grid[big]:.3f} s; RMS of A {size:.4g} {unit} ({100 * rms / size:.3g}% of it)"
        )


if __name__ == "__main__":
    main()
