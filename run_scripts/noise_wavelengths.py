#!/usr/bin/env python3
"""Where the kinetic energy of still water sits by wavelength along the tank, per snapshot.

Usage: noise_wavelengths.py OUTDIR [L0] [--depth D]   (python3 + numpy + h5py; L0 defaults to 0.004 m)

For the fluid particles within D l0 (default 4) below the level (the first snapshot's top particle +
l0/2), the in-plane velocity (u, v) is averaged over columns one l0 wide along x. The column means are
projected onto the tank's standing modes, sin(n pi x / L) for u and cos(n pi x / L) for v (L the wall
lattice's length), and their energy is grouped by wavelength 2 L / n: at least 37 l0 (the first
twelve modes at 4 mm), 8-37 l0, 3-8 l0 and 2-3 l0. What the column means do not hold ("within a
column") is particle-scale: the rows of a column moving apart, and in 3D the breadth. The shares are of
the band's mean in-plane kinetic energy, so they add up to 1.
"""
import argparse
import glob

import h5py
import numpy as np


def shares(pos, vel, l0, length, level, depth):
    band = (level - pos[:, 1] >= 0.0) & (level - pos[:, 1] < depth * l0)
    x, u = pos[band, 0], vel[band]
    nb = int(round(length / l0))
    col = np.clip((x / l0).astype(int), 0, nb - 1)
    cnt = np.bincount(col, minlength=nb)
    ok = cnt > 0
    xc = (np.arange(nb)[ok] + 0.5) * l0
    w = cnt[ok] / cnt[ok].sum()
    ke = (u[:, 0] ** 2 + u[:, 1] ** 2).mean()
    e = np.zeros(4)
    for comp, basis in [(0, np.sin), (1, np.cos)]:
        mean = np.bincount(col, u[:, comp], nb)[ok] / cnt[ok]
        for n in range(1, nb):
            a = 2.0 * np.sum(w * mean * basis(n * np.pi * xc / length))
            lam = 2.0 * length / n / l0
            group = 0 if lam >= 37 else (1 if lam >= 8 else (2 if lam >= 3 else 3))
            e[group] += 0.5 * a * a
    return np.sqrt(ke), e / ke, 1.0 - e.sum() / ke


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("l0", nargs="?", type=float, default=0.004)
    ap.add_argument("--depth", type=float, default=4.0)
    a = ap.parse_args()
    files = sorted(glob.glob(a.out + "/snapshot_*.h5"))
    with h5py.File(files[0]) as f0:
        fluid = f0["kind"][:] == 0
        y0 = f0["position"][:][fluid][:, 1]
        walls = f0["position"][:][~fluid][:, 0]
    level = y0.max() + 0.5 * a.l0
    # The boundary layers sit symmetrically outside the inner box, so its length is max + min.
    length = walls.max() + walls.min()
    print(f"# {a.out}: level {level:.4f} m, band {a.depth:g} l0, inner length {length:.3f} m")
    print("t\trms_mm_s\t>=37l0\t8-37l0\t3-8l0\t2-3l0\twithin_column")
    for name in files[1:]:
        with h5py.File(name) as f:
            fl = f["kind"][:] == 0
            rms, e, rest = shares(
                f["position"][:][fl], f["velocity"][:][fl], a.l0, length, level, a.depth
            )
            t = f.attrs["time"]
        print(f"{t:.3f}\t{1e3 * rms:.2f}\t" + "\t".join(f"{s:.2f}" for s in e) + f"\t{rest:.2f}")


if __name__ == "__main__":
    main()
