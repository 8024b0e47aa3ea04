#!/usr/bin/env python3
"""How much of still water's top layer the free-surface test flags, per snapshot of a run directory.

Usage: surface_flags.py OUTDIR [L0]   (python3 + numpy + h5py; L0 defaults to 0.004 m)

The fluid is cut into vertical columns one l0 wide (in x, and in z in 3D). In each column the highest
particle is the top one and the next the second. Printed: the share of top and second particles that
carry the free-surface flag, all flags, the top particles' mean height (l0) and the mean gap between the
top and second particles (l0; 1 on the square lattice, less where the rows interleave).
"""
import glob
import sys

import h5py
import numpy as np


def columns(x, l0):
    """Indices of each column's highest and second-highest particle (columns one l0 wide in x, and z in 3D)."""
    ix = (x[:, 0] / l0).astype(int)
    iz = (x[:, 2] / l0).astype(int) if x.shape[1] > 2 else np.zeros(len(x), int)
    key = ix * 100000 + iz
    order = np.lexsort((-x[:, 1], key))
    k = key[order]
    first = np.r_[True, k[1:] != k[:-1]]
    second = np.r_[False, first[:-1]] & ~first
    return order[first], order[second]


def main():
    out = sys.argv[1]
    l0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.004
    print("t\tcolumns\ttop_flagged\tsecond_flagged\tall_flags\ttop_height_l0\tgap_l0")
    for name in sorted(glob.glob(out + "/snapshot_*.h5"))[1:]:
        with h5py.File(name) as f:
            fluid = f["kind"][:] == 0
            x = f["position"][:][fluid]
            flag = f["free_surface"][:][fluid].astype(bool)
            t = f.attrs["time"]
        top, sec = columns(x, l0)
        print(
            f"{t:.3f}\t{len(top)}\t{flag[top].mean():.3f}\t{flag[sec].mean():.3f}\t{flag.sum()}"
            f"\t{x[top, 1].mean() / l0:.2f}\t{(x[top, 1].mean() - x[sec, 1].mean()) / l0:.2f}"
        )


if __name__ == "__main__":
    main()
