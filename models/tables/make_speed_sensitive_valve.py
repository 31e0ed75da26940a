"""Writes speed_sensitive_valve.csv: the orifice-area table of hydraulic.SpeedSensitiveValve in
models/hps_speed_sensitive.toml (thesis 6.3, the VARIATRONIC valve, Fig 6.10's shape).

    python models/tables/make_speed_sensitive_valve.py      # rewrites the CSV next to this file

The table is the CLOSING orifice's area A(phi, v) [mm^2] against the twist phi [deg] (rows) and the
vehicle speed v [km/h] (columns); the opening orifices have A(-phi, v).  How it is made:

1. The conventional valve of models/hps_kinematic.toml, eq 3.27 with its geometry (R = 10 mm,
   B1 = 0.21276 mm, B2 = 0.191986 mm, W1 = 16 mm, W2 = 6.2 mm, phi_key = 1.1 deg): A27(phi) =
   B1*W1 + (B2 - R*phi)*W2 up to phi_key, then falling with the slope R*W1 (the corner rounded over
   1e-4 rad, as OpenCentreValve does).  Neutral area B1*W1 + B2*W2 = 4.594 mm^2 (Table 5.1 root 1).
2. Fig 6.10's shape -- the area falls with the twist at every speed and, at a given twist, is
   SMALLER at a LOWER speed -- by a speed-dependent twist scale s(v): A(phi, v) = A27(phi / s(v)).
   The VARIATRONIC sleeve slides axially along slots whose metering edges change along the axis,
   so the same area is reached at a twist s(v) times the conventional one.  s(0 km/h) = 0.6
   (parking: the area closes 1/0.6 times faster), s(50 km/h) = 1 (the hps_kinematic valve exactly),
   s(100 km/h) = 1.6; s(v) = 0.6 + 0.4*(v/50 km/h)^1.32 in between (the exponent puts s(100) at 1.6),
   held beyond 100 km/h.  Chosen (the thesis gives Fig 6.10 only as a plot, no numbers) for a
   family like Fig 6.11: high pressure at 2 N*m at parking, little assistance there at 100 km/h.
   The neutral area A(0, v) = A27(0) is the same at every speed (s scales the twist only).
3. The slots never close completely: the area is floored at A_f = 0.6 mm^2 (smoothly, over
   0.1 mm^2).  The model has no pump relief valve; with the pump's 1.33e-4 m^3/s through two
   closing orifices in parallel paths this floor caps the supply pressure near 10 MPa, a usual
   relief setting, so the characteristic exists over the whole twist range at every speed.
"""
from pathlib import Path

import numpy as np

R, B1, B2, W1, W2 = 0.01, 0.00021276, 0.000191986, 0.016, 0.0062
PHI_KEY, PHI_SMOOTH = 0.0191986, 1e-4           # rad
A_FLOOR, W_FLOOR = 0.6e-6, 0.1e-6               # m^2
TWIST_DEG = np.round(np.arange(-6.0, 6.0 + 1e-9, 0.05), 10)
SPEED_KMH = np.arange(0.0, 100.0 + 1e-9, 10.0)


def smooth_max0(x, w):
    return (x + np.sqrt(x * x + w * w)) / 2


def twist_scale(v_kmh):
    """s(v): the twist at which the speed-sensitive valve has the conventional valve's area, per unit."""
    return 0.6 + 0.4 * (np.minimum(v_kmh, 100.0) / 50.0) ** 1.32


def a27(phi):
    """Eq 3.27 (unbounded below; the floor comes after the scaling) [m^2], phi in rad."""
    a2 = B1 * W1 + (B2 - R * PHI_KEY) * W2 - R * (phi - PHI_KEY) * W1
    return a2 + R * (W2 - W1) * smooth_max0(PHI_KEY - phi, PHI_SMOOTH)


def area(phi, v_kmh):
    """The closing orifice's area [m^2] at the twist phi [rad] and the speed v [km/h]."""
    return A_FLOOR + smooth_max0(a27(phi / twist_scale(v_kmh)) - A_FLOOR, W_FLOOR)


def main(path=Path(__file__).with_name("speed_sensitive_valve.csv")):
    phi = np.deg2rad(TWIST_DEG)[:, None]
    A = area(phi, SPEED_KMH[None, :]) * 1e6              # mm^2
    lines = ["# closing-orifice area [mm^2] of hydraulic.SpeedSensitiveValve: rows twist [deg], columns vehicle speed [km/h]",
             "# written by make_speed_sensitive_valve.py (see its docstring for the derivation)",
             ",".join(["twist_deg\\speed_kmh"] + [f"{v:g}" for v in SPEED_KMH])]
    for t, row in zip(TWIST_DEG, A):
        lines.append(",".join([f"{t + 0.0:g}"] + [f"{a:.8g}" for a in row]))
    Path(path).write_text("\n".join(lines) + "\n")
    return path


if __name__ == "__main__":
    print(f"written {main()}")
