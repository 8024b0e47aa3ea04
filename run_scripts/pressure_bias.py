#!/usr/bin/env python3
"""Still-water pressure error split into its mean and its spread, per snapshot of a run directory.

Usage: pressure_bias.py OUTDIR [L0]   (python3 + numpy + h5py; L0 defaults to 0.004 m)

For fluid particles deeper than 3 l0 below the level (the first snapshot's top particle + l0/2), the error
e = (P - rho g (level - y)) / (rho g h) in %: "bias" is its mean, "sd" its standard deviation (their
quadrature sum is the L2 error stability_regions.py reports), "top" the top particle's rise in mm. A bias
of about -0.5 l0/h is the surface particles' P = 0 at their centres rather than l0/2 above.
"""
import glob
import sys

import h5py
import numpy as np

RHO, G = 998.0, 9.81


def main():
    out = sys.argv[1]
    l0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.004
    files = sorted(glob.glob(out + "/snapshot_*.h5"))
    with h5py.File(files[0]) as f0:
        fluid = f0["kind"][:] == 0
        y0 = f0["position"][:][fluid][:, 1]
    level = y0.max() + 0.5 * l0
    h = level - (y0.min() - 0.5 * l0)
    print("snapshot\tt_index\tbias_%\tsd_%\tl2_%\ttop_rise_mm")
    for k, name in enumerate(files[1:], start=1):
        with h5py.File(name) as f:
            fluid = f["kind"][:] == 0
            y = f["position"][:][fluid][:, 1]
            p = f["pressure"][:][fluid]
        deep = (level - y) > 3 * l0
        e = (p[deep] - RHO * G * (level - y[deep])) / (RHO * G * h) * 100
        rise = 1000 * (y.max() + 0.5 * l0 - level)
        print(f"{name}\t{k}\t{e.mean():+.2f}\t{e.std():.2f}\t{np.sqrt((e**2).mean()):.2f}\t{rise:+.2f}")


if __name__ == "__main__":
    main()
