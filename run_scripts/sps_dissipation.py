#!/usr/bin/env python3
"""Where and how much the SPS eddy viscosity dissipates, from a run's snapshots
(`fluid.turbulence = "sps"`, docs/method.md "Sub-particle-scale turbulence").

    run_scripts/sps_dissipation.py OUT --cs 0.1 --l0 0.004 [--breadth 0.062] [--omega 3.209]
        [--map PNG] [--map-times 20.5,25.0]

With nu_t = (Cs l0)^2 |S|, a particle's SPS dissipation per unit mass is nu_t |S|^2 =
nu_t^3 / (Cs l0)^4, so the snapshots' /eddy_viscosity gives the model's dissipation rate
P_sps = rho V sum_i nu_t,i^3 / (Cs l0)^4 (V = l0^3 in 3D, l0^2 breadth in 2D), and the molecular
dissipation of the same resolved strain, rho V nu sum_i |S_i|^2. Both are integrated period by period
of the slider (trapezoids over the snapshot times) and set beside the walls' work on the water over the
period, W = integral of -q_fluid phi' dt (series.csv). --map draws nu_t / nu over the fluid at the
given instants (default: the two snapshots with the largest P_sps).
"""
import argparse, csv, glob, math, os

import h5py
import numpy as np

RHO, NU = 998.0, 1e-6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--cs", type=float, required=True)
    ap.add_argument("--l0", type=float, required=True)
    ap.add_argument("--breadth", type=float, default=0.062)
    ap.add_argument("--omega", type=float, default=3.209)
    ap.add_argument("--map")
    ap.add_argument("--map-times")
    a = ap.parse_args()
    snaps = sorted(glob.glob(os.path.join(a.out, "snapshot_*.h5")))
    times, p_sps, p_mol, frames = [], [], [], []
    scale = (a.cs * a.l0) ** 2
    for fn in snaps:
        with h5py.File(fn, "r") as f:
            if "eddy_viscosity" not in f:
                raise SystemExit(f"{fn}: no /eddy_viscosity (a run without the SPS model?)")
            dim = int(f.attrs["dim"])
            fluid = f["kind"][:] == 0
            nu_t = f["eddy_viscosity"][:][fluid]
            vol = a.l0 ** 3 if dim == 3 else a.l0 ** 2 * a.breadth
            s = nu_t / scale
            times.append(float(f.attrs["time"]))
            p_sps.append(RHO * vol * np.sum(nu_t * s * s))
            p_mol.append(RHO * vol * NU * np.sum(s * s))
            frames.append((fn, float(f.attrs["time"])))
    t, p_sps, p_mol = np.array(times), np.array(p_sps), np.array(p_mol)
    rows = list(csv.DictReader(l for l in open(os.path.join(a.out, "series.csv")) if not l.startswith("#")))
    ts = np.array([float(r["t"]) for r in rows])
    w_rate = np.array([-float(r["q_fluid"]) * float(r["phi_dot"]) for r in rows])
    period = 2 * math.pi / a.omega
    print(f"{a.out}: {len(snaps)} snapshots, Cs {a.cs}, l0 {a.l0}")
    print("| period | W, walls' work on the water (J) | SPS dissipation (J) | share of W | molecular, resolved strain (J) | largest P_sps (W) |")
    print("|---|---|---|---|---|---|")
    tot = [0.0, 0.0, 0.0]
    k = 0
    while (k + 1) * period <= t[-1] + 1e-9:
        t0, t1 = k * period, (k + 1) * period
        m = (t >= t0) & (t <= t1)
        ms = (ts >= t0) & (ts <= t1)
        w = np.trapezoid(w_rate[ms], ts[ms])
        d = np.trapezoid(p_sps[m], t[m])
        dm = np.trapezoid(p_mol[m], t[m])
        tot = [tot[0] + w, tot[1] + d, tot[2] + dm]
        print(f"| {k + 1} | {w:.3f} | {d:.4f} | {100 * d / w if w > 0 else float('nan'):.1f}% | {dm:.5f} | {p_sps[m].max():.4f} |")
        k += 1
    print(f"| all | {tot[0]:.2f} | {tot[1]:.3f} | {100 * tot[1] / tot[0]:.1f}% | {tot[2]:.4f} | |")
    if a.map:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        if a.map_times:
            want = [float(x) for x in a.map_times.split(",")]
            pick = [min(frames, key=lambda fr: abs(fr[1] - w)) for w in want]
        else:
            pick = [frames[i] for i in sorted(np.argsort(p_sps)[-2:])]
        fig, axes = plt.subplots(len(pick), 1, figsize=(9, 2.6 * len(pick)), squeeze=False)
        for ax, (fn, tt) in zip(axes[:, 0], pick):
            with h5py.File(fn, "r") as f:
                fluid = f["kind"][:] == 0
                x = f["position"][:][fluid]
                nu_t = f["eddy_viscosity"][:][fluid]
            sc = ax.scatter(x[:, 0], x[:, 1], c=np.log10(np.maximum(nu_t / NU, 1e-2)), s=2, cmap="viridis", vmin=-1, vmax=2)
            ax.set_aspect("equal")
            ax.set_title(f"t = {tt:.2f} s: nu_t / nu (log10), world frame")
            fig.colorbar(sc, ax=ax, shrink=0.8)
        fig.tight_layout()
        fig.savefig(a.map, dpi=120)
        print(f"map: {a.map}")


if __name__ == "__main__":
    main()
