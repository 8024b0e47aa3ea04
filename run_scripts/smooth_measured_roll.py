#!/usr/bin/env python3
"""Writes cases/data/tc9_roll_water_smoothed.csv: the measured TC9 roll with water, smoothed for use as a
prescribed roll (cases/forced_roll_measured_2d.toml).

The measured angle is quantised at 0.018 deg, so its rate is taken from a cubic Savitzky-Golay fit over
+-25 samples (+-25 ms), the same window as `mps-petsc analyze`'s implied fluid moment. Needs numpy.
Usage: run_scripts/smooth_measured_roll.py [RECORD] [OUT]
"""
import sys
import numpy as np

src = sys.argv[1] if len(sys.argv) > 1 else "cases/data/tc9_a100_water_empty.csv"
out = sys.argv[2] if len(sys.argv) > 2 else "cases/data/tc9_roll_water_smoothed.csv"
d = np.genfromtxt(src, delimiter=",", names=True)
t, phi = d["t_s"], d["roll_water_deg"]
h = 25
dt = t[1] - t[0]
x = np.arange(-h, h + 1) * dt
# Least-squares cubic over the window: row 0 of the pseudo-inverse gives the value, row 1 the slope.
V = np.vander(x, 4, increasing=True)
pinv = np.linalg.pinv(V)
pad = np.concatenate([np.zeros(h), phi, np.full(h, phi[-1])])  # at rest before t = 0
val = np.convolve(pad, pinv[0][::-1], mode="valid")
rate = np.convolve(pad, pinv[1][::-1], mode="valid")
val[0], rate[0] = 0.0, 0.0
with open(out, "w") as f:
    f.write("# Measured TC9 roll with 92 mm of water (SPHERIC Test 9, CEHINAV; column roll_water_deg of\n")
    f.write("# tc9_a100_water_empty.csv), cubic Savitzky-Golay over +-25 ms by run_scripts/smooth_measured_roll.py.\n")
    f.write("t,phi_deg,phi_rate_deg_s\n")
    for ti, v, r in zip(t[::2], val[::2], rate[::2]):
        f.write(f"{ti:.3f},{v:.6f},{r:.5f}\n")
print(f"wrote {out}: {len(t[::2])} rows, max |phi - measured| = {np.abs(val - phi).max():.4f} deg")
