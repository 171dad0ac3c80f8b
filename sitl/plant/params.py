"""Vehicle parameters: frozen, validated data loaded from a TOML file per vehicle.

``load_vehicle("etv")`` loads ``sitl/plant/vehicles/etv.toml``; a path loads any file. Every problem in
a file is a :class:`VehicleFileError` whose one-line message names the file and the key
(``etv.toml: key 'mass.mass_kg': must be > 0``). The file format is documented in
``docs/vehicle_files.md``; the physics that uses each value in ``docs/physics.md``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from sitl.errors import SitlError
from sitl.plant.frames import skew as skew_kernel
from sitl.plant.model import FIN_TABLE_STEP_RAD
from sitl.plant.stored import stored

# Reading a vehicle runs the skew kernel's own source uncompiled (numba's `py_func`): its first
# compiled call would load numba's CPU target (≈ 0.3–0.5 s) in every process that only reads a
# vehicle file (the launcher before it starts anything, the log tools). Element copies and
# negations: the same numbers either way.
skew = skew_kernel.py_func

VEHICLE_DIR = Path(__file__).parent / "vehicles"
LIFT_MODELS = ("conventional", "paper")
INFLOW_MODELS = ("local", "deflection")
# a formulation: the fin lift model, the fin inflow and whether C_A keeps the Munk moments
# (docs/physics.md "The paper's formulation"); "file" keeps the vehicle file's own fin model
FORMULATIONS: Mapping[str, tuple[str | None, str | None, bool]] = MappingProxyType({
    "consistent": (None, None, True),
    "paper": ("paper", "deflection", False),
})


class VehicleFileError(SitlError, ValueError):
    """A vehicle file problem; the message is one line naming the file and key."""


@dataclass(frozen=True)
class FinParams:
    """One control fin. ``lift_axis`` is the body direction of its lift for a positive deflection
    at forward speed (rudders −y, elevators +z: docs/architecture.md)."""

    name: str
    position_m: np.ndarray          # centre of pressure, body FRD about the CB, m
    lift_axis: np.ndarray           # unit vector, body FRD
    area_m2: float
    max_deflection_rad: float
    rate_limit_rad_s: float
    time_constant_s: float




@dataclass(frozen=True)
class FinAero:
    """Section coefficients shared by the fins, against angle of attack (odd C_L, even C_D).

    The file's table is kept as given (``alpha_rad``, ``cl``, ``cd``) and resampled once, through
    a monotone cubic (PCHIP), onto a uniform 0.05° grid (:func:`resampled_fin_tables`, C_L already
    times ``cl_3d_factor``; done once per vehicle when it is packed for the kernels): the force
    model then looks coefficients up in O(1) without the slope jumps of straight-line
    interpolation between the file's nodes, which would cost RK4 its fourth order whenever an
    angle of attack crosses a node."""

    lift_model: str                 # "conventional": ½ρV²A·C_L(α); "paper": Eq. 7-8 with |sin α|
    inflow: str                     # "local": α = δ − inflow angle; "deflection": α = δ (paper)
    alpha_rad: np.ndarray           # ascending, starting at 0
    cl: np.ndarray
    cd: np.ndarray
    cl_3d_factor: float


def resampled_fin_tables(aero: FinAero) -> tuple[np.ndarray, np.ndarray]:
    """(C_L, C_D) of ``aero`` on the uniform ``FIN_TABLE_STEP_RAD`` grid from α = 0 (C_L already
    times ``cl_3d_factor``), through a monotone cubic mirrored about 0 (odd C_L, even C_D).
    Computed once per table content and stored (`sitl.plant.stored`): a run reads the same bits
    without importing scipy."""
    tables = stored("fin_tables", (aero.alpha_rad, aero.cl, aero.cd, aero.cl_3d_factor, FIN_TABLE_STEP_RAD),
                    lambda: np.stack(_pchip_fin_tables(aero)), code=(__file__,))
    return tables[0], tables[1]


def _pchip_fin_tables(aero: FinAero) -> tuple[np.ndarray, np.ndarray]:
    from scipy.interpolate import PchipInterpolator

    n = int(math.ceil(aero.alpha_rad[-1] / FIN_TABLE_STEP_RAD)) + 1
    grid = np.minimum(np.arange(n) * FIN_TABLE_STEP_RAD, aero.alpha_rad[-1])
    a = np.concatenate((-aero.alpha_rad[:0:-1], aero.alpha_rad))
    cl = PchipInterpolator(a, np.concatenate((-aero.cl[:0:-1], aero.cl)))(grid) * aero.cl_3d_factor
    cd = PchipInterpolator(a, np.concatenate((aero.cd[:0:-1], aero.cd)))(grid)
    return cl, cd


@dataclass(frozen=True)
class PropellerParams:
    max_rpm: float
    rpm_grid: np.ndarray            # ascending, may include negative (astern)
    speed_grid_m_s: np.ndarray      # ascending through-water speed u_r
    thrust_n: np.ndarray            # shape (len(rpm_grid), len(speed_grid)), +X body
    roll_torque_nm_per_rpm: float   # paper §3.3 (−0.0006 N·m/RPM for the ETV)
    time_constant_s: float
    rate_limit_rpm_s: float
    cruise_rpm: float               # the vehicle's design cruise (optional key; default max_rpm / 2)


@dataclass(frozen=True)
class VehicleParams:
    """Everything the force model needs for one vehicle (paper §2-§3)."""

    name: str
    source: str
    source_text: str
    description: str
    length_m: float
    diameter_m: float
    mass_kg: float
    weight_n: float
    buoyancy_n: float
    r_g_m: np.ndarray               # CG about the body origin (CB), FRD
    r_b_m: np.ndarray               # CB about the body origin (zero by convention)
    inertia_cg_kgm2: np.ndarray     # 3×3 inertia tensor about the CG
    M_rb: np.ndarray                # 6×6 rigid-body mass matrix about the CB (paper Fig. 2)
    M_a: np.ndarray                 # 6×6 added mass (positive; M_A = −[X_u̇ …])
    M_inv: np.ndarray               # (M_rb + M_a)⁻¹
    D_l: np.ndarray                 # 6×6 linear damping, F = D_l ν (negative = dissipative)
    D_q: np.ndarray                 # 6×6 quadratic damping, F = D_q (ν∘|ν|)
    body_lift_kg_m: float           # Y_uvl = Z_uwl (negative), force = coeff·|u|·v_cross at x_cp
    body_lift_x_cp_m: float
    fins: tuple[FinParams, ...]
    fin_aero: FinAero
    propeller: PropellerParams
    contact_stiffness_n_m: float
    contact_damping_n_s_m: float
    contact_friction_n_s_m: float
    sensors: Mapping[str, Any]
    munk_moments: bool = True       # C_A with its Munk moments; False in the paper's formulation

    @property
    def fin_max_rad(self) -> np.ndarray:
        """(4,) fin deflection limits, rad."""
        return np.array([f.max_deflection_rad for f in self.fins])

    @property
    def hull_radius_m(self) -> float:
        return 0.5 * self.diameter_m

    def __post_init__(self) -> None:
        for arr in (self.r_g_m, self.r_b_m, self.inertia_cg_kgm2, self.M_rb, self.M_a, self.M_inv,
                    self.D_l, self.D_q):
            arr.setflags(write=False)


# ----------------------------------------------------------------------------------------------
# loading and validation


class _Reader:
    """Walks a parsed TOML table, remembering which keys were used, raising one-line errors."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.used: set[str] = set()

    def fail(self, key: str, problem: str) -> VehicleFileError:
        return VehicleFileError(f"{self.source}: key '{key}': {problem}")

    def get(self, table: Mapping[str, Any], key: str, path: str, default: Any = ...) -> Any:
        full = f"{path}.{key}" if path else key
        self.used.add(full)
        if key not in table:
            if default is ...:
                raise self.fail(full, "missing")
            return default
        return table[key]

    def table(self, t: Mapping[str, Any], key: str, path: str = "", optional: bool = False) -> Mapping[str, Any]:
        v = self.get(t, key, path, {} if optional else ...)
        if not isinstance(v, Mapping):
            raise self.fail(f"{path}.{key}" if path else key, "must be a table")
        return v

    def number(self, t: Mapping[str, Any], key: str, path: str, *, positive: bool = False,
               nonneg: bool = False, default: Any = ...) -> float:
        full = f"{path}.{key}" if path else key
        v = self.get(t, key, path, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(full, f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.fail(full, "must be finite")
        if positive and v <= 0:
            raise self.fail(full, f"must be > 0, got {v:g}")
        if nonneg and v < 0:
            raise self.fail(full, f"must be >= 0, got {v:g}")
        return v

    def string(self, t: Mapping[str, Any], key: str, path: str, choices: tuple[str, ...] | None = None,
               default: Any = ...) -> str:
        full = f"{path}.{key}" if path else key
        v = self.get(t, key, path, default)
        if not isinstance(v, str):
            raise self.fail(full, f"must be a string, got {v!r}")
        if choices and v not in choices:
            raise self.fail(full, f"must be one of {', '.join(choices)}; got '{v}'")
        return v

    def array(self, t: Mapping[str, Any], key: str, path: str, shape: tuple[int, ...] | None = None,
              ndim: int = 1, default: Any = ...) -> np.ndarray:
        full = f"{path}.{key}" if path else key
        v = self.get(t, key, path, default)
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(full, "must be an array of numbers (rows of equal length)") from None
        if a.ndim != (len(shape) if shape else ndim):
            want = "x".join(map(str, shape)) if shape else f"{ndim}-D"
            raise self.fail(full, f"wrong shape {'x'.join(map(str, a.shape)) or 'scalar'}, expected {want}")
        if shape and a.shape != shape:
            raise self.fail(full, f"wrong shape {'x'.join(map(str, a.shape))}, expected {'x'.join(map(str, shape))}")
        if not np.all(np.isfinite(a)):
            raise self.fail(full, "must contain only finite numbers")
        return a

    def check_unknown(self, t: Mapping[str, Any], path: str, free: tuple[str, ...] = ()) -> None:
        for k, v in t.items():
            full = f"{path}.{k}" if path else k
            if k in free:
                continue
            if full not in self.used:
                raise self.fail(full, "unknown key")
            if isinstance(v, Mapping):
                self.check_unknown(v, full)


def rigid_body_mass_matrix(mass_kg: float, r_g_m: np.ndarray, inertia_cg_kgm2: np.ndarray) -> np.ndarray:
    """M_RB about the CB (Fossen 2021 eq. 3.44): [[m I, −m S(r_g)], [m S(r_g), I_g − m S(r_g)²]].

    This is the paper's Fig. 2 with the inertia moved from the CG to the CB (parallel axes)."""
    S = skew(r_g_m)
    M = np.zeros((6, 6))
    M[:3, :3] = mass_kg * np.eye(3)
    M[:3, 3:] = -mass_kg * S
    M[3:, :3] = mass_kg * S
    M[3:, 3:] = inertia_cg_kgm2 - mass_kg * S @ S
    return M


def _fin(r: _Reader, t: Mapping[str, Any], path: str) -> FinParams:
    axis = r.array(t, "lift_axis", path, (3,))
    n = float(np.linalg.norm(axis))
    if n == 0:
        raise r.fail(f"{path}.lift_axis", "must not be zero")
    if abs(axis @ np.array([1.0, 0.0, 0.0])) > 1e-9 * n:
        raise r.fail(f"{path}.lift_axis", "must be perpendicular to the body x axis")
    max_deg = r.number(t, "max_deflection_deg", path, positive=True)
    if max_deg >= 90:
        raise r.fail(f"{path}.max_deflection_deg", f"must be < 90, got {max_deg:g}")
    return FinParams(
        name=r.string(t, "name", path),
        position_m=r.array(t, "position_m", path, (3,)),
        lift_axis=axis / n,
        area_m2=r.number(t, "area_m2", path, positive=True),
        max_deflection_rad=math.radians(max_deg),
        rate_limit_rad_s=math.radians(r.number(t, "rate_limit_deg_s", path, positive=True)),
        time_constant_s=r.number(t, "time_constant_s", path, nonneg=True),
    )


def load_vehicle_text(text: str, source: str) -> VehicleParams:
    """Parse and validate a vehicle TOML text; ``source`` names it in errors."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise VehicleFileError(f"{source}: not valid TOML: {e}") from None
    r = _Reader(source)

    name = r.string(doc, "name", "")
    description = r.string(doc, "description", "", default="")

    hull = r.table(doc, "hull")
    length = r.number(hull, "length_m", "hull", positive=True)
    diameter = r.number(hull, "diameter_m", "hull", positive=True)

    mt = r.table(doc, "mass")
    mass = r.number(mt, "mass_kg", "mass", positive=True)
    weight = r.number(mt, "weight_n", "mass", positive=True)
    buoyancy = r.number(mt, "buoyancy_n", "mass", positive=True)
    r_g = r.array(mt, "cg_m", "mass", (3,))
    r_b = r.array(mt, "cb_m", "mass", (3,))
    inertia = r.array(mt, "inertia_kgm2", "mass", (3, 3))
    ref = r.string(mt, "inertia_reference", "mass", ("cg", "origin"))
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, abs(inertia).max())):
        raise r.fail("mass.inertia_kgm2", "must be symmetric")
    S = skew(r_g)
    inertia_cg = inertia if ref == "cg" else inertia + mass * S @ S
    try:
        np.linalg.cholesky(inertia_cg)
    except np.linalg.LinAlgError:
        raise r.fail("mass.inertia_kgm2", "inertia about the CG must be positive-definite") from None
    if abs(weight - mass * 9.80665) > 0.05 * mass * 9.80665:
        raise r.fail("mass.weight_n", f"{weight:g} N is not m·g for mass {mass:g} kg (±5 %)")

    am = r.table(doc, "added_mass")
    M_a = r.array(am, "matrix", "added_mass", (6, 6))

    dt = r.table(doc, "damping")
    D_l = r.array(dt, "linear", "damping", (6, 6))
    D_q = r.array(dt, "quadratic", "damping", (6, 6))
    bl = r.table(dt, "body_lift", "damping")
    body_lift = r.number(bl, "coefficient_kg_m", "damping.body_lift")
    if body_lift > 0:
        raise r.fail("damping.body_lift.coefficient_kg_m", "must be <= 0 (lift opposes cross-flow)")
    x_cp = r.number(bl, "x_cp_m", "damping.body_lift")

    ft = r.table(doc, "fins")
    lift_model = r.string(ft, "lift_model", "fins", LIFT_MODELS)
    inflow = r.string(ft, "inflow", "fins", INFLOW_MODELS)
    alpha_deg = r.array(ft, "alpha_deg", "fins")
    cl = r.array(ft, "cl", "fins")
    cd = r.array(ft, "cd", "fins")
    if not (len(alpha_deg) == len(cl) == len(cd)) or len(alpha_deg) < 2:
        raise r.fail("fins.cl", f"alpha_deg, cl and cd must have the same length (>= 2); got {len(alpha_deg)}, {len(cl)}, {len(cd)}")
    if alpha_deg[0] != 0 or np.any(np.diff(alpha_deg) <= 0):
        raise r.fail("fins.alpha_deg", "must start at 0 and increase strictly (negative angles mirror)")
    if cl[0] != 0:
        raise r.fail("fins.cl", "must be 0 at alpha 0 (symmetric section)")
    if np.any(cd < 0):
        raise r.fail("fins.cd", "must be >= 0")
    fin_aero = FinAero(lift_model, inflow, np.radians(alpha_deg), cl, cd,
                       r.number(ft, "cl_3d_factor", "fins", positive=True))
    fin_list = r.get(ft, "fin", "fins")
    if not isinstance(fin_list, list) or len(fin_list) != 4 or not all(isinstance(f, Mapping) for f in fin_list):
        raise r.fail("fins.fin", "must be an array of exactly 4 fin tables (upper rudder, lower rudder, port elevator, starboard elevator)")
    fins = []
    for i, f in enumerate(fin_list):
        sub = _Reader(source)
        fins.append(_fin(sub, f, f"fins.fin[{i}]"))
        sub.check_unknown(f, f"fins.fin[{i}]")
    # the fin array was validated entry by entry above
    r.used.update(f"fins.fin.{k}" for f in fin_list for k in f)

    pt = r.table(doc, "propeller")
    rpm_grid = r.array(pt, "rpm_grid", "propeller")
    speed_grid = r.array(pt, "speed_grid_m_s", "propeller")
    thrust = r.array(pt, "thrust_n", "propeller", ndim=2)
    if thrust.shape != (len(rpm_grid), len(speed_grid)):
        raise r.fail("propeller.thrust_n", f"wrong shape {thrust.shape[0]}x{thrust.shape[1]}, expected {len(rpm_grid)}x{len(speed_grid)} (rpm_grid x speed_grid_m_s)")
    for key, g in (("rpm_grid", rpm_grid), ("speed_grid_m_s", speed_grid)):
        if len(g) < 2 or np.any(np.diff(g) <= 0):
            raise r.fail(f"propeller.{key}", "must have >= 2 strictly increasing values")
    max_rpm = r.number(pt, "max_rpm", "propeller", positive=True)
    if max_rpm > rpm_grid[-1]:
        raise r.fail("propeller.max_rpm", f"{max_rpm:g} lies beyond the thrust table's rpm_grid ({rpm_grid[-1]:g})")
    prop = PropellerParams(
        max_rpm=max_rpm,
        rpm_grid=rpm_grid,
        speed_grid_m_s=speed_grid,
        thrust_n=thrust,
        roll_torque_nm_per_rpm=r.number(pt, "roll_torque_nm_per_rpm", "propeller"),
        time_constant_s=r.number(pt, "time_constant_s", "propeller", nonneg=True),
        rate_limit_rpm_s=r.number(pt, "rate_limit_rpm_s", "propeller", positive=True),
        cruise_rpm=r.number(pt, "cruise_rpm", "propeller", positive=True, default=0.5 * max_rpm),
    )
    if prop.cruise_rpm > max_rpm:
        raise r.fail("propeller.cruise_rpm", f"{prop.cruise_rpm:g} exceeds max_rpm ({max_rpm:g})")

    ct = r.table(doc, "contact", optional=True)
    k_contact = r.number(ct, "stiffness_n_m", "contact", positive=True, default=5000.0)
    c_contact = r.number(ct, "damping_n_s_m", "contact", nonneg=True, default=400.0)
    f_contact = r.number(ct, "friction_n_s_m", "contact", nonneg=True, default=100.0)

    sensors = r.table(doc, "sensors", optional=True)
    r.check_unknown(doc, "", free=("sensors",))

    M_rb = rigid_body_mass_matrix(mass, r_g, inertia_cg)
    M = M_rb + M_a
    if not np.allclose(M, M.T, rtol=0, atol=1e-9 * abs(M).max()):
        row, col = np.unravel_index(np.argmax(abs(M - M.T)), M.shape)
        raise r.fail("added_mass.matrix", f"M_RB + M_A is not symmetric (entry [{row}][{col}])")
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise r.fail("added_mass.matrix", "M_RB + M_A is not positive-definite") from None
    _check_sizes(r, length, diameter, mass, weight, buoyancy, r_g, r_b, inertia_cg)
    _check_added_mass(r, M_a, M_rb)
    _check_dissipative(r, D_l, D_q)
    _check_fins(r, fins, length, diameter)

    return VehicleParams(
        name=name, source=source, source_text=text, description=description,
        length_m=length, diameter_m=diameter,
        mass_kg=mass, weight_n=weight, buoyancy_n=buoyancy,
        r_g_m=r_g, r_b_m=r_b, inertia_cg_kgm2=inertia_cg,
        M_rb=M_rb, M_a=M_a, M_inv=np.linalg.inv(M),
        D_l=D_l, D_q=D_q, body_lift_kg_m=body_lift, body_lift_x_cp_m=x_cp,
        fins=tuple(fins), fin_aero=fin_aero, propeller=prop,
        contact_stiffness_n_m=k_contact, contact_damping_n_s_m=c_contact, contact_friction_n_s_m=f_contact,
        sensors=MappingProxyType(dict(sensors)),
    )


# ----------------------------------------------------------------------------------------------
# physical plausibility: a file that passes these cannot create energy or fly on absurd numbers

MAX_LENGTH_M = 100.0
MAX_MASS_KG = 1.0e6
BUOYANCY_RANGE = (0.5, 2.0)          # B / W
ADDED_MASS_MAX_RATIO = 20.0          # largest eigenvalue of M_A over that of M_RB
_DIRECTIONS = np.random.default_rng(20261218).standard_normal((20000, 6))


def _check_sizes(r: _Reader, length: float, diameter: float, mass: float, weight: float, buoyancy: float,
                 r_g: np.ndarray, r_b: np.ndarray, inertia_cg: np.ndarray) -> None:
    """Sizes, mass, buoyancy and inertia a torpedo-shaped vehicle can have."""
    if length > MAX_LENGTH_M:
        raise r.fail("hull.length_m", f"must be <= {MAX_LENGTH_M:g} m, got {length:g}")
    if diameter >= length:
        raise r.fail("hull.diameter_m", f"must be less than the length ({length:g} m), got {diameter:g}")
    if mass > MAX_MASS_KG:
        raise r.fail("mass.mass_kg", f"must be <= {MAX_MASS_KG:g} kg, got {mass:g}")
    lo, hi = BUOYANCY_RANGE
    if not lo * weight <= buoyancy <= hi * weight:
        raise r.fail("mass.buoyancy_n", f"{buoyancy:g} N must lie within {lo:g}-{hi:g} x the weight ({weight:g} N)")
    half = np.array([length, 0.5 * diameter, 0.5 * diameter])   # the CB need not sit mid-length
    for key, point in (("mass.cg_m", r_g), ("mass.cb_m", r_b)):
        if np.any(np.abs(point) > half):
            raise r.fail(key, f"{point.tolist()} lies outside the hull ({length:g} m x {diameter:g} m about the CB)")
    moments = np.linalg.eigvalsh(inertia_cg)
    ceiling = mass * (length ** 2 + diameter ** 2)
    if moments[-1] > ceiling:
        raise r.fail("mass.inertia_kgm2", f"principal moment {moments[-1]:.4g} kg m² exceeds m·(L² + d²) = "
                                          f"{ceiling:.4g}: no mass distribution inside the hull has it")
    if moments[-1] > moments[0] + moments[1] + 1e-9 * moments[-1]:
        raise r.fail("mass.inertia_kgm2", f"principal moments {np.round(moments, 6).tolist()} break the triangle "
                                          "inequality (I₃ <= I₁ + I₂ for any real body)")


def _check_added_mass(r: _Reader, M_a: np.ndarray, M_rb: np.ndarray) -> None:
    """M_A symmetric positive semi-definite (the water's kinetic energy ½νᵀM_Aν ≥ 0) and of sane size."""
    if not np.allclose(M_a, M_a.T, rtol=0, atol=1e-9 * max(1.0, abs(M_a).max())):
        row, col = np.unravel_index(np.argmax(abs(M_a - M_a.T)), M_a.shape)
        raise r.fail("added_mass.matrix", f"must be symmetric (entry [{row}][{col}] differs from [{col}][{row}])")
    eig = np.linalg.eigvalsh(0.5 * (M_a + M_a.T))
    if eig[0] < -1e-9 * max(1.0, eig[-1]):
        raise r.fail("added_mass.matrix", f"must be positive semi-definite (eigenvalue {eig[0]:.4g}: the water "
                                          "would have negative kinetic energy)")
    limit = ADDED_MASS_MAX_RATIO * np.linalg.eigvalsh(M_rb)[-1]
    if eig[-1] > limit:
        raise r.fail("added_mass.matrix", f"largest eigenvalue {eig[-1]:.4g} exceeds {ADDED_MASS_MAX_RATIO:g} x "
                                          f"the rigid body's ({limit / ADDED_MASS_MAX_RATIO:.4g})")


def _check_dissipative(r: _Reader, D_l: np.ndarray, D_q: np.ndarray) -> None:
    """Damping never injects energy: νᵀD_lν ≤ 0 and νᵀD_q(ν∘|ν|) ≤ 0 for every ν (the quadratic
    form checked on every pair of axes finely and on 20000 fixed directions in 6-D)."""
    eig = np.linalg.eigvalsh(0.5 * (D_l + D_l.T))
    if eig[-1] > 1e-12 * max(1.0, abs(eig).max()):
        raise r.fail("damping.linear", f"injects energy: its symmetric part has eigenvalue {eig[-1]:+.4g} > 0 "
                                       "(must be negative semi-definite)")
    theta = np.linspace(0.0, 2 * np.pi, 3601)
    pairs = [np.zeros((len(theta), 6)) for _ in range(15)]
    for k, (i, j) in enumerate((i, j) for i in range(6) for j in range(i + 1, 6)):
        pairs[k][:, i], pairs[k][:, j] = np.cos(theta), np.sin(theta)
    nu = np.vstack([*pairs, _DIRECTIONS])
    power = np.einsum("ni,ij,nj->n", nu, D_q, nu * np.abs(nu))
    worst = int(np.argmax(power))
    scale = max(1e-300, float(np.abs(D_q).max()))
    if power[worst] > 1e-12 * scale * float(np.sum(np.abs(nu[worst]) ** 3)):
        direction = np.round(nu[worst] / np.linalg.norm(nu[worst]), 3).tolist()
        raise r.fail("damping.quadratic", f"injects energy: ν·D(ν∘|ν|) = {power[worst]:+.4g} > 0 along ν = "
                                          f"{direction} (an off-diagonal term outweighs the diagonal)")


def _check_fins(r: _Reader, fins: list[FinParams], length: float, diameter: float) -> None:
    """Unique names, on the vehicle, of a size the hull can carry."""
    seen: dict[str, int] = {}
    for i, f in enumerate(fins):
        if f.name in seen:
            raise r.fail(f"fins.fin[{i}].name", f"'{f.name}' is also the name of fins.fin[{seen[f.name]}] "
                                                "(fin names must be unique)")
        seen[f.name] = i
        if abs(f.position_m[0]) > length or np.linalg.norm(f.position_m[1:]) > 2.0 * length:
            raise r.fail(f"fins.fin[{i}].position_m", f"{f.position_m.tolist()} is not on a {length:g} m hull")
        if f.area_m2 > length * diameter:
            raise r.fail(f"fins.fin[{i}].area_m2", f"{f.area_m2:g} m² exceeds the hull's side area L·d = "
                                                   f"{length * diameter:.4g} m²")


def vehicle_path(name_or_path: str | Path) -> Path:
    """The file for a shipped vehicle name (``etv``, ``remus100``) or a given path."""
    p = Path(name_or_path)
    if p.suffix == "" and not p.exists():
        p = VEHICLE_DIR / f"{name_or_path}.toml"
    return p


def load_vehicle(name_or_path: str | Path) -> VehicleParams:
    """Load a shipped vehicle by name or any vehicle TOML by path."""
    p = vehicle_path(name_or_path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        shipped = ", ".join(sorted(q.stem for q in VEHICLE_DIR.glob("*.toml")))
        raise VehicleFileError(f"{name_or_path}: no such vehicle file (shipped vehicles: {shipped})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise VehicleFileError(f"{p}: cannot read: {e}") from None
    return load_vehicle_text(text, p.name if p.parent == VEHICLE_DIR else str(p))


def with_formulation(params: VehicleParams, formulation: str) -> VehicleParams:
    """``params`` in a formulation of `FORMULATIONS`: ``"consistent"`` (the default: the vehicle
    file's fins, C_A with the Munk moments) or ``"paper"`` (the paper as printed: Eq. 7-8 lift with
    its |sin α|, α = δ, and its Coriolis (Eq. 11, Fig. 6), which has no Munk moment)."""
    import dataclasses

    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {', '.join(FORMULATIONS)}")
    lift_model, inflow, munk = FORMULATIONS[formulation]
    return dataclasses.replace(with_fin_model(params, lift_model, inflow), munk_moments=munk)


def with_fin_model(params: VehicleParams, lift_model: str | None = None, inflow: str | None = None) -> VehicleParams:
    """A copy of ``params`` with another fin lift/inflow model (for comparisons with the paper)."""
    import dataclasses

    aero = params.fin_aero
    if lift_model is not None and lift_model not in LIFT_MODELS:
        raise ValueError(f"fin lift model must be one of {', '.join(LIFT_MODELS)}")
    if inflow is not None and inflow not in INFLOW_MODELS:
        raise ValueError(f"fin inflow model must be one of {', '.join(INFLOW_MODELS)}")
    aero = dataclasses.replace(aero, lift_model=lift_model or aero.lift_model, inflow=inflow or aero.inflow)
    return dataclasses.replace(params, fin_aero=aero)
