"""The compiled force model: every numba kernel of the plant, in the paper's matrix form.

One module on purpose: numba's on-disk cache (``cache=True``) is invalidated when the *file* of a
kernel changes, not when a kernel it calls in another file does (numba docs, "Cache
invalidation"), and it freezes the globals a kernel reads. With every kernel and every constant
they read here, editing any of them recompiles all of them, and no stale machine code can run
(tests/physics/test_kernels.py checks that no other module defines a kernel). This module
imports nothing from `sitl`.

Layout: body-frame wrenches ``τ = [X, Y, Z, K, M, N]`` (N, N·m) about the CB on the right-hand side of
``(M_RB + M_A) ν̇ = Σ τ`` (paper Eq. 4); ``nu`` relative to the earth, ``nu_r`` to the water. Each
force group is one kernel ``tau_*(tau, …)`` writing its wrench into ``tau`` (a row of the
equations of motion's (7, 6) τ), whose trailing parameters are the fields of the matching
`sitl.plant.packing` tuple; the public functions of `forces`, `dynamics`, `frames` and
`environment` pack their arguments and call these.

No heap allocation per step: the hot path (`equations_of_motion_into`, `rk4_into`, the loop of
`trajectory_kernel`) writes into caller-given arrays and one workspace (`rk4_workspace`) made
once per call, with 3-vectors as tuples; the ``*_into`` helpers are the implementation and the
allocating kernels beside them (``skew``, ``R_nb_of``, ``equations_of_motion``, ``rk4_kernel``, …)
only make their output arrays and call them. Every sum keeps the order of the matrix form it
implements (A·x row by row, left to right), so the bits are those of the array expressions. Deviations from the paper: docs/physics.md.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

# LLVM's -O1 for these kernels unless the user chose a level: NUMBA_OPT is numba's documented
# setting, which its compiler reads from the environment (so it stays set; child processes inherit
# it). Measured (docs/performance.md, "The first run after a fresh install"): the same bits as -O3
# (no fast-math, so no reassociation; tests/physics/test_kernels.py), the compiled step within a few
# per cent of -O3's, a first run 10–20 % shorter. A cache made at another level loads as it is.
USER_NUMBA_OPT = os.environ.get("NUMBA_OPT")  # the user's own level (None: not set), for benchmarks' children
os.environ.setdefault("NUMBA_OPT", "1")

from numba import njit, prange  # noqa: E402  (after the optimisation level)
from numba.extending import register_jitable


def kernel(**options: Any) -> Any:
    """numba's ``njit`` with what every kernel here takes, plus `options` (``inline``,
    ``parallel``): cached on disk, and divides as numpy does (``error_model="numpy"``: a float
    division by zero gives ±inf or NaN instead of raising ZeroDivisionError), so that a degenerate
    input (a zero quaternion) gives non-finite derivatives, which every caller checks, not a crash;
    without the zero test before each division the compiled step is also ≈ 15 % faster (the same
    bits)."""
    return njit(cache=True, error_model="numpy", **options)


Vector = np.ndarray | tuple[float, ...]  # a 1-D array or a tuple of floats (3-vectors kept on the stack)

FIN_TABLE_STEP_RAD = math.radians(0.05)  # resolution of the resampled fin tables (params.resampled_fin_tables)
# a fin's lift fades from full to zero as its centre of pressure rises through ±5 cm of the surface
FIN_SURFACE_BAND_M = 0.05


# --- Vector helpers (no BLAS, no numpy string options: the same bits on every machine) --------
# These and the kinematics are inlined into their callers (numba IR inlining, ``inline="always"``):
# the same arithmetic, without a call and its reference counting per small array (≈ 20 % of a step).

@kernel(inline="always")
def cross(a: Vector, b: Vector) -> tuple[float, float, float]:
    """a × b for 3-vectors (arrays or 3-tuples), as a 3-tuple (compiled; the kernels' cross product)."""
    return (a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0])


@kernel(inline="always")
def add_wrench(tau: np.ndarray, r: Vector, F: Vector) -> None:
    """τ += [F; r × F]: the wrench about the origin of a force F acting at r (in place)."""
    tau[0] += F[0]
    tau[1] += F[1]
    tau[2] += F[2]
    tau[3] += r[1] * F[2] - r[2] * F[1]
    tau[4] += r[2] * F[0] - r[0] * F[2]
    tau[5] += r[0] * F[1] - r[1] * F[0]


@kernel(inline="always")
def dot(a: Vector, b: Vector) -> float:
    """a·b summed left to right (compiled; no BLAS)."""
    s = 0.0
    for i in range(len(a)):
        s += a[i] * b[i]
    return s


