#!/usr/bin/env python3
"""Energy the water takes from the rolling tank, period by period: runs against the experiment.

    run_scripts/energy_per_period.py [--record cases/data/tc9_a100_water_empty.csv] [--omega 3.209]
        [--params I0,S_G,K,B ...] LABEL=SERIES.csv[:BREADTH] ...

For a run, the walls' work on the fluid over a period is W = integral of -q_fluid phi' dt, its energy
change dE = d(kinetic + potential), and what the model dissipated is D = W - dE (src/post/audit.rs).
For the experiment, the fluid moment is the one the measured water roll implies through the roll
equation (docs/method.md "The rig"; phi' and phi'' from a quadratic Savitzky-Golay fit over +-25 ms,
as `mps-petsc analyze --case` does), once per structure parameter set given with --params (the
published set by default). Its W over a period is the energy the real water took from the tank. In a
saturated state (the energy stays level from period to period) W is what the water dissipates. Energies
are in J. BREADTH (m) is accepted for the labels' sake (a 3D lattice's breadth is rounded: 64 mm at
8 mm) and not used: W and B_eq are the whole tank's.
"""
import argparse, csv, math, sys

import numpy as np

G = 9.81
M_SLIDER = 4.978
EPS = 1e-3


def read(path):
    with open(path) as f:
        rows = [r for r in csv.reader(l for l in f if not l.startswith("#"))]
    head, body = rows[0], rows[1:]
    data = np.array([[float(x) if x not in ("", "nan") else math.nan for x in r] for r in body])
    return {h: data[:, k] for k, h in enumerate(head)}


def savgol(y, dt, m):
    """Value, rate and acceleration of a quadratic least-squares fit over +-m samples."""
    k = np.arange(-m, m + 1, dtype=float)
    s2, s4, nw = (k**2).sum(), (k**4).sum(), 2 * m + 1
    det = nw * s4 - s2 * s2
    val = np.convolve(y, ((s4 - s2 * k**2) / det)[::-1], mode="same")
    rate = np.convolve(y, (k / s2)[::-1], mode="same") / dt
    acc = np.convolve(y, (2 * (nw * k**2 - s2) / det)[::-1], mode="same") / dt**2
    return val, rate, acc


def implied_moment(rec, i0, sg, kf, b):
    t = rec["t_s"]
    dt = t[1] - t[0]
    phi, w, a = savgol(np.radians(rec["roll_water_deg"]), dt, 25)
    xi = rec["xi_smooth_mm"] * 1e-3
    xid = rec["xi_dot_smooth_mm_s"] * 1e-3
    q = ((i0 + M_SLIDER * xi**2) * a + 2 * M_SLIDER * xi * xid * w - G * sg * np.sin(phi)
         + M_SLIDER * G * xi * np.cos(phi) + kf * np.tanh(w / EPS) + b * w)
    ok = slice(25, len(t) - 25)
    return t[ok], q[ok], w[ok]


def integral(t, y, t0, t1):
    m = (t >= t0) & (t <= t1)
    return np.trapezoid(y[m], t[m]) if m.sum() > 1 else math.nan


def amplitude(t, y, w, t0, t1):
    """Amplitude of the fundamental at w over [t0, t1] (least squares with a constant)."""
    m = (t >= t0) & (t < t1)
    a = np.c_[np.cos(w * t[m]), np.sin(w * t[m]), np.ones(m.sum())]
    c = np.linalg.lstsq(a, y[m], rcond=None)[0]
    return math.hypot(c[0], c[1])


def at(t, y, x):
    return float(np.interp(x, t, y))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--record", default="cases/data/tc9_a100_water_empty.csv")
    ap.add_argument("--omega", type=float, default=3.209, help="rad/s: the measured slider's fundamental")
    ap.add_argument("--params", action="append", default=None,
                    help="I0,S_G,K,B of a structure parameter set for the experiment (repeatable)")
    ap.add_argument("--end", type=float, default=31.5)
    ap.add_argument("runs", nargs="*", help="LABEL=SERIES.csv[:BREADTH]")
    a = ap.parse_args()
    period = 2 * math.pi / a.omega
    rec = read(a.record)
    sets = a.params or ["26.9,-29.2,0.540,0.326"]
    cols = []
    for p in sets:
        i0, sg, kf, b = (float(x) for x in p.split(","))
        t, q, w = implied_moment(rec, i0, sg, kf, b)
        phi = np.radians(rec["roll_water_deg"][25:len(rec["t_s"]) - 25])
        cols.append((f"experiment (I0 {i0:g})", t, -q * w, None, None, 0.062, phi))
    for spec in a.runs:
        label, rest = spec.split("=", 1)
        path, _, br = rest.partition(":")
        s = read(path)
        e = s["kinetic_energy"] + s["potential_energy"]
        cols.append((label, s["t"], -s["q_fluid"] * s["phi_dot"], s["t"], e, float(br) if br else None,
                     s["phi"]))
    print("Per period: roll amplitude (deg), W = work of the walls on the water (J), for runs also "
          "D = W - dE (J), and the water's equivalent linear roll damping B_eq = W / (pi omega phi_a^2) "
          "(N m s; the structure's own B is 0.3).")
    print("| period | t (s) | " + " | ".join(c[0] for c in cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    k = 0
    totals = [[0.0, 0.0] for _ in cols]
    while (k + 1) * period <= a.end + 1e-9:
        t0, t1 = k * period, (k + 1) * period
        cells = []
        for n, (label, t, power, te, e, br, phi) in enumerate(cols):
            w = integral(t, power, t0, t1)
            pa = amplitude(t, phi, a.omega, t0, t1)
            beq = w / (math.pi * a.omega * pa * pa)
            totals[n][0] += w
            if te is not None:
                d = w - (at(te, e, t1) - at(te, e, t0))
                totals[n][1] += d
                cells.append(f"{math.degrees(pa):.2f}; W {w:.3f}, D {d:.3f}; B_eq {beq:.2f}")
            else:
                cells.append(f"{math.degrees(pa):.2f}; W {w:.3f}; B_eq {beq:.2f}")
        print(f"| {k + 1} | {t0:.2f}-{t1:.2f} | " + " | ".join(cells) + " |")
        k += 1
    cells = []
    for n, c in enumerate(cols):
        cells.append(f"W {totals[n][0]:.2f}" + (f", D {totals[n][1]:.2f}" if c[3] is not None else ""))
    print(f"| all | 0-{k * period:.2f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    sys.exit(main())
