#!/usr/bin/env python3
"""A run's roll against the measured record, window by window, and its time lag.

Usage: roll_vs_record.py OUTDIR... [--record CSV] [--column NAME] [--lag-from T]
       (python3 + numpy; the record cases/data/tc9_a100_water_empty.csv and its roll_water_deg by default)

For each run: the RMS of phi - phi_record (deg) over 0-10, 10-20 and 20-31.5 s with the largest |phi|
of run and record in each, and the lag of the run behind the record (ms, negative when it leads): the
shift s that maximises the mean of phi(t) phi_record(t - s), over the rms of phi_record(t - s), from --lag-from (20 s by default) to the
end, on a 2 ms grid, searched within +-400 ms.
"""
import argparse
import csv
import math

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--record", default="cases/data/tc9_a100_water_empty.csv")
    ap.add_argument("--column", default="roll_water_deg")
    ap.add_argument("--lag-from", type=float, default=20.0)
    a = ap.parse_args()
    rec = np.genfromtxt(a.record, delimiter=",", names=True)
    for out in a.runs:
        with open(f"{out}/series.csv") as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
        t = np.array([float(r["t"]) for r in rows])
        phi = np.degrees([float(r["phi"]) for r in rows])
        e = np.interp(t, rec["t_s"], rec[a.column])
        cells = []
        for lo, hi in [(0, 10), (10, 20), (20, 31.5)]:
            m = (t >= lo) & (t < hi)
            if m.any():
                rms = math.sqrt(((phi[m] - e[m]) ** 2).mean())
                cells.append(f"{lo}-{hi} s: RMS {rms:.2f} (run {abs(phi[m]).max():.2f}, record {abs(e[m]).max():.2f})")
        # run(t) against record(t - lag): the record read up to 0.4 s before the window.
        grid = np.arange(a.lag_from, t[-1], 0.002)
        run = np.interp(grid, t, phi)
        lags = np.arange(-200, 201)
        def score(k):
            ref = np.interp(grid - 0.002 * k, rec["t_s"], rec[a.column])
            return np.mean(run * ref) / math.sqrt(np.mean(ref**2))

        score = [score(k) for k in lags]
        best = lags[int(np.argmax(score))]
        print(f"{out}: " + "; ".join(cells) + f"; lag behind the record from {a.lag_from:g} s: {2 * best} ms")


if __name__ == "__main__":
    main()
