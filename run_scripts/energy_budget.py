#!/usr/bin/env python3
"""The fluid's energy budget by group of phases over time windows, from a run's series.

Usage: energy_budget.py OUTDIR [EDGES]
       (python3; EDGES comma-separated window edges in s, default 0,0.5,1,2,4,8,12,16,20)

For each window [a, b): the mean power (mW; in 2D per tank breadth as the series) that each group of
phases puts into the fluid's mechanical energy E = E_k + E_p (the series' de_projection, de_shift,
de_close, de_guard summed over the window's rows and divided by its length), their sum, the change of
E over the window divided by its length (the two agree: the budget closes), and E_k at the window's
end (mJ). Then the same for E_k alone (the dk_* columns): where the kinetic energy, the noise of still
water, comes from and goes. In a tank at rest every positive mean power of E is a numerical source:
viscosity only removes energy.
"""
import csv
import sys

PHASES = ["de_projection", "de_shift", "de_close", "de_guard"]


def main():
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    edges = [float(s) for s in (args[1] if len(args) > 1 else "0,0.5,1,2,4,8,12,16,20").split(",")]
    rows = list(csv.DictReader(open(f"{args[0]}/series.csv")))
    t = [float(r["t"]) for r in rows]
    for label, prefix, e in [
        ("E_k + E_p", "de_", [float(r["kinetic_energy"]) + float(r["potential_energy"]) for r in rows]),
        ("E_k", "dk_", [float(r["kinetic_energy"]) for r in rows]),
    ]:
        print(f"{label}, mean power (mW)")
        table(rows, t, e, edges, [prefix + p[3:] for p in PHASES])


def table(rows, t, e, edges, columns):
    print("window (s)\t" + "\t".join(p[3:] for p in columns) + "\tsum\tdE/dt\tE_k end (mJ)")
    for a, b in zip(edges, edges[1:]):
        idx = [k for k in range(1, len(rows)) if a <= t[k] < b]
        if not idx:
            continue
        span = t[idx[-1]] - t[idx[0] - 1]
        sums = [sum(float(rows[k][p]) for k in idx) for p in columns]
        de = e[idx[-1]] - e[idx[0] - 1]
        ke = float(rows[idx[-1]]["kinetic_energy"])
        cells = [f"{1e3 * s / span:+.4f}" for s in sums]
        print(f"{a:g}-{b:g}\t" + "\t".join(cells) + f"\t{1e3 * sum(sums) / span:+.4f}\t{1e3 * de / span:+.4f}\t{1e3 * ke:.4f}")


if __name__ == "__main__":
    main()
