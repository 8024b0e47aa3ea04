#!/usr/bin/env python3
"""Where still water's noise sits in one snapshot: by depth, at the front and back walls, and by scale.

Usage: band_profile.py OUTDIR SNAPSHOT [L0]
       (python3 + numpy + h5py; SNAPSHOT the index of OUTDIR/snapshot_NNNNNN.h5, L0 0.006 m by default)

Printed, for the fluid of a 3D run (2D runs skip the wall columns):
- by depth below the highest fluid particle, in bins one l0 deep: the count, the rms speed, and the
  rms of the vertical and breadth components (mm/s);
- the top half-spacing's particles (depth < 0.5 l0) by distance to the nearer front or back wall, in
  bins one l0 wide, more than 3 l0 from the end walls: the count, the share flagged free surface, and
  the rms speed of the flagged and unflagged ones;
- by scale, for depth bands 0-1, 1-3, 3-6 and 6-12 l0: the rms speed, the rms of the mean velocity
  over boxes 10 l0 long in x (the whole breadth and band: standing waves) and of what is left
  (the particle scale).
"""
import sys

import h5py
import numpy as np


def rms(v):
    """rms magnitude in mm/s of an (n, 3) or (n,) array; '-' for none."""
    if len(v) == 0:
        return "-"
    v = np.asarray(v)
    s2 = (v**2).sum(axis=1) if v.ndim == 2 else v**2
    return f"{1e3 * np.sqrt(s2.mean()):.2f}"


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, snap = sys.argv[1], int(sys.argv[2])
    l0 = float(sys.argv[3]) if len(sys.argv) > 3 else 0.006
    with h5py.File(f"{out}/snapshot_{snap:06d}.h5") as f:
        fluid = f["kind"][:] == 0
        x, y, z = f["position"][:][fluid].T
        u = f["velocity"][:][fluid]
        flag = f["free_surface"][:][fluid].astype(bool)
        t, dim = f.attrs["time"], int(f.attrs["dim"])
    depth = (y.max() - y) / l0
    print(f"# {out}, t = {t:.3f} s, {len(x)} fluid")
    print("depth_l0\tcount\trms\trms_v\trms_breadth")
    for a in range(int(depth.max()) + 1):
        m = (depth >= a) & (depth < a + 1)
        if m.any():
            print(f"{a}-{a + 1}\t{m.sum()}\t{rms(u[m])}\t{rms(u[m, 1])}\t{rms(u[m, 2])}")
    if dim == 3:
        from_end = np.minimum(x - x.min(), x.max() - x) / l0
        from_side = np.minimum(z - z.min(), z.max() - z) / l0
        top = (depth < 0.5) & (from_end > 3)
        print("top_from_side_wall_l0\tcount\tflagged\trms_flagged\trms_unflagged")
        for a in range(int(from_side.max()) + 1):
            m = top & (from_side >= a) & (from_side < a + 1)
            if m.any():
                print(f"{a}-{a + 1}\t{m.sum()}\t{flag[m].mean():.2f}\t{rms(u[m & flag])}\t{rms(u[m & ~flag])}")
    print("depth_l0\trms\tbox_means_10l0\tparticle_scale")
    for lo, hi in [(0, 1), (1, 3), (3, 6), (6, 12)]:
        m = (depth >= lo) & (depth < hi)
        if not m.any():
            continue
        key = np.floor(x[m] / (10 * l0)).astype(int)
        key -= key.min()
        count = np.bincount(key)
        mean = np.stack([np.bincount(key, weights=u[m, c]) / np.maximum(count, 1) for c in range(3)], axis=1)
        print(f"{lo}-{hi}\t{rms(u[m])}\t{rms(mean[key])}\t{rms(u[m] - mean[key])}")


if __name__ == "__main__":
    main()
