#!/usr/bin/env python3
"""Still water, row by row above the bottom: is the particles' velocity their motion?

Needs python3 with numpy and h5py. Reads OUTDIR/snapshot_*.h5 of a still-water run in a level tank
(cases/still_water_2d.toml or hydrostatic_*.toml). Rows are bins of height l0 above the inner bottom
(from the first snapshot's lattice, bottom - l0/2), away from the end walls by more than 4 l0.
For each row, over the snapshots from --from on:
  height  mean height above the bottom, in l0 (the lattice puts row k at k + 0.5);
  vy      mean vertical velocity, mm/s;
  rms     rms speed, mm/s;
  drift   mean vertical displacement rate of the row's particles between the first and the last of
          those snapshots (by id), mm/s. A row whose vy is far from its drift carries a velocity that
          does not move it: something else (the shift) takes the displacement back each step.

Usage: bottom_rows.py OUTDIR [--l0 0.004] [--from 0.0] [--rows 6]
"""
import argparse
import glob
import os
import sys

import h5py
import numpy as np


def load(path):
    with h5py.File(path, "r") as h:
        f = h["kind"][()] == 0
        return {
            "t": float(h.attrs["time"]),
            "id": h["id"][()][f],
            "pos": h["position"][()][f],
            "vel": h["velocity"][()][f],
        }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir")
    ap.add_argument("--l0", type=float, default=0.004)
    ap.add_argument("--from", dest="t_from", type=float, default=0.0)
    ap.add_argument("--rows", type=int, default=6)
    a = ap.parse_args()
    files = sorted(glob.glob(os.path.join(a.outdir, "snapshot_*.h5")))
    if len(files) < 2:
        sys.exit(f"{a.outdir}: fewer than two snapshots")
    l0 = a.l0
    first = load(files[0])
    p0 = first["pos"]
    yb = p0[:, 1].min() - 0.5 * l0
    xl, xr = p0[:, 0].min() - 0.5 * l0, p0[:, 0].max() + 0.5 * l0
    snaps = [s for s in map(load, files) if s["t"] >= a.t_from - 1e-9]
    if len(snaps) < 2:
        sys.exit(f"{a.outdir}: fewer than two snapshots from t = {a.t_from}")
    acc = np.zeros((a.rows, 4))  # sum height, sum vy, sum |u|^2, count
    for s in snaps:
        p, v = s["pos"], s["vel"]
        inner = (p[:, 0] - xl > 4 * l0) & (xr - p[:, 0] > 4 * l0)
        row = np.floor((p[:, 1] - yb) / l0).astype(int)
        for r in range(a.rows):
            m = inner & (row == r)
            acc[r] += [((p[m, 1] - yb) / l0).sum(), v[m, 1].sum(), (v[m] ** 2).sum(), m.sum()]
    s0, s1 = snaps[0], snaps[-1]
    pos1 = dict(zip(s1["id"], s1["pos"][:, 1]))
    span = s1["t"] - s0["t"]
    inner0 = (s0["pos"][:, 0] - xl > 4 * l0) & (xr - s0["pos"][:, 0] > 4 * l0)
    row0 = np.floor((s0["pos"][:, 1] - yb) / l0).astype(int)
    print(f"# {a.outdir}: {len(snaps)} snapshots over t = {s0['t']:.3f}-{s1['t']:.3f} s, rows away from the end walls")
    print("row\theight_l0\tvy_mm_s\trms_mm_s\tdrift_mm_s\tparticles")
    for r in range(a.rows):
        h, vy, v2, n = acc[r]
        if n == 0:
            continue
        ids = s0["id"][inner0 & (row0 == r)]
        ys = s0["pos"][inner0 & (row0 == r), 1]
        moved = [pos1[i] - y for i, y in zip(ids, ys) if i in pos1]
        drift = 1e3 * np.mean(moved) / span if moved and span > 0 else float("nan")
        print(f"{r}\t{h / n:.3f}\t{1e3 * vy / n:.2f}\t{1e3 * np.sqrt(v2 / n):.2f}\t{drift:.2f}\t{n / len(snaps):.0f}")


if __name__ == "__main__":
    main()
