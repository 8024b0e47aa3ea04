#!/usr/bin/env python3
"""What 3D sees that 2D does not: the free surface of a 3D and a 2D run of the same tank, snapshot by
snapshot at the same instants (both runs need the same `output.snapshot_interval`).

Needs python3 with numpy, h5py and matplotlib. Reads RUN/snapshot_*.h5 and RUN/series.csv of each run.
Positions are taken to the tank frame with the series' roll angle at the snapshot's time, about the
axis at (AXIS_X, AXIS_Y) (the TC9 tank's: mid-length, 0.470 m above the inner bottom).

Per snapshot:
  - wave gauges at x = 0.05, 0.45 and 0.85 m from the left wall: the height of the highest fluid particle
    of the column |x - x_g| < l0 that is connected to the bottom (bins of l0, the first empty bin ends
    the column), plus l0/2, above the inner bottom. In 3D the column is taken per breadth slab of width
    2 l0 and the slabs' mean, least and greatest are kept: the spread across the 62 mm breadth.
  - the breadth velocity: rms of the fluid's w (the velocity across the breadth) against the rms of
    its in-plane speed, in the tank frame (3D only).
  - detached fluid: the share of fluid particles below half the run's bulk number density (the median
    of its fluid), the spray and the broken crest.
  - the surface profile eta(x) in bins of 2 l0 (3D: the breadth slabs' mean, least and greatest).

Prints the per-phase means, writes OUT/compare_3d_2d.csv (one row per instant), OUT/gauges_3d_2d.png
(the three gauges against time) and OUT/profiles_3d_2d.png (the profiles at the instants of largest
|roll rate| in the last periods, where the bore runs).

Usage: compare_3d_2d.py RUN3D RUN2D --l0 M [--l0-2d M] [--out DIR] [--phases 0,10,20,31.5]
"""
import argparse
import csv
import glob
import os

import h5py
import numpy as np

AXIS_X, AXIS_Y = 0.45, 0.470
GAUGES = (0.05, 0.45, 0.85)


def series(run):
    with open(os.path.join(run, "series.csv")) as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    phi = np.array([float(r["phi"]) for r in rows])
    dphi = np.array([float(r["phi_dot"]) for r in rows])
    return t, phi, dphi


def snapshots(run):
    out = {}
    for p in sorted(glob.glob(os.path.join(run, "snapshot_*.h5"))):
        with h5py.File(p, "r") as h:
            if not h.attrs.get("complete", 1):
                continue
            out[round(float(h.attrs["time"]), 3)] = p
    return out


def to_tank(pos, vel, phi, dphi):
    """Tank-frame positions and velocities relative to the tank (rigid rotation removed)."""
    c, s = np.cos(phi), np.sin(phi)
    dx, dy = pos[:, 0] - AXIS_X, pos[:, 1] - AXIS_Y
    bx = AXIS_X + c * dx + s * dy
    by = AXIS_Y - s * dx + c * dy
    # velocity relative to the rigid rotation, then rotated into the tank frame
    ux = vel[:, 0] + dphi * dy
    uy = vel[:, 1] - dphi * dx
    return bx, by, c * ux + s * uy, -s * ux + c * uy


def column_top(y, l0):
    """Highest particle connected to the bottom in bins of l0, plus l0/2; NaN if empty."""
    if len(y) == 0:
        return np.nan
    bins = np.floor(np.maximum(y, 0.0) / l0).astype(int)
    filled = np.zeros(bins.max() + 2, bool)
    filled[bins] = True
    gap = np.argmin(filled)  # first empty bin
    top = y[bins < gap]
    return (top.max() + 0.5 * l0) if len(top) else np.nan


