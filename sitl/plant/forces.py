"""The five force groups of the paper's §3 (plus seafloor contact): the public functions.

Every group returns a body-frame wrench ``τ = [X, Y, Z, K, M, N]`` (N, N·m) about the body origin
(the centre of buoyancy), on the right-hand side of ``(M_RB + M_A) ν̇ = Σ τ`` (paper Eq. 4).
Velocities: ``nu`` is relative to the earth, ``nu_r`` relative to the water
(``ν_r = ν − [R_nbᵀ v_c; 0]``). Deviations from the paper are listed in docs/physics.md; the ones
that change behaviour are vehicle-file options.

Each group is written once, as a compiled kernel ``tau_*(tau, …)`` in `sitl.plant.model` that
writes its wrench into the 6-vector ``tau`` (the equations of motion pass a row of their (7, 6)
τ), over numpy arrays and the vehicle's numbers for that group (the fields of the matching
`sitl.plant.packing` tuple, in order); these functions (``hydrostatics(R_nb, depth_m, params)``,
…) only pack their arguments for them and return a new array. ``coriolis_matrix``,
``coriolis_times_nu``, ``fin_coefficients`` and ``submerged_fraction`` are the kernels themselves.
"""

from __future__ import annotations

import numpy as np

from sitl.plant.environment import Environment
from sitl.plant.model import (coriolis_matrix, coriolis_times_nu, fin_coefficients, submerged_fraction,
                              tau_contact, tau_coriolis, tau_damping, tau_fins, tau_hydrostatics,
                              tau_prop, touching_seafloor)
from sitl.plant.packing import vehicle_arrays, water_arrays
from sitl.plant.params import VehicleParams


def _vec(a: object) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


# --- 3.1 hydrostatics ---------------------------------------------------------------------------

def hydrostatics(R_nb: np.ndarray, depth_m: float, params: VehicleParams) -> np.ndarray:
    """F_H (paper §3.1, Eq. 5-6): weight at the CG, buoyancy at the CB, rotated into the body.

    Buoyancy scales with the submerged fraction of the hull, so the vehicle floats at the surface
    instead of flying out of the water (docs/physics.md "free surface")."""
    tau = np.empty(6)
    tau_hydrostatics(tau, _vec(R_nb), float(depth_m), *vehicle_arrays(params).hydrostatics)
    return tau


# --- 3.2 fins -----------------------------------------------------------------------------------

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
    R = np.eye(3) if R_nb is None else _vec(R_nb)
    tau = np.empty(6)
    tau_fins(tau, _vec(nu_r), _vec(fin_rad), float(rho_kg_m3), R, float(depth_m), *vehicle_arrays(params).fins)
    return tau


# --- 3.3 propeller ------------------------------------------------------------------------------

def propeller(rpm: float, u_r_m_s: float, params: VehicleParams) -> np.ndarray:
    """F_P (paper §3.3): thrust along +X at the shaft, roll torque proportional to RPM."""
    tau = np.empty(6)
    tau_prop(tau, float(rpm), float(u_r_m_s), *vehicle_arrays(params).propeller)
    return tau


# --- 3.4 damping --------------------------------------------------------------------------------

def damping(nu_r: np.ndarray, params: VehicleParams) -> np.ndarray:
    """F_D = D_q·(ν_r∘|ν_r|) + D_l·ν_r (paper §3.4), plus hull lift.

    Hull (body) lift is a cross-flow force at the hull's centre of pressure x_cp,
    ``F = Y_uvl·|u|·(v + x_cp r, w − x_cp q)``; written at x_cp it never does positive work.
    It stands in for the speed-scheduled Y_uv, Z_uw, M_uw, N_uv terms of Prestero (2001)."""
    tau = np.empty(6)
    tau_damping(tau, _vec(nu_r), *vehicle_arrays(params).damping)
    return tau


# --- 3.5 Coriolis and centripetal ---------------------------------------------------------------

def coriolis(nu: np.ndarray, nu_r: np.ndarray, vc_dot_body: np.ndarray | None, params: VehicleParams) -> np.ndarray:
    """F_C = −C_RB(ν)ν − C_A(ν_r)ν_r (replaces the paper's Eq. 11; Fossen 2021 §10.3).

    With a current, the added mass is accelerated relative to the water: ``vc_dot_body`` is the
    rate of change of the current velocity seen in the body frame, entering as −M_A[:, :3]·(−v̇_c)."""
    vc = np.zeros(3) if vc_dot_body is None else _vec(vc_dot_body)
    m = vehicle_arrays(params).masses
    tau = np.empty(6)
    tau_coriolis(tau, np.empty((6, 6)), np.empty(6), _vec(nu), _vec(nu_r), vc, m.M_RB, m.M_A, m.munk_moments)
    return tau


# --- seafloor -----------------------------------------------------------------------------------

def seafloor_contact(R_nb: np.ndarray, depth_m: float, vel_ned: np.ndarray, params: VehicleParams,
                     env: Environment) -> np.ndarray | None:
    """A one-sided spring-damper with viscous friction when the hull touches the seafloor; None
    when clear. Acts at the CB (no torque): a floor to rest on, not a collision model."""
    contact, floor = vehicle_arrays(params).contact, water_arrays(env).seafloor_depth_m
    if not touching_seafloor(float(depth_m), floor, contact.hull_radius_m):
        return None
    tau = np.empty(6)
    tau_contact(tau, _vec(R_nb), float(depth_m), _vec(vel_ned), floor, *contact)
    return tau
