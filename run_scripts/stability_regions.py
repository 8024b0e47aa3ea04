#!/usr/bin/env python3
"""Where does still water get noisy?  Per-region speed, pressure error and surface flags from snapshots.

Needs python3 with numpy and h5py (`pip install numpy h5py`).  Reads OUTDIR/snapshot_*.h5 of a run of a
still-water case in a level, fixed tank (cases/hydrostatic_2d.toml, or hydrostatic_3d.toml: z is ignored
for the regions, the x spectrum averages over z).

The tank's inner surfaces and the water level come from the first snapshot's fluid lattice (extent +- l0/2).
Regions, exclusive, in this order (d_s = depth below the level, d_x = distance to the nearer end wall,
d_b = height above the bottom):
  contact:  d_s < 3 l0 and d_x < 3 l0      (free surface meets an end wall)
  surface:  d_s < 2 l0
  wall:     d_x < 2 l0 or d_b < 2 l0       (wall layer, bottom corners included)
  interior: the rest
Per snapshot and region: rms and max speed (m/s), rms pressure error (P - rho g d_s) / (rho g h) in %.
"wrong" counts fluid particles flagged free surface deeper than 2.5 l0 below the level (an interior
particle flagged by mistake: its pressure is then forced to the surface value); "missed" counts x-bins
(width l0) whose highest fluid particle is not flagged (a surface particle that solves the PPE instead).
The spectrum: the band's vertical velocity (or pressure error) averaged in x-bins of width l0, FFT along x;
the shares of the variance at wavelengths below 4 l0, 4-16 l0, 16-64 l0 and above 64 l0, and the peak
wavelength, in l0.

Usage: stability_regions.py OUTDIR [--l0 0.004] [--rho 998] [--g 9.81] [--every 1] [--spectrum]
                                   [--csv FILE] [--geometry-from RUNDIR]
"""
import argparse
import glob
import os
import sys

import h5py
import numpy as np

REGIONS = ("contact", "surface", "wall", "interior")


def load(path):
    with h5py.File(path, "r") as h:
        d = {k: h[k][()] for k in h.keys()}
        d["t"] = float(h.attrs["time"])
    return d


def geometry(first, l0):
    f = first["kind"] == 0
    p = first["position"][f]
    return {
        "xl": p[:, 0].min() - 0.5 * l0,
        "xr": p[:, 0].max() + 0.5 * l0,
        "yb": p[:, 1].min() - 0.5 * l0,
        "level": p[:, 1].max() + 0.5 * l0,
    }


def classify(pos, geo, l0):
    ds = geo["level"] - pos[:, 1]
    dx = np.minimum(pos[:, 0] - geo["xl"], geo["xr"] - pos[:, 0])
    db = pos[:, 1] - geo["yb"]
    region = np.full(len(pos), 3)
    region[(dx < 2 * l0) | (db < 2 * l0)] = 2
    region[ds < 2 * l0] = 1
    region[(ds < 3 * l0) & (dx < 3 * l0)] = 0
    return region, ds


def band_spectrum(x, v, geo, l0):
    """Shares of the variance of the x-binned field by wavelength band, and the peak wavelength (l0)."""
    nb = int(round((geo["xr"] - geo["xl"]) / l0))
    k = np.clip(((x - geo["xl"]) / l0).astype(int), 0, nb - 1)
    s = np.bincount(k, weights=v, minlength=nb)
    c = np.bincount(k, minlength=nb)
    m = np.where(c > 0, s / np.maximum(c, 1), 0.0)
    m = m - m.mean()
    spec = np.abs(np.fft.rfft(m)) ** 2
    spec[0] = 0.0
    wl = np.full(len(spec), np.inf)
    wl[1:] = nb / np.arange(1, len(spec))  # in l0
    tot = spec.sum()
    if tot == 0.0:
        return [0.0] * 4, 0.0
    bands = [(0, 4), (4, 16), (16, 64), (64, np.inf)]
    shares = [spec[(wl >= a) & (wl < b)].sum() / tot for a, b in bands]
    return shares, wl[int(np.argmax(spec))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir")
    ap.add_argument("--l0", type=float, default=0.004)
    ap.add_argument("--rho", type=float, default=998.0)
    ap.add_argument("--g", type=float, default=9.81)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--spectrum", action="store_true")
    ap.add_argument("--csv")
    ap.add_argument("--geometry-from", help="take the tank and level from this run's first snapshot (restarts)")
    a = ap.parse_args()
    files = sorted(glob.glob(os.path.join(a.outdir, "snapshot_*.h5")))
    if not files:
        sys.exit(f"no snapshot_*.h5 in {a.outdir}")
    first = load(files[0])
    if a.geometry_from:
        first = load(sorted(glob.glob(os.path.join(a.geometry_from, "snapshot_*.h5")))[0])
    geo = geometry(first, a.l0)
    h = geo["level"] - geo["yb"]
    rgh = a.rho * a.g * h
    l0 = a.l0
    head = ["t", "n_surf", "wrong", "missed"]
    for r in REGIONS:
        head += [f"rms_{r}", f"max_{r}", f"perr_{r}"]
    head += ["rms_fluid"]
    if a.spectrum:
        head += ["vy_lt4", "vy_4_16", "vy_16_64", "vy_gt64", "vy_peak", "pe_lt4", "pe_4_16", "pe_16_64",
                 "pe_gt64", "pe_peak"]
    rows = []
    for fn in files[:: a.every]:
        d = load(fn)
        f = d["kind"] == 0
        pos, vel, pr = d["position"][f], d["velocity"][f], d["pressure"][f]
        fs = d["free_surface"][f].astype(bool)
        region, ds = classify(pos, geo, l0)
        speed = np.linalg.norm(vel, axis=1)
        perr = (pr - a.rho * a.g * np.maximum(ds, 0.0)) / rgh * 100.0
        # The highest fluid particle of each x-bin of width l0 belongs to the surface: unflagged, it is missed.
        nb = int(round((geo["xr"] - geo["xl"]) / l0))
        kb = np.clip(((pos[:, 0] - geo["xl"]) / l0).astype(int), 0, nb - 1)
        top = np.full(nb, -1)
        order = np.lexsort((pos[:, 1], kb))
        top[kb[order]] = order  # the last write per bin is its highest particle
        top = top[top >= 0]
        row = [d["t"], int(fs.sum()), int((fs & (ds > 2.5 * l0)).sum()), int((~fs[top]).sum())]
        for r in range(4):
            m = region == r
            if m.any():
                row += [np.sqrt(np.mean(speed[m] ** 2)), speed[m].max(), np.sqrt(np.mean(perr[m] ** 2))]
            else:
                row += [0.0, 0.0, 0.0]
        row += [np.sqrt(np.mean(speed ** 2))]
        if a.spectrum:
            sb = ds < 2 * l0
            sh, pk = band_spectrum(pos[sb, 0], vel[sb, 1], geo, l0)
            mid = (ds > 0.3 * h) & (ds < 0.7 * h)
            sh2, pk2 = band_spectrum(pos[mid, 0], perr[mid], geo, l0)
            row += sh + [pk] + sh2 + [pk2]
        rows.append(row)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
    print(f"# {a.outdir}: level {geo['level']:.4f} m, depth {h:.4f} m, {int((first['kind'] == 0).sum())} fluid")
    print("\t".join(head))
    for row in rows:
        print("\t".join(fmt(v) for v in row))
    if a.csv:
        with open(a.csv, "w") as out:
            out.write(",".join(head) + "\n")
            for row in rows:
                out.write(",".join(fmt(v) for v in row) + "\n")


if __name__ == "__main__":
    main()
