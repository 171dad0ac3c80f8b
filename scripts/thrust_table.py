"""Print a propeller thrust table (TOML) for a vehicle file.

Model (an open-water K_T(J) straight line, K_T = K_T0·(1 − J/J0)):
    T(n, u) = a·n²·(1 − u/(k·n))   for n > 0, clipped at 0 (the paper: thrust only along +X)
    T(n, u) = −η_astern·a·n²       for n < 0 (astern; speed dependence neglected)
with n in RPM and u the through-water speed (m/s). ``a`` and ``k`` are set from one design
point (T_d at n_d and u_d) and the ratio J0/J_d of the zero-thrust advance ratio to the design one.

    python scripts/thrust_table.py --thrust 66 --rpm 880 --speed 2 --j-ratio 2 --max-rpm 2200 \
        --rpm-step 220 --speed-max 6 --speed-step 0.5          # the ETV table
    python scripts/thrust_table.py --thrust 3.86 --rpm 1500 --speed 1.54 --j-ratio 2 \
        --max-rpm 2000 --rpm-step 250 --speed-max 3 --speed-step 0.25   # REMUS 100
"""

from __future__ import annotations

import argparse

import numpy as np


def table(thrust: float, rpm: float, speed: float, j_ratio: float, max_rpm: float, rpm_step: float,
          speed_max: float, speed_step: float, astern: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = j_ratio * speed / rpm                      # zero-thrust speed per RPM
    a = thrust / (rpm * rpm * (1.0 - speed / (k * rpm)))
    n = np.arange(-max_rpm, max_rpm + 0.5 * rpm_step, rpm_step)
    s = np.arange(0.0, speed_max + 0.5 * speed_step, speed_step)
    T = np.zeros((len(n), len(s)))
    for i, ni in enumerate(n):
        for j, sj in enumerate(s):
            if ni > 0:
                T[i, j] = max(a * ni * ni * (1.0 - sj / (k * ni)), 0.0)
            elif ni < 0:
                T[i, j] = -astern * a * ni * ni
    return n, s, T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--thrust", type=float, required=True)
    ap.add_argument("--rpm", type=float, required=True)
    ap.add_argument("--speed", type=float, required=True)
    ap.add_argument("--j-ratio", type=float, default=2.0)
    ap.add_argument("--max-rpm", type=float, required=True)
    ap.add_argument("--rpm-step", type=float, required=True)
    ap.add_argument("--speed-max", type=float, required=True)
    ap.add_argument("--speed-step", type=float, required=True)
    ap.add_argument("--astern", type=float, default=0.5)
    a = ap.parse_args()
    n, s, T = table(a.thrust, a.rpm, a.speed, a.j_ratio, a.max_rpm, a.rpm_step, a.speed_max, a.speed_step, a.astern)
    print("rpm_grid = [" + ", ".join(f"{v:g}" for v in n) + "]")
    print("speed_grid_m_s = [" + ", ".join(f"{v:g}" for v in s) + "]")
    print("thrust_n = [")
    for row in T:
        print("    [" + ", ".join(f"{v:.3f}" for v in row) + "],")
    print("]")


if __name__ == "__main__":
    main()
