"""The five force groups of the paper's §3 (plus seafloor contact), as pure functions.

Every function returns a body-frame wrench ``[X, Y, Z, K, M, N]`` (N, N·m) about the body origin
(the centre of buoyancy). Velocities: ``nu`` is relative to the earth, ``nu_r`` relative to the
water (``nu_r = nu − [R_nbᵀ v_current; 0]``). Deviations from the paper are listed in
docs/physics.md; the ones that change behaviour are vehicle-file options.

3-vectors are handled as plain floats: for this size pure-Python arithmetic is faster than numpy.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.environment import Environment
from sitl.params import FIN_TABLE_STEP_RAD, VehicleParams


def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


# --- 3.1 hydrostatics ---------------------------------------------------------------------------

def submerged_fraction(depth_m: float, hull_radius_m: float) -> float:
    """Fraction of the hull's cross-section below the free surface, for a level hull whose axis
    is ``depth_m`` below it (segment area of a circle). 1 when fully submerged, 0 in the air."""
    h = hull_radius_m + depth_m
    if h >= 2.0 * hull_radius_m:
        return 1.0
    if h <= 0.0:
        return 0.0
    R = hull_radius_m
    area = R * R * math.acos((R - h) / R) - (R - h) * math.sqrt(max(2.0 * R * h - h * h, 0.0))
    return min(max(area / (math.pi * R * R), 0.0), 1.0)


def hydrostatics(R_nb: np.ndarray, depth_m: float, params: VehicleParams) -> np.ndarray:
    """F_H (paper §3.1, Eq. 5-6): weight at the CG, buoyancy at the CB, rotated into the body.

    Buoyancy scales with the submerged fraction of the hull, so the vehicle floats at the surface
    instead of flying out of the water (docs/physics.md "free surface")."""
    k0, k1, k2 = R_nb[2, 0], R_nb[2, 1], R_nb[2, 2]  # NED down axis in body = R_nbᵀ e3
    W = params.weight_n
    B = params.buoyancy_n * submerged_fraction(depth_m, params.hull_radius_m)
    fg = (W * k0, W * k1, W * k2)
    fb = (-B * k0, -B * k1, -B * k2)
    g0, g1, g2 = params.r_g_m
    b0, b1, b2 = params.r_b_m
    tg = _cross(g0, g1, g2, *fg)
    tb = _cross(b0, b1, b2, *fb)
    return np.array([fg[0] + fb[0], fg[1] + fb[1], fg[2] + fb[2], tg[0] + tb[0], tg[1] + tb[1], tg[2] + tb[2]])


# --- 3.2 fins -----------------------------------------------------------------------------------

def _coeffs(alpha: float, params: VehicleParams) -> tuple[float, float]:
    """Fin (C_L, C_D) at angle of attack α (rad): C_L odd, C_D even, held beyond the table.
    Looks up the resampled table of :class:`sitl.params.FinAero` (C_L includes the 3-D factor)."""
    aero = params.fin_aero
    cl_t, cd_t = aero.dense_cl, aero.dense_cd  # type: ignore[attr-defined]
    x = abs(alpha) / FIN_TABLE_STEP_RAD
    i = int(x)
    if i >= len(cl_t) - 1:
        cl, cd = cl_t[-1], cd_t[-1]
    else:
        f = x - i
        cl = cl_t[i] + f * (cl_t[i + 1] - cl_t[i])
        cd = cd_t[i] + f * (cd_t[i + 1] - cd_t[i])
    return (cl if alpha >= 0 else -cl), cd


FIN_SURFACE_BAND_M = 0.05  # a fin's lift fades from full to zero as its centre of pressure rises through ±5 cm of the surface


def fin_forces(nu_r: np.ndarray, fin_rad: np.ndarray, params: VehicleParams, rho_kg_m3: float,
               R_nb: np.ndarray | None = None, depth_m: float = np.inf) -> np.ndarray:
    """F_F (paper §3.2, Eq. 7-8): lift and drag of each fin at its centre of pressure, summed.

    ``fin_rad`` are the four applied deflections (HIL order). Two options per vehicle
    (``[fins] lift_model`` / ``inflow``):

    * inflow ``local``: each fin sees the water velocity at its centre of pressure,
      ``v_fin = v_r + ω × r_fin``; α = δ − atan2(v_fin·n, u_fin); lift ⟂ the inflow, drag along it.
      This gives the tail's stabilising (weathercock) moment and fin damping in p, q, r.
    * inflow ``deflection`` (the paper): α = δ, speed = u_r, lift along the fin normal, drag −X.
    * lift_model ``conventional``: L = ½ρV²A·C_L(α); ``paper``: L = ½ρV²A·|sin α|·C_L(α)
      (Eq. 7 as printed; likewise drag, Eq. 8).

    A fin whose centre of pressure is out of the water (given ``R_nb`` and ``depth_m``) makes no
    force; across a ±5 cm band around the surface its force fades linearly.
    """
    aero = params.fin_aero
    local = aero.inflow == "local"
    paper_lift = aero.lift_model == "paper"
    u, v, w, p, q, r = nu_r
    X = Y = Z = K = M = N = 0.0
    for i, fin in enumerate(params.fins):
        rx, ry, rz = fin.position_m
        n0, n1, n2 = fin.lift_axis  # n0 == 0 (validated)
        if local:
            c = _cross(p, q, r, rx, ry, rz)
            vx, vy, vz = u + c[0], v + c[1], w + c[2]
            vn = vy * n1 + vz * n2
            V2 = vx * vx + vn * vn
            if V2 == 0.0:
                continue
            gamma = math.atan2(vn, vx)
            alpha = fin_rad[i] - gamma
            sg, cg = math.sin(gamma), math.cos(gamma)
        else:
            V2 = u * u
            if V2 == 0.0:
                continue
            alpha = fin_rad[i]
            sg, cg = 0.0, 1.0
        cl, cd = _coeffs(alpha, params)
        qA = 0.5 * rho_kg_m3 * V2 * fin.area_m2
        if depth_m < 1.0:  # near the surface: is this fin in the water?
            fin_depth = depth_m + R_nb[2, 0] * rx + R_nb[2, 1] * ry + R_nb[2, 2] * rz
            wet = (fin_depth + FIN_SURFACE_BAND_M) / (2.0 * FIN_SURFACE_BAND_M)
            if wet <= 0.0:
                continue
            if wet < 1.0:
                qA *= wet
        if paper_lift:
            qA *= abs(math.sin(alpha))
        L, D = qA * cl, qA * cd
        # lift direction l = −sinγ x̂ + cosγ n, drag along −(cosγ x̂ + sinγ n)
        fx = -L * sg - D * cg
        fn = L * cg - D * sg
        fy, fz = fn * n1, fn * n2
        t = _cross(rx, ry, rz, fx, fy, fz)
        X += fx
        Y += fy
        Z += fz
        K += t[0]
        M += t[1]
        N += t[2]
    return np.array([X, Y, Z, K, M, N])


# --- 3.3 propeller ------------------------------------------------------------------------------

def propeller_thrust_n(rpm: float, speed_m_s: float, params: VehicleParams) -> float:
    """Thrust (N, +X body) from the vehicle's 2-D table over RPM and through-water speed,
    bilinear, clamped at the table edges."""
    pr = params.propeller
    rg, sg, T = pr.rpm_grid, pr.speed_grid_m_s, pr.thrust_n
    rpm = min(max(rpm, rg[0]), rg[-1])
    s = min(max(speed_m_s, sg[0]), sg[-1])
    i = min(int(np.searchsorted(rg, rpm, side="right")) - 1, len(rg) - 2)
    j = min(int(np.searchsorted(sg, s, side="right")) - 1, len(sg) - 2)
    fr = (rpm - rg[i]) / (rg[i + 1] - rg[i])
    fs = (s - sg[j]) / (sg[j + 1] - sg[j])
    return float((1 - fr) * ((1 - fs) * T[i, j] + fs * T[i, j + 1]) + fr * ((1 - fs) * T[i + 1, j] + fs * T[i + 1, j + 1]))


def propeller(rpm: float, u_r_m_s: float, params: VehicleParams) -> np.ndarray:
    """F_P (paper §3.3): thrust along +X at the shaft, roll torque proportional to RPM."""
    return np.array([propeller_thrust_n(rpm, u_r_m_s, params), 0.0, 0.0,
                     params.propeller.roll_torque_nm_per_rpm * rpm, 0.0, 0.0])


# --- 3.4 damping --------------------------------------------------------------------------------

def damping(nu_r: np.ndarray, params: VehicleParams) -> np.ndarray:
    """F_D = D_q·(ν_r∘|ν_r|) + D_l·ν_r (paper §3.4), plus hull lift.

    Hull (body) lift is a cross-flow force at the hull's centre of pressure x_cp,
    ``F = Y_uvl·|u|·(v + x_cp r, w − x_cp q)``; written at x_cp it never does positive work.
    It stands in for the speed-scheduled Y_uv, Z_uw, M_uw, N_uv terms of Prestero (2001)."""
    F = params.D_q @ (nu_r * np.abs(nu_r)) + params.D_l @ nu_r
    u, v, w, p, q, r = nu_r
    c, xcp = params.body_lift_kg_m * abs(u), params.body_lift_x_cp_m
    fy, fz = c * (v + xcp * r), c * (w - xcp * q)
    F[1] += fy
    F[2] += fz
    F[4] -= xcp * fz
    F[5] += xcp * fy
    return F


# --- 3.5 Coriolis and centripetal ---------------------------------------------------------------

def coriolis_matrix(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν) from a 6×6 mass matrix (Fossen 2011/2021 Thm 3.2, ``m2c``), skew-symmetric.

    Replaces the paper's Fig. 6, which is not skew-symmetric (docs/physics.md)."""
    from sitl.frames import skew

    Ms = 0.5 * (M + M.T)
    a = Ms[:3, :3] @ nu[:3] + Ms[:3, 3:] @ nu[3:]
    b = Ms[3:, :3] @ nu[:3] + Ms[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -skew(a)
    C[3:, :3] = -skew(a)
    C[3:, 3:] = -skew(b)
    return C


def coriolis_times_nu(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν)·ν without building C: [ω×a; v×a + ω×b] with a, b the momenta of M (symmetric)."""
    a = M[:3] @ nu
    b = M[3:] @ nu
    u, v, w, p, q, r = nu
    t = _cross(p, q, r, a[0], a[1], a[2])
    s1 = _cross(u, v, w, a[0], a[1], a[2])
    s2 = _cross(p, q, r, b[0], b[1], b[2])
    return np.array([t[0], t[1], t[2], s1[0] + s2[0], s1[1] + s2[1], s1[2] + s2[2]])


def coriolis(nu: np.ndarray, nu_r: np.ndarray, vc_dot_body: np.ndarray | None, params: VehicleParams) -> np.ndarray:
    """F_C = −C_RB(ν)ν − C_A(ν_r)ν_r (replaces the paper's Eq. 11; Fossen 2021 §10.3).

    With a current, the added mass is accelerated relative to the water: ``vc_dot_body`` is the
    rate of change of the current velocity seen in the body frame, entering as −M_A[:, :3]·(−v̇_c)."""
    F = -coriolis_times_nu(params.M_rb, nu)
    if nu_r is nu:
        F -= coriolis_times_nu(params.M_a, nu)
    else:
        F -= coriolis_times_nu(params.M_a, nu_r)
    if vc_dot_body is not None:
        F += params.M_a[:, :3] @ vc_dot_body
    return F


# --- seafloor -----------------------------------------------------------------------------------

def seafloor_contact(R_nb: np.ndarray, depth_m: float, vel_ned: np.ndarray, params: VehicleParams,
                     env: Environment) -> np.ndarray | None:
    """A one-sided spring-damper with viscous friction when the hull touches the seafloor; None
    when clear. Acts at the CB (no torque): a floor to rest on, not a collision model."""
    pen = depth_m + params.hull_radius_m - env.seafloor_depth_m
    if pen <= 0.0:
        return None
    fz = -(params.contact_stiffness_n_m * pen + params.contact_damping_n_s_m * vel_ned[2])
    fz = min(fz, 0.0)
    c = params.contact_friction_n_s_m
    f_ned = np.array([-c * vel_ned[0], -c * vel_ned[1], fz])
    f_b = R_nb.T @ f_ned
    return np.array([f_b[0], f_b[1], f_b[2], 0.0, 0.0, 0.0])
