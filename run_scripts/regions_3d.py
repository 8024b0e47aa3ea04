#!/usr/bin/env python3
"""Where 3D still water moves: per snapshot and region, the fluid's speed and the share of its E_k.

Needs python3 with numpy and h5py. Reads OUTDIR/snapshot_*.h5 of a 3D still-water run in a level, fixed
tank (cases/still_water_3d.toml). The inner walls and the water's top come from the first snapshot's
fluid lattice (extent +- l0/2). Regions, exclusive, in this order (d_s depth below the top, d_x and d_z
the distances to the nearer end wall and front/back wall, d_b the height above the bottom):
  fb_contact:  d_s < 2 l0 and d_z < l0 and d_x >= 3 l0   (the contact line along the front and back walls)
  end_contact: d_s < 2 l0 and d_x < 3 l0                  (the contact line at the end walls)
  top:         d_s < 2 l0                                  (the rest of the top band)
  wall:        d_x < 2 l0 or d_b < 2 l0 or d_z < l0        (the wall layer below the band)
  interior:    the rest
Per region: particle count, rms and largest speed (mm/s), mean vertical velocity (mm/s, + up), the
share flagged free surface and the share of the fluid's E_k (docs/stability.md section 20).

Usage: regions_3d.py OUTDIR [--l0 0.006] [--rho 998]
"""
import argparse
import glob
import sys

import h5py
import numpy as np

REGIONS = ("fb_contact", "end_contact", "top", "wall", "interior")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outdir")
    ap.add_argument("--l0", type=float, default=0.006)
    ap.add_argument("--rho", type=float, default=998.0)
    a = ap.parse_args()
    files = sorted(glob.glob(f"{a.outdir}/snapshot_*.h5"))
    if not files:
        sys.exit(f"{a.outdir}: no snapshot_*.h5")
    l0, box = a.l0, None
    for f in files:
        with h5py.File(f, "r") as h:
            fluid = h["kind"][()] == 0
            x = h["position"][()][fluid]
            v = h["velocity"][()][fluid]
            flag = h["free_surface"][()][fluid]
            t = float(h.attrs["time"])
        if x.shape[1] != 3:
            sys.exit(f"{f}: not a 3D snapshot")
        if box is None:
            box = [(x[:, k].min() - l0 / 2, x[:, k].max() + l0 / 2) for k in range(3)]
        (x0, x1), (y0, ytop), (z0, z1) = box
        ds = ytop - x[:, 1]
        dx = np.minimum(x[:, 0] - x0, x1 - x[:, 0])
        dz = np.minimum(x[:, 2] - z0, z1 - x[:, 2])
        db = x[:, 1] - y0
        region = np.full(len(x), "interior", dtype=object)
        region[(dx < 2 * l0) | (db < 2 * l0) | (dz < l0)] = "wall"
        top = ds < 2 * l0
        region[top] = "top"
        region[top & (dx < 3 * l0)] = "end_contact"
        region[top & (dz < l0) & (dx >= 3 * l0)] = "fb_contact"
        s2 = (v**2).sum(axis=1)
        ek = 0.5 * a.rho * l0**3 * s2
        total = max(ek.sum(), 1e-300)
        parts = [f"t {t:6.2f} s: E_k {ek.sum() * 1e3:.4f} mJ, rms {np.sqrt(s2.mean()) * 1e3:.2f} mm/s"]
        for r in REGIONS:
            m = region == r
            if not m.any():
                continue
            parts.append(
                f"{r} n {m.sum()} rms {np.sqrt(s2[m].mean()) * 1e3:.2f} max {np.sqrt(s2[m].max()) * 1e3:.1f} "
                f"vy {v[m, 1].mean() * 1e3:+.2f} flagged {100 * flag[m].mean():.0f}% E_k {100 * ek[m].sum() / total:.0f}%"
            )
        print(" | ".join(parts))


if __name__ == "__main__":
    main()
