#!/usr/bin/env python3
"""How crowded still water's top layer becomes, per snapshot of a run directory.

Usage: top_layer.py OUTDIR [L0] [LENGTH] [BREADTH]
       (python3 + numpy + h5py; L0 0.004 m, LENGTH 0.9 m and BREADTH 0.062 m by default, the TC9 tank)

The top layer is the fluid within 0.375 l0 of the median height of the highest particle of each
column one l0 wide (in x, and in z in 3D). Printed: its count and the count at t = 0, its mean
in-plane spacing in l0 (length / count in 2D, sqrt(area / count) in 3D; 1 on the start's lattice),
the particles in it now that were not in it at t = 0 and the rows they came from (1 = the row below
the top), its height (l0), and the rms speed (mm/s) of the top layer and of the whole fluid.
"""
import glob
import sys

import h5py
import numpy as np

from surface_flags import columns


def read(name):
    with h5py.File(name) as f:
        fluid = f["kind"][:] == 0
        ids = f["id"][:][fluid]
        x = f["position"][:][fluid]
        v = f["velocity"][:][fluid]
        t = f.attrs["time"]
    order = np.argsort(ids)
    return t, ids[order], x[order], v[order]


def top_layer(x, l0):
    top, _ = columns(x, l0)
    height = np.median(x[top, 1])
    return np.abs(x[:, 1] - height) < 0.375 * l0, height


def main():
    out = sys.argv[1]
    l0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.004
    length = float(sys.argv[3]) if len(sys.argv) > 3 else 0.9
    breadth = float(sys.argv[4]) if len(sys.argv) > 4 else 0.062
    names = sorted(glob.glob(out + "/snapshot_*.h5"))
    if not names:
        sys.exit(f"top_layer.py: no snapshot_*.h5 in {out}")
    _, ids0, x0, _ = read(names[0])
    layer0, h0 = top_layer(x0, l0)
    dim = x0.shape[1]
    print("t\tcount\tcount_0\tspacing_l0\tjoined\tfrom_rows_1,2,3+\theight_l0\trms_top\trms_fluid")
    for name in names:
        t, ids, x, v = read(name)
        if len(ids) != len(ids0) or (ids != ids0).any():
            sys.exit(f"top_layer.py: {name} holds other fluid particles than {names[0]}")
        layer, h = top_layer(x, l0)
        n = layer.sum()
        spacing = length / n if dim == 2 else np.sqrt(length * breadth / n)
        joined = layer & ~layer0
        rows = np.rint((h0 - x0[joined, 1]) / l0).astype(int)
        speed = np.linalg.norm(v, axis=1)
        print(
            f"{t:.2f}\t{n}\t{layer0.sum()}\t{spacing / l0:.3f}\t{joined.sum()}"
            f"\t{(rows == 1).sum()},{(rows == 2).sum()},{(rows >= 3).sum()}\t{h / l0:.2f}"
            f"\t{1e3 * np.sqrt(np.mean(speed[layer] ** 2)):.2f}"
            f"\t{1e3 * np.sqrt(np.mean(speed ** 2)):.2f}"
        )


if __name__ == "__main__":
    main()
