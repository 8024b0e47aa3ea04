#!/usr/bin/env python3
"""The pressure gradient on the top row beside a front wall, split by the kind of neighbour.

Needs python3 with numpy and h5py. Reads one snapshot of a 3D still-water run (cases/still_water_3d.toml
or the TC9 tank at rest) and recomputes, for the top-row fluid particles in the wall column (z < l0), in
the next column (l0 < z < 2 l0) and in the middle of the breadth, 0.3 < x < 0.6 m, the corrected gradient
C_i sum_j (P_j - P_base) r_ij W / r_ij^2 of docs/method.md ("Corrected gradient") over the neighbours
within re, split into the fluid's pairs, the wetted walls' (P > 0) and the dry walls' (P = 0), in units
of rho g (hydrostatic balance: y = -1, x = z = 0). P_base is P_min over the fluid (the P_min form beside
the surface) or, with --exact, P_i (`gradient = "corrected"`); --no-dry leaves the walls at P = 0 out,
as `dry_walls = "air"` does. Also prints the mean pressure by row and column beside the wall.

Usage: contact_gradient.py SNAPSHOT [--l0 0.006] [--re 3.1] [--exact] [--no-dry] [--top Y] [--z0 Z]
       (--top: the water's top in m, by default the lattice row above the highest fluid particle;
        --z0: the front wall's inner surface, 0 in the tank frame)
"""
import argparse

import h5py
import numpy as np


def kernel(r, re):
    return np.where(r < re, re / np.maximum(r, 1e-12) - 1.0, 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("snapshot")
    ap.add_argument("--l0", type=float, default=0.006)
    ap.add_argument("--re", type=float, default=3.1)
    ap.add_argument("--exact", action="store_true")
    ap.add_argument("--no-dry", action="store_true")
    ap.add_argument("--top", type=float)
    ap.add_argument("--z0", type=float, default=0.0)
    a = ap.parse_args()
    l0, re, rg = a.l0, a.re * a.l0, 998.0 * 9.81
    with h5py.File(a.snapshot, "r") as h:
        kind, x, p = h["kind"][()], h["position"][()], h["pressure"][()]
        t = float(h.attrs["time"])
    fluid = kind == 0
    top = a.top if a.top is not None else (round(x[fluid, 1].max() / l0 - 0.5) + 1) * l0
    print(f"t = {t:.3f} s, water's top {top * 1e3:.1f} mm")

    def split(i):
        d = np.linalg.norm(x - x[i], axis=1)
        js = np.where((d < re) & (d > 0))[0]
        if a.no_dry:
            js = js[~((kind[js] != 0) & (p[js] <= 0))]
        r = x[js] - x[i]
        dj = np.linalg.norm(r, axis=1)
        w = kernel(dj, re) / dj**2
        base = p[i] if a.exact else min(p[i], p[js][kind[js] == 0].min())
        terms = (p[js] - base)[:, None] * r * w[:, None]
        c = np.linalg.inv((r[:, :, None] * r[:, None, :] * w[:, None, None]).sum(axis=0))
        groups = {"fluid": kind[js] == 0, "wet wall": (kind[js] != 0) & (p[js] > 0), "dry wall": (kind[js] != 0) & (p[js] <= 0)}
        return {g: c @ terms[m].sum(axis=0) / rg for g, m in groups.items()}, c @ terms.sum(axis=0) / rg

    band = (x[:, 0] > 0.3) & (x[:, 0] < 0.6)
    z0 = a.z0
    z_mid = 0.5 * (z0 + (round(x[fluid, 2].max() / l0 - 0.5) + 1) * l0)
    columns = (
        ("wall column", lambda z: z - z0 < l0),
        ("next column", lambda z: (z - z0 > l0) & (z - z0 < 2 * l0)),
        ("middle", lambda z: np.abs(z - z_mid) < l0),
    )
    for name, cond in columns:
        sel = np.where(fluid & band & cond(x[:, 2]) & (x[:, 1] > top - l0))[0][:60]
        if len(sel) == 0:
            print(f"{name}: no top-row particles")
            continue
        parts, totals = zip(*(split(i) for i in sel))
        print(f"{name}: {len(sel)} top-row particles, mean P {p[sel].mean():.1f} Pa")
        for g in ("fluid", "wet wall", "dry wall"):
            print(f"  {g:9s} (x, y, z) {np.round(np.mean([q[g] for q in parts], axis=0), 4)}")
        print(f"  total     (x, y, z) {np.round(np.mean(totals, axis=0), 4)}")
    print("mean pressure (Pa) by row (y, mm) beside the front wall, 0.3 < x < 0.6 m:")
    rows = np.arange(top - l0 * 4.5, top + 2 * l0 - 1e-9, l0)
    print("  y        " + " ".join(f"{y * 1e3:7.1f}" for y in rows))
    for name, zc in (("wall -l0/2", z0 - l0 / 2), ("fluid l0/2", z0 + l0 / 2), ("fluid 3l0/2", z0 + 1.5 * l0), ("middle", z_mid - l0 / 2)):
        cells = []
        for y in rows:
            m = band & (np.abs(x[:, 2] - zc) < l0 / 3) & (np.abs(x[:, 1] - y) < l0 / 3)
            cells.append(f"{p[m].mean():7.1f}" if m.any() else "      -")
        print(f"  {name:9s}" + " ".join(cells))


if __name__ == "__main__":
    main()
