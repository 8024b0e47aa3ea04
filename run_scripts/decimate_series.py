#!/usr/bin/env python3
"""A run's series.csv decimated to one row per interval (default 10 ms), with every column: the first
row at or after each multiple of the interval, its values to 8 significant digits. A "# status" line (a run that stopped) is kept at the end.

    run_scripts/decimate_series.py RUN/series.csv OUT.csv [--every 0.01]
"""
import argparse


def short(v):
    try:
        return f"{float(v):.8g}"
    except ValueError:
        return v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("series")
    ap.add_argument("out")
    ap.add_argument("--every", type=float, default=0.01)
    a = ap.parse_args()
    kept, status, next_t = 0, [], 0.0
    with open(a.series) as f, open(a.out, "w") as o:
        o.write(f.readline())
        for line in f:
            if line.startswith("#"):
                status.append(line)
                continue
            t = float(line.split(",", 1)[0])
            if t >= next_t - 1e-9:
                o.write(",".join(short(v) for v in line.rstrip("\n").split(",")) + "\n")
                kept += 1
                next_t = (int(t / a.every + 1e-6) + 1) * a.every
        o.writelines(status)
    print(f"{a.out}: {kept} rows")


if __name__ == "__main__":
    main()