@kernel(inline="always")
def row_dot(A: np.ndarray, i: int, x: Vector) -> float:
    """(A·x)ᵢ = Σⱼ A[i, j]·x[j] over the len(x) first columns, summed left to right (compiled)."""
    s = 0.0
    for j in range(len(x)):
        s += A[i, j] * x[j]
    return s


@kernel(inline="always")
def matvec_into(out: np.ndarray, A: np.ndarray, x: Vector) -> None:
    """out = A·x, each row summed left to right (compiled; no BLAS, so the same bits on every machine)."""
    for i in range(A.shape[0]):
        out[i] = row_dot(A, i, x)


@register_jitable  # plain Python when called from Python: `params` reads `skew.py_func` without compiling
def skew_into(S: np.ndarray, a: np.ndarray) -> None:
    """S = S(a), the 3×3 such that S(a) @ b == cross(a, b) (S may be a block of a larger matrix)."""
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -a[2], a[1]
    S[1, 0], S[1, 1], S[1, 2] = a[2], 0.0, -a[0]
    S[2, 0], S[2, 1], S[2, 2] = -a[1], a[0], 0.0


@kernel()
def skew(a: np.ndarray) -> np.ndarray:
    """S(a) such that S(a) @ b == cross(a, b) (compiled; a: 3-vector array)."""
    S = np.empty((3, 3))
    skew_into(S, a)
    return S


