"""The floating equilibrium: where a buoyant vehicle at rest sits at the surface (issue 13).

At rest no hydrodynamic force acts, so the equilibrium is the hydrostatics' alone (paper §3.1 with
the free-surface buoyancy of docs/physics.md item 11): the buoyancy of the submerged part of the
hull, ``B·f(depth)``, carries the weight, ``B·f = W``, and the attitude puts the CG straight below
the CB, so their moments cancel: ``R_nbᵀ e₃ ∥ r_g − r_b``. A vehicle that is not buoyant (W ≥ B)
has no floating equilibrium.
"""

from __future__ import annotations

import math

import numpy as np
from sitl.plant import model, state
from sitl.plant.model import submerged_fraction
from sitl.plant.params import VehicleParams
from sitl.plant.stored import stored


def floating_attitude_rad(params: VehicleParams) -> tuple[float, float]:
    """(roll, pitch) in rad that put the CG straight below the CB; level when they coincide."""
    d = params.r_g_m - params.r_b_m
    n = float(np.linalg.norm(d))
    if n == 0.0 or d[2] <= 0.0:
        return 0.0, 0.0
    d = d / n  # = R_nbᵀ e₃ = (−sin θ, sin φ cos θ, cos φ cos θ)
    return math.atan2(float(d[1]), float(d[2])), -math.asin(float(d[0]))


def floating_depth_m(params: VehicleParams) -> float | None:
    """Depth of the body origin (m, + down) where the submerged part of the hull carries the weight;
    None when the vehicle does not float (W ≥ B)."""
    ratio = params.weight_n / params.buoyancy_n
    if ratio >= 1.0:
        return None
    R = params.hull_radius_m
    # computed once per (ratio, R) and stored (`sitl.plant.stored`): a run need not import scipy
    return float(stored("floating_depth", (ratio, R), lambda: np.array(_waterline_m(ratio, R)),
                        code=(__file__, model.__file__)))


def _waterline_m(ratio: float, R: float) -> float:
    from scipy.optimize import brentq

    return float(brentq(lambda z: submerged_fraction(z, R) - ratio, -R, R, xtol=1e-14, rtol=1e-14))


def floating_state(params: VehicleParams, north_m: float = 0.0, east_m: float = 0.0,
                   heading_rad: float = 0.0) -> np.ndarray | None:
    """The state (13,) of the vehicle at rest at its floating waterline and attitude, or None when
    it does not float."""
    depth = floating_depth_m(params)
    if depth is None:
        return None
    roll, pitch = floating_attitude_rad(params)
    return state.make_state((north_m, east_m, depth), (roll, pitch, heading_rad))


def surface_start(params: VehicleParams, x0: np.ndarray) -> np.ndarray:
    """``x0`` moved to the floating equilibrium if it is a start at rest, level, at or above the
    surface (depth ≤ 0), keeping its position and heading; any other start unchanged. A vehicle
    that does not float keeps ``x0``."""
    roll, pitch, heading = state.euler_rad(x0)
    at_rest = not np.any(x0[state.NU])
    if not (x0[2] <= 0.0 and at_rest and roll == 0.0 and pitch == 0.0):
        return x0
    floating = floating_state(params, float(x0[0]), float(x0[1]), float(heading))
    return x0 if floating is None else floating
