#!/usr/bin/env python3
"""The whole fluid's rms speed at given times, from runs' series (no snapshots needed).

Usage: series_rms.py TIMES L0 OUTDIR... [--breadth B]
       (python3; TIMES comma-separated in s; the particle volume is l0^3, or l0^2 B with --breadth B for
       a 2D run, B the tank's breadth in m)

rms = sqrt(2 KE / (n_fluid rho V)) with the series' kinetic_energy, n_fluid and rho = 998 kg/m^3: the
whole-fluid rms speed that stability_regions.py takes from the snapshots, at every series row. Prints
one line per run (mm/s, '-' past its end) and the run's last time.
"""
import csv
import math
import sys


def main():
    args = sys.argv[1:]
    breadth = None
    if "--breadth" in args:
        k = args.index("--breadth")
        breadth = float(args[k + 1])
        del args[k : k + 2]
    if len(args) < 3:
        sys.exit(__doc__)
    times = [float(s) for s in args[0].split(",")]
    l0 = float(args[1])
    volume = l0**2 * breadth if breadth else l0**3
    print("run\t" + "\t".join(f"{t:g}" for t in times) + "\tt_end")
    for out in args[2:]:
        with open(f"{out}/series.csv") as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
        if not rows:
            print(out + "\t" + "\t".join("-" for _ in times) + "\t-")
            continue
        cells = []
        for t in times:
            r = min(rows, key=lambda r: abs(float(r["t"]) - t))
            if abs(float(r["t"]) - t) > 0.05:
                cells.append("-")
                continue
            mass = int(r["n_fluid"]) * 998.0 * volume
            cells.append(f"{1e3 * math.sqrt(2 * float(r['kinetic_energy']) / mass):.2f}")
        print(out + "\t" + "\t".join(cells) + f"\t{float(rows[-1]['t']):.2f}")


if __name__ == "__main__":
    main()