@kernel(inline="always")
def bisect(grid: np.ndarray, x: float, right: bool) -> int:
    """The insertion index of x in the ascending ``grid``: Python's ``bisect.bisect_right`` if
    ``right``, else ``bisect.bisect_left`` (the same comparisons, so NaN goes where they put it)."""
    lo, hi = 0, len(grid)
    while lo < hi:
        mid = (lo + hi) // 2
        if (not x < grid[mid]) if right else grid[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


# --- Kinematics (docs/architecture.md: q_nb scalar first, R_nb body → NED) --------------------

@kernel(inline="always")
def R_nb_into(R: np.ndarray, q_nb: np.ndarray) -> None:
    """R = R_nb from q_nb (w, x, y, z), normalised on the fly (compiled)."""
    w, x, y, z = q_nb[0], q_nb[1], q_nb[2], q_nb[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    R[0, 0], R[0, 1], R[0, 2] = 1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)


@kernel()
def R_nb_of(q_nb: np.ndarray) -> np.ndarray:
    """R_nb from q_nb (w, x, y, z), normalised on the fly (compiled; `frames.rotation_from_quat` wraps it)."""
    R = np.empty((3, 3))
    R_nb_into(R, q_nb)
    return R


@kernel()
def R_nb_rows(q_nb: np.ndarray) -> np.ndarray:
    """R_nb of each quaternion row of q_nb (n, 4), as (n, 3, 3) (compiled; `R_nb_into` per row)."""
    R = np.empty((q_nb.shape[0], 3, 3))
    for i in range(q_nb.shape[0]):
        R_nb_into(R[i], q_nb[i])
    return R


@kernel(inline="always")
def q_dot_into(q_dot: np.ndarray, q_nb: np.ndarray, omega_body: np.ndarray) -> None:
    """q̇ = ½ q ⊗ (0, ω) into q_dot (4,) (compiled)."""
    w, x, y, z = q_nb[0], q_nb[1], q_nb[2], q_nb[3]
    p, q, r = omega_body[0], omega_body[1], omega_body[2]
    q_dot[0] = 0.5 * (-x * p - y * q - z * r)
    q_dot[1] = 0.5 * (w * p + y * r - z * q)
    q_dot[2] = 0.5 * (w * q + z * p - x * r)
    q_dot[3] = 0.5 * (w * r + x * q - y * p)


@kernel()
def q_dot_of(q_nb: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """q̇ = ½ q ⊗ (0, ω) (compiled; `frames.quat_derivative` wraps it)."""
    q_dot = np.empty(4)
    q_dot_into(q_dot, q_nb, omega_body)
    return q_dot


# --- The water: a current profile over depth (docs/physics.md §10) ----------------------------

@kernel(inline="always")
def current_into(v_c: np.ndarray, dv_c_dz: np.ndarray, depths_m: np.ndarray, ned_m_s: np.ndarray,
                 depth_m: float) -> None:
    """v_c and dv_c/dz (3,) in NED at a depth: piecewise linear between the profile's depths,
    constant beyond its ends (zero gradient there)."""
    n = len(depths_m)
    if n == 1 or depth_m <= depths_m[0]:
        end = 0
    elif depth_m >= depths_m[n - 1]:
        end = n - 1
    else:
        i = bisect(depths_m, depth_m, False) - 1
        f = (depth_m - depths_m[i]) / (depths_m[i + 1] - depths_m[i])
        for j in range(3):
            dv = ned_m_s[i + 1, j] - ned_m_s[i, j]
            v_c[j] = ned_m_s[i, j] + f * dv
            dv_c_dz[j] = dv / (depths_m[i + 1] - depths_m[i])
        return
    for j in range(3):
        v_c[j] = ned_m_s[end, j]
        dv_c_dz[j] = 0.0


@kernel()
def current_at(depths_m: np.ndarray, ned_m_s: np.ndarray, depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(v_c, dv_c/dz) in NED at a depth (`current_into`, into new arrays)."""
    v_c, dv_c_dz = np.empty(3), np.empty(3)
    current_into(v_c, dv_c_dz, depths_m, ned_m_s, depth_m)
    return v_c, dv_c_dz


# --- 3.1 hydrostatics -------------------------------------------------------------------------

@kernel()
def submerged_fraction(depth_m: float, hull_radius_m: float) -> float:
    """Fraction of the hull's cross-section below the free surface, for a level hull whose axis
    is ``depth_m`` below it (segment area of a circle). 1 when fully submerged, 0 in the air."""
    R = hull_radius_m
    h = R + depth_m
    if h >= 2.0 * R:
        return 1.0
    if h <= 0.0:
        return 0.0
    area = R * R * math.acos((R - h) / R) - (R - h) * math.sqrt(max(2.0 * R * h - h * h, 0.0))
    return min(max(area / (math.pi * R * R), 0.0), 1.0)


@kernel()
def tau_hydrostatics(tau: np.ndarray, R_nb: np.ndarray, depth_m: float, W: float, B: float, r_g: np.ndarray,
                     r_b: np.ndarray, hull_radius_m: float) -> None:
    """τ (6,) = F_H = −g(η) (paper §3.1, Eq. 5-6): weight W at r_g and buoyancy B at r_b, both along
    the NED down axis seen in the body, ``k = R_nbᵀ e₃``; B × submerged fraction at the surface."""
    k = R_nb[2]
    if not depth_m >= hull_radius_m:  # near or above the surface (or NaN, which stays NaN)
        B = B * submerged_fraction(depth_m, hull_radius_m)
    f_g = (W * k[0], W * k[1], W * k[2])
    f_b = (-B * k[0], -B * k[1], -B * k[2])
    m_g, m_b = cross(r_g, f_g), cross(r_b, f_b)
    for i in range(3):
        tau[i] = f_g[i] + f_b[i]
        tau[3 + i] = m_g[i] + m_b[i]


# --- 3.2 fins ---------------------------------------------------------------------------------

@kernel()
def fin_coefficients(alpha_rad: float, cl_table: np.ndarray, cd_table: np.ndarray) -> tuple[float, float]:
    """Fin (C_L, C_D) at angle of attack α (rad): C_L odd, C_D even, linear on the resampled
    table (`params.resampled_fin_tables`), held beyond it."""
    x = abs(alpha_rad) / FIN_TABLE_STEP_RAD
    last = len(cl_table) - 1
    if not x < last:  # beyond the table, or NaN (which int() must not see in compiled code)
        cl, cd = cl_table[last], cd_table[last]
    else:
        i = int(x)
        f = x - i
        cl = cl_table[i] + f * (cl_table[i + 1] - cl_table[i])
        cd = cd_table[i] + f * (cd_table[i + 1] - cd_table[i])
    return (cl if alpha_rad >= 0 else -cl), cd


@kernel()
def tau_fins(tau: np.ndarray, nu_r: np.ndarray, delta_rad: np.ndarray, rho_kg_m3: float, R_nb: np.ndarray,
             depth_m: float, r_fin: np.ndarray, n_fin: np.ndarray, area_m2: np.ndarray, cl: np.ndarray,
             cd: np.ndarray, local_inflow: bool, paper_lift: bool) -> None:
    """τ (6,) = τ_fins = Σᵢ [F_i; r_i × F_i] (paper §3.2, Eq. 7-8); the options are described at
    `forces.fin_forces`."""
    v_r, omega = (nu_r[0], nu_r[1], nu_r[2]), (nu_r[3], nu_r[4], nu_r[5])
    k = (R_nb[2, 0], R_nb[2, 1], R_nb[2, 2])
    for j in range(6):
        tau[j] = 0.0
    for i in range(len(delta_rad)):
        r, n = (r_fin[i, 0], r_fin[i, 1], r_fin[i, 2]), (n_fin[i, 0], n_fin[i, 1], n_fin[i, 2])
        if local_inflow:
            w = cross(omega, r)
            v_fin = (v_r[0] + w[0], v_r[1] + w[1], v_r[2] + w[2])  # water velocity at the fin's centre of pressure
            u_x, u_n = v_fin[0], dot(v_fin, n)
            V2 = u_x * u_x + u_n * u_n
            if V2 == 0.0:
                continue
            alpha = delta_rad[i] - math.atan2(u_n, u_x)
            V = math.sqrt(V2)
            s_gamma, c_gamma = u_n / V, u_x / V    # the inflow angle γ
        else:
            V2 = v_r[0] * v_r[0]
            if V2 == 0.0:
                continue
            alpha = delta_rad[i]
            s_gamma, c_gamma = 0.0, 1.0
        c_L, c_D = fin_coefficients(alpha, cl, cd)
        qA = 0.5 * rho_kg_m3 * V2 * area_m2[i]
        if depth_m < 1.0:  # near the surface: is this fin in the water?
            wet = (depth_m + dot(k, r) + FIN_SURFACE_BAND_M) / (2.0 * FIN_SURFACE_BAND_M)
            if wet <= 0.0:
                continue
            if wet < 1.0:
                qA *= wet
        if paper_lift:
            qA *= abs(math.sin(alpha))
        L, D = qA * c_L, qA * c_D
        # lift along −sinγ x̂ + cosγ n, drag along −(cosγ x̂ + sinγ n)
        f_n = L * c_gamma - D * s_gamma
        F = (f_n * n[0] + (-L * s_gamma - D * c_gamma), f_n * n[1], f_n * n[2])
        add_wrench(tau, r, F)


# --- 3.3 propeller ----------------------------------------------------------------------------

@kernel()
def table_thrust_n(rpm: float, speed_m_s: float, rpm_grid: np.ndarray, speed_grid_m_s: np.ndarray,
                   thrust_n: np.ndarray) -> float:
    """Thrust (N, +X body) from the 2-D table T(RPM, u_r), bilinear, clamped at the table edges."""
    rg, sg, T = rpm_grid, speed_grid_m_s, thrust_n
    rpm = min(max(rpm, rg[0]), rg[-1])
    s = min(max(speed_m_s, sg[0]), sg[-1])
    i = min(bisect(rg, rpm, True) - 1, len(rg) - 2)
    j = min(bisect(sg, s, True) - 1, len(sg) - 2)
    fr = (rpm - rg[i]) / (rg[i + 1] - rg[i])
    fs = (s - sg[j]) / (sg[j + 1] - sg[j])
    return ((1 - fr) * ((1 - fs) * T[i, j] + fs * T[i, j + 1])
            + fr * ((1 - fs) * T[i + 1, j] + fs * T[i + 1, j + 1]))


@kernel()
def tau_prop(tau: np.ndarray, rpm: float, u_r_m_s: float, rpm_grid: np.ndarray, speed_grid_m_s: np.ndarray,
             thrust_n: np.ndarray, roll_torque_nm_per_rpm: float) -> None:
    """τ (6,) = τ_prop (paper §3.3): thrust T(RPM, u_r) along +X, roll torque k·RPM."""
    for j in range(6):
        tau[j] = 0.0
    tau[0] = table_thrust_n(rpm, u_r_m_s, rpm_grid, speed_grid_m_s, thrust_n)
    tau[3] = roll_torque_nm_per_rpm * rpm


# --- 3.4 damping ------------------------------------------------------------------------------

@kernel()
def tau_damping(tau: np.ndarray, nu_r: np.ndarray, D_q: np.ndarray, D_l: np.ndarray, body_lift_kg_m: float,
                x_cp_m: float) -> None:
    """τ (6,) = F_D = D_q·(ν_r∘|ν_r|) + D_l·ν_r (paper §3.4) + hull lift at x_cp; see `forces.damping`."""
    for i in range(6):
        quadratic = 0.0  # (D_q·(ν_r∘|ν_r|))ᵢ
        for j in range(len(nu_r)):
            quadratic += D_q[i, j] * (nu_r[j] * abs(nu_r[j]))
        tau[i] = quadratic + row_dot(D_l, i, nu_r)
    c, x_cp = body_lift_kg_m * abs(nu_r[0]), x_cp_m
    f_y, f_z = c * (nu_r[1] + x_cp * nu_r[5]), c * (nu_r[2] - x_cp * nu_r[4])
    tau[1] += f_y
    tau[2] += f_z
    tau[4] -= x_cp * f_z
    tau[5] += x_cp * f_y


# --- 3.5 Coriolis and centripetal -------------------------------------------------------------

@kernel(inline="always")
def coriolis_matrix_into(C: np.ndarray, h: np.ndarray, M: np.ndarray, nu: np.ndarray) -> None:
    """C (6, 6) = C(ν) of `coriolis_matrix`, with h (6,) the momenta ½(M + Mᵀ)ν on the way."""
    for i in range(6):
        h[i] = 0.5 * (row_dot(M, i, nu) + row_dot(M.T, i, nu))
    skew_into(C[3:, :3], h[:3])
    skew_into(C[3:, 3:], h[3:])
    for i in range(3):
        for j in range(3):
            C[i, j] = 0.0
            C[3 + i, j] = -C[3 + i, j]          # −S(a)
            C[i, 3 + j] = C[3 + i, j]
            C[3 + i, 3 + j] = -C[3 + i, 3 + j]  # −S(b)


@kernel()
def coriolis_matrix(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν) from a 6×6 mass matrix (Fossen 2011/2021 Thm 3.2, ``m2c``), skew-symmetric:
    ``C = [[0, −S(M₁₁ν₁+M₁₂ν₂)], [−S(M₁₁ν₁+M₁₂ν₂), −S(M₂₁ν₁+M₂₂ν₂)]]`` with M symmetrised.

    C_RB(ν) = coriolis_matrix(M_RB, ν), C_A(ν_r) = coriolis_matrix(M_A, ν_r). Replaces the paper's
    Fig. 6, which is not skew-symmetric (docs/physics.md)."""
    C, h = np.empty((6, 6)), np.empty(6)
    coriolis_matrix_into(C, h, M, nu)
    return C


@kernel()
def coriolis_times_nu(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν)·ν for the mass matrix M (see :func:`coriolis_matrix`)."""
    out = np.empty(6)
    matvec_into(out, coriolis_matrix(M, nu), nu)
    return out


# the entries of C_A(ν) whose products with ν are the Munk moments, (m₁₁ − m₃₃)·u·w in pitch and
# (m₂₂ − m₁₁)·u·v in yaw, with their transposes (zeroed in pairs, C_A stays skew-symmetric)
MUNK_ENTRIES = ((4, 0), (4, 2), (5, 0), (5, 1))


@kernel()
def tau_coriolis(tau: np.ndarray, C: np.ndarray, h: np.ndarray, nu: np.ndarray, nu_r: np.ndarray,
                 vc_dot_body: np.ndarray, M_RB: np.ndarray, M_A: np.ndarray, munk_moments: bool) -> None:
    """τ (6,) = F_C = −C_RB(ν)ν − C_A(ν_r)ν_r + M_A[:, :3]·v̇_c (replaces the paper's Eq. 11); C (6, 6)
    and h (6,) are scratch. Without ``munk_moments`` (the paper's formulation: its Eq. 11 and Fig. 6
    have none) the entries of `MUNK_ENTRIES` of C_A and their transposes are zero, as in Fossen's
    remus100.py option."""
    coriolis_matrix_into(C, h, M_RB, nu)
    for i in range(6):
        tau[i] = -row_dot(C, i, nu)
    coriolis_matrix_into(C, h, M_A, nu_r)
    if not munk_moments:
        for i, j in MUNK_ENTRIES:
            C[i, j] = 0.0
            C[j, i] = 0.0
    for i in range(6):
        tau[i] = tau[i] - row_dot(C, i, nu_r) + row_dot(M_A, i, vc_dot_body)


# --- seafloor ---------------------------------------------------------------------------------

@kernel()
def touching_seafloor(depth_m: float, seafloor_depth_m: float, hull_radius_m: float) -> bool:
    """The hull reaches below the seafloor."""
    return depth_m + hull_radius_m > seafloor_depth_m


@kernel()
def tau_contact(tau: np.ndarray, R_nb: np.ndarray, depth_m: float, vel_ned: np.ndarray, seafloor_depth_m: float,
                hull_radius_m: float, stiffness_n_m: float, damping_n_s_m: float, friction_n_s_m: float) -> None:
    """τ (6,): seafloor contact at the CB, a one-sided spring-damper along NED down plus viscous
    friction, rotated into the body (``R_nbᵀ f_ned``); zero when clear."""
    for j in range(6):
        tau[j] = 0.0
    if not touching_seafloor(depth_m, seafloor_depth_m, hull_radius_m):
        return
    penetration = depth_m + hull_radius_m - seafloor_depth_m
    f_ned = (-friction_n_s_m * vel_ned[0], -friction_n_s_m * vel_ned[1],
             min(-(stiffness_n_m * penetration + damping_n_s_m * vel_ned[2]), 0.0))
    matvec_into(tau[:3], R_nb.T, f_ned)


# --- 3.6 equations of motion and the RK4 step (§4.2) ------------------------------------------

@kernel()
def eom_workspace() -> tuple:
    """Scratch for `equations_of_motion_into`, allocated once per caller: R_nb (3, 3), ν_r (6,),
    v̇_c in the body (3,), v_c and dv_c/dz in NED (3,), v_c in the body (3,), C (6, 6) and h (6,)
    of `coriolis_matrix_into`."""
    return (np.empty((3, 3)), np.empty(6), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
            np.empty((6, 6)), np.empty(6))


@kernel(inline="always")
def equations_of_motion_into(x_dot: np.ndarray, tau: np.ndarray, work: tuple, x: np.ndarray, u: np.ndarray,
                             vehicle: tuple, water: tuple) -> None:
    """x_dot (13,) = ẋ and tau (7, 6) = the wrenches of `FORCE_GROUPS` in order (the last row their
    sum) at state x under applied actuators u (paper Eq. 4, §3.6), with ``work`` from
    `eom_workspace`; no heap allocation. x_dot must not be x.

    ``vehicle`` and ``water`` are `packing.Vehicle` and `packing.Water` as plain tuples."""
    masses, hydrostatics, fins, propeller, damping, contact = vehicle
    M_RB, M_A, M_inv, munk_moments = masses
    rho_kg_m3, seafloor_depth_m, current_depths_m, current_ned_m_s, still_water = water
    R_nb, nu_r, vc_dot_body, vc_ned, dvc_dz, vc_body, C, h = work
    depth_m, q_nb, nu = x[2], x[3:7], x[7:13]
    v_body, omega = nu[:3], nu[3:]
    R_nb_into(R_nb, q_nb)
    vel_ned = x_dot[:3]
    matvec_into(vel_ned, R_nb, v_body)

    # the water-relative velocity ν_r and the current's rate of change seen in the body (physics.md §10);
    # in still water (v_c = 0 everywhere) ν_r = ν and v̇_c = 0 exactly, without the arithmetic on zeros
    for i in range(6):
        nu_r[i] = nu[i]
    for i in range(3):
        vc_dot_body[i] = 0.0
    if not still_water:
        current_into(vc_ned, dvc_dz, current_depths_m, current_ned_m_s, depth_m)
        matvec_into(vc_body, R_nb.T, vc_ned)
        for i in range(3):
            nu_r[i] -= vc_body[i]
        w = cross(omega, vc_body)
        vz = vel_ned[2]
        dvc_dt = (dvc_dz[0] * vz, dvc_dz[1] * vz, dvc_dz[2] * vz)
        for i in range(3):
            vc_dot_body[i] = -w[i] + row_dot(R_nb.T, i, dvc_dt)

    tau_hydrostatics(tau[0], R_nb, depth_m, *hydrostatics)
    tau_fins(tau[1], nu_r, u[1:5], rho_kg_m3, R_nb, depth_m, *fins)
    tau_prop(tau[2], u[0], nu_r[0], *propeller)
    tau_damping(tau[3], nu_r, *damping)
    tau_coriolis(tau[4], C, h, nu, nu_r, vc_dot_body, M_RB, M_A, munk_moments)
    tau_contact(tau[5], R_nb, depth_m, vel_ned, seafloor_depth_m, *contact)
    for j in range(6):
        tau[6, j] = tau[0, j] + tau[1, j] + tau[2, j] + tau[3, j] + tau[4, j] + tau[5, j]

    q_dot_into(x_dot[3:7], q_nb, omega)
    matvec_into(x_dot[7:], M_inv, tau[6])  # ν̇ = (M_RB + M_A)⁻¹ Σ τ


@kernel()
def equations_of_motion(x: np.ndarray, u: np.ndarray, vehicle: tuple, water: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ (13,), τ (7, 6)): `equations_of_motion_into` into new arrays."""
    x_dot, tau = np.empty(13), np.empty((7, 6))
    equations_of_motion_into(x_dot, tau, eom_workspace(), x, u, vehicle, water)
    return x_dot, tau


@kernel()
def rk4_workspace() -> tuple:
    """Scratch for `rk4_into`: the `eom_workspace`, the stage state (13,), the stages' ẋ k1…k4
    (4, 13) and τ (4, 7, 6)."""
    return eom_workspace(), np.empty(13), np.empty((4, 13)), np.empty((4, 7, 6))


@kernel()
def rk4_into(x_next: np.ndarray, k1: np.ndarray, tau1: np.ndarray, work: tuple, x: np.ndarray, u: np.ndarray,
             h: float, vehicle: tuple, water: tuple) -> None:
    """x_next = one RK4 step from x over h with u held, q_nb renormalised after it; k1, tau1 = the
    first stage's ẋ and τ. ``work`` from `rk4_workspace`; no heap allocation.

    The arithmetic of `integrators.rk4_step` over `equations_of_motion` (the same operations in the
    same order; tests/physics/test_kernels.py checks it against `rk4_step` over `derivatives`)."""
    eom, x_stage, k, tau_stage = work
    n = len(x)
    for i in range(n):
        x_stage[i] = x[i]
    for stage in range(4):  # a loop, so that the equations of motion are inlined once
        equations_of_motion_into(k[stage], tau_stage[stage], eom, x_stage, u, vehicle, water)
        if stage < 3:       # the next stage at x + (h/2)·k1, x + (h/2)·k2, x + h·k3
            c = h if stage == 2 else 0.5 * h
            for i in range(n):
                x_stage[i] = x[i] + c * k[stage, i]
    for i in range(n):
        x_next[i] = x[i] + (h / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        k1[i] = k[0, i]
    for g in range(7):
        for j in range(6):
            tau1[g, j] = tau_stage[0, g, j]
    q_norm = np.sqrt(dot(x_next[3:7], x_next[3:7]))
    for i in range(3, 7):
        x_next[i] /= q_norm


@kernel()
def rk4_kernel(x: np.ndarray, u: np.ndarray, h: float, vehicle: tuple,
               water: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x_next, k1, τ1) of `rk4_into`, in new arrays."""
    x_next, k1, tau1 = np.empty(13), np.empty(13), np.empty((7, 6))
    rk4_into(x_next, k1, tau1, rk4_workspace(), x, u, h, vehicle, water)
    return x_next, k1, tau1


@kernel()
def specific_force(x: np.ndarray, x_dot: np.ndarray, g_m_s2: float) -> np.ndarray:
    """v̇ + ω × v − R_nbᵀ g e₃ (m/s², body FRD): see `dynamics.specific_force_body`."""
    w_x_v = cross(x[10:13], x[7:10])
    R_nb = R_nb_of(x[3:7])
    f = np.empty(3)
    for i in range(3):
        f[i] = x_dot[7 + i] + w_x_v[i] - g_m_s2 * R_nb[2, i]
    return f


@kernel()
def sensor_path(x: np.ndarray, u: np.ndarray, vehicle: tuple, water: tuple,
                g_m_s2: float) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ (13,), specific force (3,) m/s² body FRD) at (x, u): `equations_of_motion` then
    `specific_force`, one call for the SITL loop's sensor path (`dynamics.sensor_path`)."""
    x_dot = equations_of_motion(x, u, vehicle, water)[0]
    return x_dot, specific_force(x, x_dot, g_m_s2)


# --- HIL integer fields (sitl/sim/hil/codec.py) -----------------------------------------------

@kernel()
def saturating_round(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Each value rounded half to even (Python's ``round``) and saturated into its integer field
    [lo, hi] (±inf to the bound); NaN → 0. int64 out."""
    out = np.empty(len(values), dtype=np.int64)
    for i in range(len(values)):
        v = values[i]
        if v != v:
            out[i] = 0
        elif v >= hi[i]:
            out[i] = int(hi[i])
        elif v <= lo[i]:
            out[i] = int(lo[i])
        else:
            out[i] = int(np.rint(v))
    return out


# --- actuators (sitl/plant/actuators.py) and the open-loop trajectory (§4.3) -------------------

@kernel(inline="always")
def actuator_into(out: np.ndarray, applied: np.ndarray, commanded: np.ndarray, h: float, limits: np.ndarray,
                  rate_limits: np.ndarray, time_constants_s: np.ndarray) -> None:
    """out = the applied actuators after h s following ``commanded``, per channel (out may be
    ``applied``): the command clipped to ±limit, a first-order lag exact over h
    (``a = 1 − e^(−h/τ)``, τ = 0 an ideal servo), the change limited to ±rate·h, the result
    clipped; see `actuators.actuator_step`. numba's ``min`` and ``max`` answer as Python's do for
    NaN, ±inf and ±0 (tests/physics/test_trajectory.py)."""
    for i in range(len(applied)):
        y, lim, tau = applied[i], limits[i], time_constants_s[i]
        c = min(max(commanded[i], -lim), lim)
        a = 1.0 if tau == 0.0 else 1.0 - math.exp(-h / tau)
        delta = a * (c - y)
        dmax = rate_limits[i] * h
        delta = max(-dmax, min(dmax, delta))
        out[i] = min(max(y + delta, -lim), lim)


@kernel()
def actuator_kernel(applied: np.ndarray, commanded: np.ndarray, h: float, limits: np.ndarray,
                    rate_limits: np.ndarray, time_constants_s: np.ndarray) -> np.ndarray:
    """`actuator_into`, into a new array."""
    out = np.empty(len(applied))
    actuator_into(out, applied, commanded, h, limits, rate_limits, time_constants_s)
    return out


@kernel(inline="always")
def all_finite(a: np.ndarray) -> bool:
    """Every element of a is finite (compiled, without np.isfinite's temporary array)."""
    for v in a:
        if not math.isfinite(v):
            return False
    return True


@kernel()
def trajectory_kernel(x0: np.ndarray, u0: np.ndarray, u_cmd: np.ndarray, h: float, vehicle: tuple, water: tuple,
                      limits: np.ndarray, rate_limits: np.ndarray,
                      time_constants_s: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The open loop over ``len(u_cmd) − 1`` steps of h: record k (0..N) follows u_cmd[k] with the
    actuators from the last applied u (u0 before record 0), then takes an RK4 step (`rk4_into`)
    from x_k, or, at k = N, only evaluates `equations_of_motion`. Returns (records, x (N+1, 13),
    u applied (N+1, 5), ẋ (N+1, 13) and τ (N+1, 7, 6) of each record's first stage); stops after
    record k, without keeping x_{k+1}, when x_{k+1} is not finite (``records`` = k + 1). One
    workspace for the whole loop: no heap allocation per step (the last record's few aside)."""
    n = len(u_cmd) - 1
    xs = np.empty((n + 1, 13))
    us = np.empty((n + 1, len(u0)))
    x_dots = np.empty((n + 1, 13))
    taus = np.empty((n + 1, 7, 6))
    work = rk4_workspace()
    x, x_next, applied = x0.copy(), np.empty(13), u0.copy()
    for k in range(n + 1):
        actuator_into(applied, applied, u_cmd[k], h, limits, rate_limits, time_constants_s)
        xs[k] = x
        us[k] = applied
        if k == n:
            x_dots[k], taus[k] = equations_of_motion(x, applied, vehicle, water)
            break
        rk4_into(x_next, x_dots[k], taus[k], work, x, applied, h, vehicle, water)
        if not all_finite(x_next):
            return k + 1, xs, us, x_dots, taus
        x, x_next = x_next, x
    return n + 1, xs, us, x_dots, taus


# --- the batch open loop (auv-sitl sweep) -------------------------------------------------------

@kernel(parallel=True)
def batch_trajectory_kernel(x0s: np.ndarray, u0: np.ndarray, u_cmd: np.ndarray, h: float, masses: tuple,
                            hydrostatics: tuple, fins: tuple, propeller: tuple, damping: tuple, contact: tuple,
                            water: tuple, limits: np.ndarray, rate_limits: np.ndarray, time_constants_s: np.ndarray,
                            every: int) -> tuple[np.ndarray, np.ndarray]:
    """N open loops at once: vehicle i is `trajectory_kernel` itself, from x0s[i] with the
    vehicle whose per-vehicle arrays are row i of the batched groups (a leading axis of length N
    on every field but the fin tables, the propeller grids, the Munk flag and the contact group, which all
    vehicles share), the same commanded u_cmd, water and actuators for all; the vehicles are
    spread over numba's threads (``prange``). Returns (records (N,), x (N, M, 13)): vehicle i's
    record count and its states at records 0, every, 2·every, … (M = N_steps // every + 1; rows
    past a diverged vehicle's last record are NaN)."""
    n_vehicles = x0s.shape[0]
    m = (len(u_cmd) - 1) // every + 1
    out = np.full((n_vehicles, m, 13), np.nan)
    records = np.zeros(n_vehicles, dtype=np.int64)
    M_RB, M_A, M_inv, munk_moments = masses
    W, B, r_g, r_b, hull_radius_m = hydrostatics
    r_fin, n_fin, area_m2, cl, cd, local_inflow, paper_lift = fins
    rpm_grid, speed_grid_m_s, thrust_n, roll_torque = propeller
    D_q, D_l, body_lift, x_cp = damping
    for i in prange(n_vehicles):
        vehicle = ((M_RB[i], M_A[i], M_inv[i], munk_moments), (W[i], B[i], r_g[i], r_b[i], hull_radius_m[i]),
                   (r_fin[i], n_fin[i], area_m2[i], cl, cd, local_inflow, paper_lift),
                   (rpm_grid, speed_grid_m_s, thrust_n[i], roll_torque[i]), (D_q[i], D_l[i], body_lift[i], x_cp[i]),
                   contact)
        n_rec, xs, _, _, _ = trajectory_kernel(x0s[i], u0, u_cmd, h, vehicle, water, limits, rate_limits,
                                               time_constants_s)
        records[i] = n_rec
        for j in range(m):
            if j * every < n_rec:
                out[i, j] = xs[j * every]
    return records, out
