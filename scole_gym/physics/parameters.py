"""Physical parameters of the SCOLE structure, in SI units.

* :class:`OrbitParameters` -- the SCOLE design-challenge values for the Space Shuttle with its
  130 ft mast and reflector in orbit, given in the source units (slug, ft, lbf) of
  ``docs/scole.md`` section 1 and converted to SI **once**, here.  Provenance: as commonly quoted
  (Taylor and Balakrishnan, 1984), not checked against the primary text (``docs/scole.md``).
* :class:`LabParameters` -- a *representative* laboratory article (Meirovitch, Quinn and Norris
  1984 give no dimensions): a steel-plate "shuttle", a 10 ft steel-tube mast, a light hexagonal
  aluminium "reflector" and a steel cable with a ball joint; masses and inertias are derived from
  the geometry and densities by :func:`lab_article`.

Every field can be overridden (``OrbitParameters(mast_ei=...)`` or ``params.replace(...)``) and is
validated: a non-positive mass or stiffness, a non-symmetric or non-positive-definite inertia, a
damping ratio outside [0, 1) raise :class:`ValueError` naming the field and the value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "SLUG",
    "FT",
    "LBF",
    "SLUG_FT2",
    "LBF_FT2",
    "FT_LBF",
    "OrbitParameters",
    "LabParameters",
    "lab_article",
]

# --- unit conversions (exact definitions) -------------------------------------------------------
SLUG = 14.593903  # kg
FT = 0.3048  # m
LBF = 4.4482216  # N
SLUG_FT2 = SLUG * FT**2  # kg m^2
LBF_FT2 = LBF * FT**2  # N m^2
FT_LBF = LBF * FT  # N m
SLUG_PER_FT = SLUG / FT  # kg/m

EARTH_MU = 3.986004418e14  # m^3/s^2
EARTH_RADIUS = 6.378137e6  # m
STANDARD_GRAVITY = 9.80665  # m/s^2


def _provenance(note: str):
    return {"provenance": note}


_QUOTED = "SCOLE design challenge, as commonly quoted; verify against the design-challenge text"
_REPR = "representative laboratory article (derived from geometry and density; not from Meirovitch, Quinn and Norris 1984)"
_ASSUMED = "assumption of this project (documented in docs/scole.md)"


def _shuttle_inertia_orbit() -> np.ndarray:
    # x-z is the plane of symmetry: Ixy = Iyz = 0; J[0,2] = J[2,0] = +145,393 slug ft^2 (docs/scole.md).
    return np.array(
        [[905_443.0, 0.0, 145_393.0], [0.0, 6_789_100.0, 0.0], [145_393.0, 0.0, 7_086_601.0]]
    ) * SLUG_FT2


def _as_array(value, shape, name):
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape} ({value!r})")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _check_positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def _check_inertia(name, inertia, allow_zero=False):
    if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(inertia).max())):
        raise ValueError(f"{name} must be symmetric, got {inertia.tolist()!r}")
    eig = np.linalg.eigvalsh(inertia)
    if allow_zero:
        if eig.min() < -1e-12 * max(1.0, eig.max()):
            raise ValueError(f"{name} must be positive semi-definite, got eigenvalues {eig.tolist()!r}")
    elif eig.min() <= 0:
        raise ValueError(f"{name} must be positive definite, got eigenvalues {eig.tolist()!r}")
    # triangle inequality of a physical rigid body's principal moments
    if not allow_zero:
        a, b, c = np.sort(eig)
        if a + b < c * (1 - 1e-9):
            raise ValueError(
                f"{name} violates the triangle inequality of principal moments "
                f"({a:.6g} + {b:.6g} < {c:.6g}): no rigid body has this inertia"
            )


@dataclass(frozen=True)
class _StructureParameters:
    """Fields common to both configurations (all SI)."""

    shuttle_mass: float
    shuttle_inertia: np.ndarray
    mast_length: float
    mast_mass_per_length: float
    mast_ei_x: float  # bending stiffness for displacement along body x (bending in the x-z plane)
    mast_ei_y: float  # bending stiffness for displacement along body y (bending in the y-z plane)
    mast_gj: float
    mast_torsional_inertia_per_length: float
    damping_ratio: float
    reflector_mass: float
    reflector_inertia: np.ndarray
    reflector_offset: np.ndarray
    shuttle_moment_max: np.ndarray
    reflector_force_max: np.ndarray
    n_elements: int

    def __post_init__(self):
        object.__setattr__(self, "shuttle_inertia", _as_array(self.shuttle_inertia, (3, 3), "shuttle_inertia"))
        object.__setattr__(
            self, "reflector_inertia", _as_array(self.reflector_inertia, (3, 3), "reflector_inertia")
        )
        object.__setattr__(self, "reflector_offset", _as_array(self.reflector_offset, (3,), "reflector_offset"))
        object.__setattr__(
            self, "shuttle_moment_max", _as_array(self.shuttle_moment_max, (3,), "shuttle_moment_max")
        )
        object.__setattr__(
            self, "reflector_force_max", _as_array(self.reflector_force_max, (2,), "reflector_force_max")
        )
        for name in (
            "shuttle_mass",
            "mast_length",
            "mast_mass_per_length",
            "mast_ei_x",
            "mast_ei_y",
            "mast_gj",
            "mast_torsional_inertia_per_length",
            "reflector_mass",
        ):
            _check_positive(name, getattr(self, name))
        _check_inertia("shuttle_inertia", self.shuttle_inertia)
        _check_inertia("reflector_inertia", self.reflector_inertia)
        if not (isinstance(self.damping_ratio, (int, float)) and 0.0 <= self.damping_ratio < 1.0):
            raise ValueError(f"damping_ratio must be in [0, 1), got {self.damping_ratio!r}")
        for name in ("shuttle_moment_max", "reflector_force_max"):
            if np.any(getattr(self, name) <= 0):
                raise ValueError(f"{name} must be > 0 in every axis, got {getattr(self, name).tolist()!r}")
        if not (isinstance(self.n_elements, (int, np.integer)) and 1 <= self.n_elements <= 400):
            raise ValueError(f"n_elements must be an integer in [1, 400], got {self.n_elements!r}")

    def replace(self, **overrides):
        """A copy with some fields replaced (validated again). Unknown names raise ValueError."""
        names = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(overrides) - names)
        if bad:
            raise ValueError(f"unknown parameter(s) {bad}; allowed: {sorted(names)}")
        return dataclasses.replace(self, **overrides)

    def to_dict(self):
        return {
            f.name: (getattr(self, f.name).tolist() if isinstance(getattr(self, f.name), np.ndarray) else getattr(self, f.name))
            for f in dataclasses.fields(self)
        }

    @property
    def u_max(self) -> np.ndarray:
        """Actuator limits [Mx, My, Mz (N m), Fx, Fy (N)]."""
        return np.concatenate([self.shuttle_moment_max, self.reflector_force_max])

    def __eq__(self, other):  # arrays make the dataclass default __eq__ ambiguous
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(sorted(self.to_dict().items())))


# Provenance of each field, for documentation and for ``describe()``.
PROVENANCE_ORBIT = {
    "shuttle_mass": ("6366.46 slug", _QUOTED),
    "shuttle_inertia": ("Ixx 905,443; Iyy 6,789,100; Izz 7,086,601; Ixz 145,393 slug ft^2", _QUOTED),
    "mast_length": ("130 ft", _QUOTED),
    "mast_mass_per_length": ("0.09556 slug/ft", _QUOTED),
    "mast_ei_x": ("4e7 lbf ft^2", _QUOTED),
    "mast_ei_y": ("4e7 lbf ft^2", _QUOTED),
    "mast_gj": ("4e7 lbf ft^2 (least certain value)", _QUOTED),
    "mast_torsional_inertia_per_length": (
        "thin tube, negligible; kept at rho*A*r^2 with r = 0.5 ft so the discretization is regular",
        _ASSUMED,
    ),
    "damping_ratio": ("0.003 of critical in every elastic mode", _QUOTED),
    "reflector_mass": ("12.42 slug", _QUOTED),
    "reflector_inertia": ("4969, 4969, 9938 slug ft^2, no products", _QUOTED),
    "reflector_offset": ("(18.75, -32.5, 0) ft from the mast tip", _QUOTED),
    "shuttle_moment_max": ("10,000 ft lbf per axis", _QUOTED),
    "reflector_force_max": ("800 lbf, body x and y", _QUOTED),
    "orbit_altitude": ("300 km", _ASSUMED),
    "n_elements": ("finite elements along the mast", "numerical setting"),
}


@dataclass(frozen=True, eq=False)
class OrbitParameters(_StructureParameters):
    """The SCOLE structure in a circular orbit (SI units).

    Defaults: the design-challenge values of ``docs/scole.md`` (as commonly quoted; verify against
    the design-challenge text), converted from slug/ft/lbf.  ``orbit_altitude`` is an assumption
    (300 km); ``gravity_gradient=False`` switches the gravity-gradient terms off.
    """

    shuttle_mass: float = 6366.46 * SLUG
    shuttle_inertia: np.ndarray = field(default_factory=_shuttle_inertia_orbit)
    mast_length: float = 130.0 * FT
    mast_mass_per_length: float = 0.09556 * SLUG_PER_FT
    mast_ei_x: float = 4.0e7 * LBF_FT2
    mast_ei_y: float = 4.0e7 * LBF_FT2
    mast_gj: float = 4.0e7 * LBF_FT2
    mast_torsional_inertia_per_length: float = 0.09556 * SLUG_PER_FT * (0.5 * FT) ** 2
    damping_ratio: float = 0.003
    reflector_mass: float = 12.42 * SLUG
    reflector_inertia: np.ndarray = field(
        default_factory=lambda: np.diag([4969.0, 4969.0, 9938.0]) * SLUG_FT2
    )
    reflector_offset: np.ndarray = field(default_factory=lambda: np.array([18.75, -32.5, 0.0]) * FT)
    shuttle_moment_max: np.ndarray = field(default_factory=lambda: np.full(3, 10_000.0 * FT_LBF))
    reflector_force_max: np.ndarray = field(default_factory=lambda: np.full(2, 800.0 * LBF))
    n_elements: int = 16
    orbit_altitude: float = 300e3
    earth_mu: float = EARTH_MU
    earth_radius: float = EARTH_RADIUS
    gravity_gradient: bool = True

    def __post_init__(self):
        super().__post_init__()
        _check_positive("orbit_altitude", self.orbit_altitude)
        _check_positive("earth_mu", self.earth_mu)
        _check_positive("earth_radius", self.earth_radius)
        if not isinstance(self.gravity_gradient, (bool, np.bool_)):
            raise ValueError(f"gravity_gradient must be True or False, got {self.gravity_gradient!r}")

    @property
    def orbit_rate(self) -> float:
        """Mean motion n = sqrt(mu / R^3) of the circular orbit (rad/s)."""
        return math.sqrt(self.earth_mu / (self.earth_radius + self.orbit_altitude) ** 3)


# --- the representative laboratory article ------------------------------------------------------
STEEL_DENSITY = 7850.0  # kg/m^3
STEEL_E = 200e9  # Pa
STEEL_G = 79.3e9  # Pa
ALUMINIUM_DENSITY = 2700.0  # kg/m^3


def _steel_plate(a, b, t):
    """Mass and inertia (3, 3) about its c.m. of a steel plate ``a`` (x) by ``b`` (y) by ``t`` (z)."""
    ms = STEEL_DENSITY * a * b * t
    js = np.diag([ms * (b**2 + t**2) / 12, ms * (a**2 + t**2) / 12, ms * (a**2 + b**2) / 12])
    return ms, js


def _steel_tube(do, wall):
    """Mass per length, bending and torsional stiffness and torsional inertia per length of a
    steel tube of outer diameter ``do`` and wall ``wall``."""
    di = do - 2 * wall
    area = math.pi / 4 * (do**2 - di**2)
    i_area = math.pi / 64 * (do**4 - di**4)
    rho_a = STEEL_DENSITY * area
    ei = STEEL_E * i_area
    gj = STEEL_G * 2 * i_area
    rho_ip = STEEL_DENSITY * 2 * i_area
    return rho_a, ei, gj, rho_ip


def _aluminium_hexagon(s, thickness):
    """Mass and inertia (3, 3) about its c.m. of a regular hexagonal aluminium plate of side ``s``
    (normal: z)."""
    hex_area = 3 * math.sqrt(3) / 2 * s**2
    mr = ALUMINIUM_DENSITY * hex_area * thickness
    # regular hexagon plate: polar moment 5/12 m s^2, in-plane moments 5/24 m s^2 (+ thickness)
    jr = np.diag(
        [
            5 / 24 * mr * s**2 + mr * thickness**2 / 12,
            5 / 24 * mr * s**2 + mr * thickness**2 / 12,
            5 / 12 * mr * s**2,
        ]
    )
    return mr, jr


def lab_article(
    plate_length=2.40,
    plate_width=1.20,
    plate_thickness=0.04,
    mast_length=10 * FT,
    mast_outer_diameter=2.0 * 0.0254,
    mast_wall=0.125 * 0.0254,
    hexagon_side=0.90,
    hexagon_thickness=0.0015,
    cable_diameter=0.006,
):
    """Masses, inertias and stiffnesses of the representative laboratory article (SI).

    * shuttle: a steel plate ``plate_length`` (x) by ``plate_width`` (y) by ``plate_thickness`` (z);
    * mast: a steel tube, outer diameter ``mast_outer_diameter``, wall ``mast_wall``;
    * reflector: a regular hexagonal aluminium plate of side ``hexagon_side``, normal to the mast;
      its c.m. sits off the mast tip at the SCOLE proportions (18.75, -32.5)/130 of the mast length;
    * cable: a solid steel wire of diameter ``cable_diameter``.

    All values are representative (not from the report), derived here from geometry and density.
    The proportions keep what makes SCOLE SCOLE: the shuttle dominates the rotational inertia
    (about 40 % of the inertia about the joint is in the appendage, as in orbit), and the mast is
    stiff enough that its gravity sag does not cancel the pendulum stiffness m g e (with a 1 in
    tube and this plate, the elastic "gravity softening" makes the hanging equilibrium unstable).
    """
    ms, js = _steel_plate(plate_length, plate_width, plate_thickness)
    rho_a, ei, gj, rho_ip = _steel_tube(mast_outer_diameter, mast_wall)
    mr, jr = _aluminium_hexagon(hexagon_side, hexagon_thickness)
    offset = np.array([18.75, -32.5, 0.0]) / 130.0 * mast_length
    cable_mpl = STEEL_DENSITY * math.pi / 4 * cable_diameter**2
    return dict(
        shuttle_mass=ms,
        shuttle_inertia=js,
        mast_length=mast_length,
        mast_mass_per_length=rho_a,
        mast_ei_x=ei,
        mast_ei_y=ei,
        mast_gj=gj,
        mast_torsional_inertia_per_length=rho_ip,
        reflector_mass=mr,
        reflector_inertia=jr,
        reflector_offset=offset,
        cable_mass_per_length=cable_mpl,
    )


_LAB = lab_article()


@dataclass(frozen=True, eq=False)
class LabParameters(_StructureParameters):
    """The representative laboratory article hung upside down from a cable (SI units).

    The shuttle plate is at the top, the mast hangs down (body -z is the direction of gravity at
    the hanging equilibrium) and the reflector is at the bottom.  The cable's lower end joins the
    shuttle at a ball joint B placed ``joint_offset`` (the report's e) above the system centre of
    mass at the static, gravity-deflected equilibrium.  Every value is *representative*.
    """

    shuttle_mass: float = _LAB["shuttle_mass"]
    shuttle_inertia: np.ndarray = field(default_factory=lambda: _LAB["shuttle_inertia"].copy())
    mast_length: float = _LAB["mast_length"]
    mast_mass_per_length: float = _LAB["mast_mass_per_length"]
    mast_ei_x: float = _LAB["mast_ei_x"]
    mast_ei_y: float = _LAB["mast_ei_y"]
    mast_gj: float = _LAB["mast_gj"]
    mast_torsional_inertia_per_length: float = _LAB["mast_torsional_inertia_per_length"]
    damping_ratio: float = 0.003
    reflector_mass: float = _LAB["reflector_mass"]
    reflector_inertia: np.ndarray = field(default_factory=lambda: _LAB["reflector_inertia"].copy())
    reflector_offset: np.ndarray = field(default_factory=lambda: _LAB["reflector_offset"].copy())
    shuttle_moment_max: np.ndarray = field(default_factory=lambda: np.full(3, 50.0))
    reflector_force_max: np.ndarray = field(default_factory=lambda: np.full(2, 5.0))
    n_elements: int = 16
    cable_length: float = 1.5
    cable_mass_per_length: float = _LAB["cable_mass_per_length"]
    cable_damping_ratio: float = 0.003
    n_cable_functions: int = 3
    joint_offset: float = 0.005
    gravity: float = STANDARD_GRAVITY
    friction_viscous: float = 0.05  # N m s/rad
    friction_coulomb: float = 0.02  # N m
    friction_smoothing_rate: float = 1e-3  # rad/s: Coulomb friction is M_c w / sqrt(|w|^2 + w_s^2)

    def __post_init__(self):
        super().__post_init__()
        for name in ("cable_length", "cable_mass_per_length", "joint_offset", "gravity", "friction_smoothing_rate"):
            _check_positive(name, getattr(self, name))
        for name in ("friction_viscous", "friction_coulomb"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.cable_damping_ratio, (int, float)) and 0.0 <= self.cable_damping_ratio < 1.0):
            raise ValueError(f"cable_damping_ratio must be in [0, 1), got {self.cable_damping_ratio!r}")
        if not (isinstance(self.n_cable_functions, (int, np.integer)) and 1 <= self.n_cable_functions <= 20):
            raise ValueError(f"n_cable_functions must be an integer in [1, 20], got {self.n_cable_functions!r}")
