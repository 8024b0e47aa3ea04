#!/usr/bin/env python3
"""Still-water pressure against rho g (h - y), layer by layer, for one HDF5 snapshot: the mean and spread of
the error in units of rho g l0 per layer of thickness l0, the surface flags and the number density. A
uniform offset across the layers is a level (bias) error; a growing spread is noise. Needs numpy and h5py.

Usage: run_scripts/pressure_profile.py SNAPSHOT.h5 LEVEL_M L0_M [RHO G]
"""
import sys
import h5py
import numpy as np

f, level, l0 = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rho = float(sys.argv[4]) if len(sys.argv) > 4 else 998.0
g = float(sys.argv[5]) if len(sys.argv) > 5 else 9.81
h = h5py.File(f, "r")
dim = int(h.attrs["dim"])
pos = h["position"][()].reshape(-1, dim)
fluid = h["kind"][()] == 0
y, p = pos[fluid, 1], h["pressure"][()][fluid]
surf, nd = h["free_surface"][()][fluid], h["number_density"][()][fluid]
deep = y < level - 3 * l0
exact = rho * g * (level - y)
err = p - exact
l2 = np.sqrt((err[deep] ** 2).sum() / (exact[deep] ** 2).sum())
bias = err[deep].mean() / (rho * g * level)
print(f"t = {h.attrs['time']:.4f} s: L2 {100 * l2:.2f}% (deeper than 3 l0), mean error {100 * bias:+.2f}% of rho g h, "
      f"{int(surf.sum())} surface of {int(fluid.sum())}")
print("layer (mm)  | n    | surface | (P - exact) / (rho g l0): mean  std | number density")
for a in np.arange(0.0, level + l0 / 2, l0):
    m = (y >= a) & (y < a + l0)
    if m.any():
        e = err[m] / (rho * g * l0)
        print(f"{1e3 * a:5.1f}-{1e3 * (a + l0):5.1f} | {m.sum():4d} | {int(surf[m].sum()):7d} | {e.mean():+6.3f} {e.std():6.3f} | {nd[m].mean():.3f}")