def measure(path, phi, dphi, l0, dim, breadth=0.062):
    with h5py.File(path, "r") as h:
        kind = h["kind"][()]
        pos = h["position"][()][kind == 0]
        vel = h["velocity"][()][kind == 0]
        nd = h["number_density"][()][kind == 0]
    if pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(len(pos))])
        vel = np.column_stack([vel, np.zeros(len(vel))])
    bx, by, ux, uy = to_tank(pos, vel, phi, dphi)
    z = pos[:, 2]
    slabs = [(z >= a) & (z < a + 2 * l0) for a in np.arange(0.0, breadth, 2 * l0)] if dim == 3 else [np.ones(len(bx), bool)]
    slabs = [s for s in slabs if s.sum() > 0]
    g = []
    for xg in GAUGES:
        col = np.abs(bx - xg) < l0
        tops = np.array([column_top(by[col & s], l0) for s in slabs])
        g.append((np.nanmean(tops), np.nanmin(tops), np.nanmax(tops)))
    edges = np.arange(0.0, 0.9 + 1e-9, 2 * l0)
    prof = np.full((len(edges) - 1, 3), np.nan)
    for k in range(len(edges) - 1):
        col = (bx >= edges[k]) & (bx < edges[k + 1])
        tops = np.array([column_top(by[col & s], l0) for s in slabs])
        if np.isfinite(tops).any():
            prof[k] = (np.nanmean(tops), np.nanmin(tops), np.nanmax(tops))
    bulk = np.median(nd[nd > 0]) if (nd > 0).any() else np.nan
    detached = float(np.mean(nd < 0.5 * bulk)) if np.isfinite(bulk) else np.nan
    w_rms = float(np.sqrt(np.mean(vel[:, 2] ** 2))) if dim == 3 else 0.0
    uv_rms = float(np.sqrt(np.mean(ux ** 2 + uy ** 2)))
    return {"gauges": g, "profile": prof, "centres": 0.5 * (edges[1:] + edges[:-1]), "detached": detached,
            "w_rms": w_rms, "uv_rms": uv_rms}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run3d")
    ap.add_argument("run2d")
    ap.add_argument("--l0", type=float, required=True)
    ap.add_argument("--l0-2d", type=float)
    ap.add_argument("--out", default=".")
    ap.add_argument("--phases", default="0,10,20,31.5")
    a = ap.parse_args()
    l0_2d = a.l0_2d or a.l0
    os.makedirs(a.out, exist_ok=True)
    s3, s2 = series(a.run3d), series(a.run2d)
    snap3, snap2 = snapshots(a.run3d), snapshots(a.run2d)
    times = sorted(t for t in snap3 if t in snap2 and t > 0)
    rows = []
    for t in times:
        rec = {"t": t}
        for tag, run_s, snap, l0, dim in (("3d", s3, snap3, a.l0, 3), ("2d", s2, snap2, l0_2d, 2)):
            phi = np.interp(t, run_s[0], run_s[1])
            dphi = np.interp(t, run_s[0], run_s[2])
            m = measure(snap[t], phi, dphi, l0, dim)
            rec[tag] = m
            rec[f"phi_{tag}"] = np.degrees(phi)
            rec[f"dphi_{tag}"] = dphi
        rows.append(rec)
    if not rows:
        raise SystemExit("no common snapshot times")
    with open(os.path.join(a.out, "compare_3d_2d.csv"), "w", newline="") as f:
        w = csv.writer(f)
        head = ["t", "phi_3d_deg", "phi_2d_deg"]
        for xg in GAUGES:
            head += [f"eta3d_{xg}", f"eta3d_min_{xg}", f"eta3d_max_{xg}", f"eta2d_{xg}"]
        head += ["detached_3d", "detached_2d", "w_rms_3d", "uv_rms_3d", "uv_rms_2d"]
        w.writerow(head)
        for r in rows:
            line = [r["t"], r["phi_3d"], r["phi_2d"]]
            for k in range(len(GAUGES)):
                g3, g2 = r["3d"]["gauges"][k], r["2d"]["gauges"][k]
                line += [g3[0], g3[1], g3[2], g2[0]]
            line += [r["3d"]["detached"], r["2d"]["detached"], r["3d"]["w_rms"], r["3d"]["uv_rms"],
                     r["2d"]["uv_rms"]]
            w.writerow([f"{v:.6g}" for v in line])
    bounds = [float(x) for x in a.phases.split(",")]
    print(f"{len(rows)} common instants, {rows[0]['t']:.2f}-{rows[-1]['t']:.2f} s")
    print("| window (s) | end-wall gauge, rms 3D-2D (mm) | its 3D breadth spread, mean / largest (mm) "
          "| mid gauge breadth spread, mean / largest (mm) | w rms / in-plane rms (3D) "
          "| detached fluid 3D / 2D (%) |")
    print("|---|---|---|---|---|---|")
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        sel = [r for r in rows if lo <= r["t"] < hi]
        if not sel:
            continue
        d = [r["3d"]["gauges"][0][0] - r["2d"]["gauges"][0][0] for r in sel]
        d += [r["3d"]["gauges"][2][0] - r["2d"]["gauges"][2][0] for r in sel]
        spread_end = [max(r["3d"]["gauges"][k][2] - r["3d"]["gauges"][k][1] for k in (0, 2)) for r in sel]
        spread_mid = [r["3d"]["gauges"][1][2] - r["3d"]["gauges"][1][1] for r in sel]
        ratio = [r["3d"]["w_rms"] / r["3d"]["uv_rms"] for r in sel if r["3d"]["uv_rms"] > 0]
        print(f"| {lo:g}-{hi:g} | {1e3 * np.sqrt(np.nanmean(np.square(d))):.1f} "
              f"| {1e3 * np.nanmean(spread_end):.1f} / {1e3 * np.nanmax(spread_end):.1f} "
              f"| {1e3 * np.nanmean(spread_mid):.1f} / {1e3 * np.nanmax(spread_mid):.1f} "
              f"| {np.mean(ratio):.3f} "
              f"| {100 * np.nanmean([r['3d']['detached'] for r in sel]):.2f} / "
              f"{100 * np.nanmean([r['2d']['detached'] for r in sel]):.2f} |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    t = np.array([r["t"] for r in rows])
    fig, axs = plt.subplots(len(GAUGES), 1, figsize=(10, 8), sharex=True)
    for k, xg in enumerate(GAUGES):
        g3 = np.array([r["3d"]["gauges"][k] for r in rows])
        g2 = np.array([r["2d"]["gauges"][k][0] for r in rows])
        axs[k].fill_between(t, 1e3 * g3[:, 1], 1e3 * g3[:, 2], color="C0", alpha=0.3, label="3D across the breadth")
        axs[k].plot(t, 1e3 * g3[:, 0], "C0", label="3D, breadth mean")
        axs[k].plot(t, 1e3 * g2, "C1", label="2D")
        axs[k].set_ylabel(f"eta at x = {xg} m (mm)")
    axs[0].legend(loc="upper left")
    axs[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "gauges_3d_2d.png"), dpi=110)
    last = [r for r in rows if r["t"] >= bounds[-2]]
    pick = sorted(last, key=lambda r: -abs(r["dphi_3d"]))[:4]
    fig, axs = plt.subplots(len(pick), 1, figsize=(10, 2.6 * len(pick)), sharex=True, squeeze=False)
    for ax, r in zip(axs[:, 0], sorted(pick, key=lambda r: r["t"])):
        p3, p2 = r["3d"]["profile"], r["2d"]["profile"]
        ax.fill_between(r["3d"]["centres"], 1e3 * p3[:, 1], 1e3 * p3[:, 2], color="C0", alpha=0.3)
        ax.plot(r["3d"]["centres"], 1e3 * p3[:, 0], "C0", label="3D (band: across the breadth)")
        ax.plot(r["2d"]["centres"], 1e3 * p2[:, 0], "C1", label="2D")
        ax.set_ylabel("eta (mm)")
        ax.set_title(f"t = {r['t']:.2f} s, roll {r['phi_3d']:.1f} deg (3D) / {r['phi_2d']:.1f} deg (2D)", fontsize=9)
    axs[0, 0].legend(loc="upper center")
    axs[-1, 0].set_xlabel("x from the left wall (m)")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "profiles_3d_2d.png"), dpi=110)


if __name__ == "__main__":
    main()
