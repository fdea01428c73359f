"""The public model object: parameters, discretization, modes, nonlinear and perturbation models.

``make_model("orbit" | "lab", n_modes=10, **overrides)`` returns a :class:`SCOLEModel`.  What the
environments and the classical controllers read from it: ``params`` (SI), ``config``,
``n_modes``, ``u_max`` ([Mx, My, Mz] N m, [Fx, Fy] N); ``frequencies_hz`` (the natural frequencies,
ascending: orbit free-free without gravity gradient; lab every non-zero one of the structure as
suspended, pendulum and cable included); ``modal_frequencies_hz`` (the retained structural
modes, free-free; ascending, but for a model made with ``align_modes_to``, whose modes are in its
reference's order, with ``mode_shapes`` and ``mode_mac``); ``dynamics`` (:class:`~scole_gym.physics.nonlinear.OrbitDynamics` or
:class:`~scole_gym.physics.nonlinear.LabDynamics`: ``rhs``, ``accelerations``, ``energy``,
``integrator(dt)``); ``maneuver(spec)`` (the zero-order bang-bang slew) and
``reference_command(maneuver)`` (its u0(t)); ``perturbation(maneuver, dt, horizon)`` (the cached
discretized first-order model); ``pointing_error_deg``, ``elastic_energy``, ``vibration_energy``
(about the static deflection at attitude C), ``los_inertial`` and ``target_los``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg as sla

from ..caching import fifo_get, fifo_put
from .maneuver import bang_bang, resolve_maneuver
from .nonlinear import LabDynamics, OrbitDynamics
from .parameters import LabParameters, OrbitParameters
from .perturbation import PerturbationModel
from .rotation import skew
from .structure import discretize_appendage

__all__ = ["SCOLEModel", "ReferenceCommand", "make_model", "CONFIGS", "free_free_modes"]

CONFIGS = ("orbit", "lab")
_PARAMETER_CLASSES = {"orbit": OrbitParameters, "lab": LabParameters}


def _full_mass_model(p):
    return discretize_appendage(
        length=p.mast_length,
        mass_per_length=p.mast_mass_per_length,
        ei_x=p.mast_ei_x,
        ei_y=p.mast_ei_y,
        gj=p.mast_gj,
        torsional_inertia_per_length=p.mast_torsional_inertia_per_length,
        n_elements=p.n_elements,
        tip_mass=p.reflector_mass,
        tip_inertia=p.reflector_inertia,
        tip_offset=p.reflector_offset,
        root_mass=p.shuttle_mass,
        root_inertia=p.shuttle_inertia,
    )


def _effective_mass(mm):
    """The effective mass of the elastic coordinates q of the free-free structure: the Schur
    complement ``M_eff = Mqq - P'P/m - Hc' Jc^-1 Hc`` (translation and rotation about the c.m.
    eliminated through momentum), symmetrized."""
    m, S0, P = mm.total_mass, mm.first_moment, mm.P
    sk = skew(S0)
    Jc = mm.inertia + sk @ sk / m
    Hc = mm.H0 - sk @ P / m
    M_eff = mm.mass_matrix_qq - P.T @ P / m - Hc.T @ np.linalg.solve(Jc, Hc)
    return 0.5 * (M_eff + M_eff.T)


#: how many more modes than the reference's an aligned structure's eigensolve keeps as candidates
#: (a mode of the reference may have moved up past the lowest n_modes of the variant)
ALIGN_EXTRA_MODES = 6


def free_free_modes(mm, n_modes=None, reference=None):
    """Elastic modes of the free-free structure (no gravity), in the q coordinates.

    The rigid-body motion is eliminated through momentum (:func:`_effective_mass`), and
    ``K v = w^2 M_eff v``.  Returns (frequencies in rad/s, vectors normalized v' M_eff v = 1).

    ``reference`` (n_dof, n_modes), the mode shapes of another structure of the same
    discretization (the nominal one of a randomized variant): the modes are those that match
    the reference's one for one, in the reference's order and with its signs, instead of the
    lowest ``n_modes`` in ascending order with the eigensolver's signs.  The match maximizes the
    summed modal assurance criterion MAC_ij = (r_i' M v_j)^2 / ((r_i' M r_i)(v_j' M v_j)) over
    the lowest ``n_modes + ALIGN_EXTRA_MODES`` modes (an assignment: frequencies that cross keep
    their meaning), and each sign makes r_i' M v_i > 0.  Returns (frequencies, vectors, MAC of
    each matched pair); the frequencies are then in the reference's order, not necessarily
    ascending.
    """
    M_eff = _effective_mass(mm)
    if reference is None:
        sel = None if n_modes is None else (0, n_modes - 1)
        w2, vecs = sla.eigh(mm.stiffness, M_eff, subset_by_index=sel)
        return np.sqrt(np.maximum(w2, 0.0)), vecs
    from scipy.optimize import linear_sum_assignment

    ref = np.asarray(reference, float)
    if ref.ndim != 2 or ref.shape[0] != M_eff.shape[0]:
        raise ValueError(f"reference mode shapes of shape {ref.shape} do not fit a structure of {M_eff.shape[0]} "
                         "degrees of freedom; allowed: (n_dof, n_modes) of the same discretization")
    n = ref.shape[1]
    n_cand = min(n + ALIGN_EXTRA_MODES, M_eff.shape[0] - 1)
    w2, cand = sla.eigh(mm.stiffness, M_eff, subset_by_index=(0, n_cand - 1))
    cross = ref.T @ M_eff @ cand  # (n, n_cand); cand' M cand = I
    ref_norm = np.einsum("ij,ij->j", ref, M_eff @ ref)
    mac = cross**2 / ref_norm[:, None]
    rows, cols = linear_sum_assignment(-mac)
    signs = np.where(cross[rows, cols] < 0.0, -1.0, 1.0)
    return np.sqrt(np.maximum(w2[cols], 0.0)), cand[:, cols] * signs, mac[rows, cols]


def _cable_functions(n_c, length):
    """Admissible functions of the cable (s from the ceiling, fixed there; B at s = L).

    psi_1 = s/L (the cable swinging as a rigid pendulum), psi_k = sin((k-1) pi s / L).
    Returns a function s -> (psi, dpsi/ds), each (n_c, len(s)).
    """

    def f(s):
        s = np.asarray(s, float)
        psi = [s / length]
        dpsi = [np.full_like(s, 1.0 / length)]
        for k in range(1, n_c):
            psi.append(np.sin(k * math.pi * s / length))
            dpsi.append(k * math.pi / length * np.cos(k * math.pi * s / length))
        return np.array(psi), np.array(dpsi)

    return f


def _cable_matrices(p, structure_mass):
    """Mass and tension-stiffness matrices of one lateral plane of the cable (Meirovitch, Quinn and Norris 1984, Eqs. 27a, 29b)."""
    n_c, L = p.n_cable_functions, p.cable_length
    xg, wg = np.polynomial.legendre.leggauss(40)
    s = 0.5 * L * (xg + 1)
    wq = 0.5 * L * wg
    psi, dpsi = _cable_functions(n_c, L)(s)
    tension = p.gravity * (structure_mass + p.cable_mass_per_length * (L - s))
    M_cab = (psi * wq * p.cable_mass_per_length) @ psi.T
    K = (dpsi * wq * tension) @ dpsi.T
    psi_B, _ = _cable_functions(n_c, L)(np.array([L]))
    return M_cab, K, psi_B[:, 0]


def _changed(params):
    """The fields of ``params`` that differ from their defaults (for error messages)."""
    default = type(params)().to_dict()
    return {k: v for k, v in params.to_dict().items() if v != default[k]}


def _alignment_reference(reference, config, params, n_modes):
    """The mode shapes a model is aligned to (``align_modes_to``), checked: a model of the same
    configuration, number of modes and discretization, itself aligned to nothing."""
    if not isinstance(reference, SCOLEModel):
        raise ValueError(f"align_modes_to must be a SCOLEModel (make_model's), got {type(reference).__name__}")
    if reference.aligned_to is not None:
        raise ValueError("align_modes_to must be a model aligned to nothing (the nominal structure); "
                         "got one that is itself aligned to another")
    got = (reference.config, reference.n_modes, reference.params.n_elements)
    want = (config, n_modes, params.n_elements)
    if got != want:
        raise ValueError(f"align_modes_to is a model of (config, n_modes, n_elements) = {got}; allowed: the "
                         f"aligned model's own, {want}")
    return reference.mode_shapes


class SCOLEModel:
    """See the module docstring."""

    def __init__(self, config, params, n_modes, align_modes_to=None):
        self.config = config
        self.params = params
        self.n_modes = int(n_modes)
        #: the model whose modes this one's are matched to (:func:`make_model`'s ``align_modes_to``), or None
        self.aligned_to = align_modes_to
        self.u_max = params.u_max
        mm = _full_mass_model(params)
        n_dof = mm.n
        if not (1 <= self.n_modes <= min(n_dof - 1, 60)):
            raise ValueError(
                f"n_modes must be an integer in [1, {min(n_dof - 1, 60)}] for n_elements={params.n_elements}, "
                f"got {n_modes!r}"
            )
        self.full_mass_model = mm
        ref = None
        if align_modes_to is not None:
            ref = _alignment_reference(align_modes_to, config, params, self.n_modes)
        try:
            if ref is None:
                w, vecs = free_free_modes(mm, self.n_modes)
                mac = np.ones(self.n_modes)
            else:
                w, vecs, mac = free_free_modes(mm, reference=ref)
        except np.linalg.LinAlgError as e:
            raise ValueError(f"the parameters {_changed(params)} give no elastic modes ({e}); allowed: a mass "
                             "matrix that stays positive definite in floating point") from None
        if not (np.all(np.isfinite(w)) and w.min() > 0):
            raise ValueError(
                f"the parameters {_changed(params)} give elastic frequencies {np.round(w[:3], 6).tolist()} rad/s "
                "(the lowest: not finite and > 0 in floating point, so the stiffness and the inertia are too far "
                "apart); allowed: parameters whose elastic frequencies are finite and > 0"
            )
        #: the modal assurance criterion of each mode against the one of ``aligned_to`` it stands for
        #: (all 1 for a model aligned to nothing): near 1, the modal coordinate means the same motion
        self.mode_mac = mac
        self.modal_frequencies_rad = w
        self.modal_frequencies_hz = w / (2 * math.pi)
        self.mode_shapes = vecs
        if config == "orbit":
            self.dynamics = OrbitDynamics(
                mm.project(vecs),
                self.n_modes,
                w,
                params.damping_ratio,
                params.u_max,
                orbit_rate=params.orbit_rate,
                gravity_gradient=params.gravity_gradient,
            )
            self.frequencies_hz = self.modal_frequencies_hz.copy()
        else:
            self.dynamics = self._build_lab(mm, w, vecs)
            self.frequencies_hz = self._suspended_frequencies_hz()
        self._perturbation_cache = {}

    # ---- laboratory assembly ----------------------------------------------------------
    def _build_lab(self, mm, w, vecs):
        p = self.params
        g_I = np.array([0.0, 0.0, -p.gravity])
        # static deflection of the appendage under its weight, hanging with body z up
        f_grav = np.einsum("j,jai,a->i", mm.masses, mm.phi, g_I)
        q_s = np.linalg.solve(mm.stiffness, f_grav)
        deformed = mm.deformed(q_s)
        c = deformed.first_moment / deformed.total_mass
        joint = c + np.array([0.0, 0.0, p.joint_offset])  # B above the c.m. by e
        self.joint_position = joint
        self.static_deflection = q_s
        about_B = deformed.project(vecs, shift=joint)
        m = mm.total_mass
        M_cab, K_c, psi_B = _cable_matrices(p, m)
        n_c = p.n_cable_functions
        Z = np.zeros((n_c, n_c))
        M_cab2 = np.block([[M_cab, Z], [Z, M_cab]])
        K_c2 = np.block([[K_c, Z], [Z, K_c]])
        tip = np.zeros((3, 2 * n_c))
        tip[0, :n_c] = psi_B
        tip[1, n_c:] = psi_B
        M_c = M_cab2 + m * tip.T @ tip  # their Eq. 27a: the structure lumped at the cable end
        # modal damping of the cable (with the structure at its end) at cable_damping_ratio
        wc2, vc = sla.eigh(K_c2, M_c)
        Mv = M_c @ vc
        D_c = Mv @ np.diag(2 * p.cable_damping_ratio * np.sqrt(np.maximum(wc2, 0))) @ Mv.T
        return LabDynamics(
            about_B,
            self.n_modes,
            w,
            p.damping_ratio,
            p.u_max,
            static_force=-(vecs.T @ mm.stiffness @ q_s),
            los_base=mm.reflector_position + mm.reflector_phi @ q_s,
            los_phi=mm.reflector_phi @ vecs,
            gravity=p.gravity,
            cable_mass=M_c,
            cable_stiffness=K_c2,
            cable_damping=D_c,
            cable_tip=tip,
            friction_viscous=p.friction_viscous,
            friction_coulomb=p.friction_coulomb,
            friction_smoothing_rate=p.friction_smoothing_rate,
        )

    def _suspended_frequencies_hz(self):
        hold = self.maneuver("hold")
        pm = PerturbationModel(self.dynamics, hold, self.reference_command(hold), 1.0, 1.0, discretize=False)
        A, _, _ = pm.coefficients([0.0])
        n_q = 3 + pm.n_p
        stiff = A[0, n_q:, :n_q]  # velocity rows, position columns: M^-1 (-K) at rest
        lam = np.linalg.eigvals(stiff)
        w2 = np.sort(-lam.real)
        return np.sqrt(w2[w2 > 1e-10]) / (2 * math.pi)

    # ---- maneuvers ----------------------------------------------------------------
    def maneuver(self, spec="roll20", authority=1.0):
        """The zero-order bang-bang slew (see :mod:`scole_gym.physics.maneuver`)."""
        axis, angle_deg, name = resolve_maneuver(spec)
        return bang_bang(
            axis,
            angle_deg,
            self.dynamics.rigid_inertia,
            self.params.shuttle_moment_max,
            gravity_torque=self.dynamics.rigid_gravity_torque if self.config == "lab" else None,
            authority=authority,
            name=name,
        )

    def reference_command(self, maneuver):
        """u0(t) -> (..., 5): the zero-order shuttle moments, reflector forces zero
        (a :class:`ReferenceCommand`, which pickles)."""
        return ReferenceCommand(self, maneuver)

    def perturbation(self, maneuver, dt, horizon, n_substeps=None, feedforward=True, window=None):
        """The discretized first-order model about ``maneuver`` (cached per model instance).

        ``feedforward=False``: linearized about the maneuver, but its command is not applied (the
        input is the whole command); ``window``: the maps of some intervals alone; see
        :class:`~scole_gym.physics.perturbation.PerturbationModel`.
        """
        key = self._perturbation_key(maneuver, dt, horizon, n_substeps, feedforward)
        if window is not None:
            key = key + (tuple(window),)
        pinned = self.__dict__.setdefault("_pinned_perturbations", {})
        if key in pinned:
            return pinned[key]
        return fifo_get(self._perturbation_cache, key, lambda: PerturbationModel(
            self.dynamics, maneuver, self.reference_command(maneuver), dt, horizon, n_substeps, feedforward, window=window
        ), _PERTURBATION_CACHE_SIZE)

    @staticmethod
    def _perturbation_key(maneuver, dt, horizon, n_substeps, feedforward):
        return (tuple(np.asarray(maneuver.axis, float).tolist()), float(maneuver.angle), float(maneuver.alpha),
                float(dt), float(horizon), n_substeps, bool(feedforward))

    def stored_perturbation(self, maneuver, dt, horizon, n_substeps=None, feedforward=True, window=None):
        """The perturbation model :meth:`perturbation` would return, if this model holds it
        already (else None): nothing is built."""
        key = self._perturbation_key(maneuver, dt, horizon, n_substeps, feedforward)
        if window is not None:
            key = key + (tuple(window),)
        return self.__dict__.get("_pinned_perturbations", {}).get(key) or self._perturbation_cache.get(key)

    def drop_perturbations(self):
        """Forget every perturbation model this model holds (:meth:`perturbation`'s cache and the
        pinned ones of :meth:`store_perturbation`); whoever holds one keeps it.  The model cache
        of :func:`make_model` calls it on the models past its newest ones."""
        self._perturbation_cache.clear()
        self.__dict__.pop("_pinned_perturbations", None)

    def store_perturbation(self, pm, pin=False, window=None):
        """Keep ``pm`` (a :class:`~scole_gym.physics.perturbation.PerturbationModel` of this
        model, e.g. read from the disk cache of :mod:`scole_gym.envs.library`) as what
        :meth:`perturbation` returns for its maneuver and discretization (and ``window``, as
        :meth:`perturbation` was given it); ``pin``: never evicted (a maneuver library's models)."""
        key = self._perturbation_key(pm.maneuver, pm.dt, pm.horizon, None if pm.n_substeps_given is None else pm.n_substeps,
                                     pm.feedforward)
        if window is not None:
            key = key + (tuple(window),)
        if pin:
            self.__dict__.setdefault("_pinned_perturbations", {})[key] = pm
        elif key not in self._perturbation_cache:
            fifo_put(self._perturbation_cache, key, pm, _PERTURBATION_CACHE_SIZE)

    # ---- outputs --------------------------------------------------------------------
    def los_inertial(self, C, zeta):
        """Unit line of sight, feed (mast root) to reflector c.m., inertial axes."""
        r = self.dynamics.los_body(zeta[..., : self.n_modes])
        li = (np.swapaxes(C, -1, -2) @ r[..., None])[..., 0]
        return li / np.linalg.norm(li, axis=-1, keepdims=True)

    def initial_los(self):
        r = self.dynamics.los_base
        return r / np.linalg.norm(r)

    def target_los(self, maneuver):
        """The initial LOS rotated by the maneuver (``docs/scole.md`` section 4)."""
        return maneuver.final_rotation @ self.initial_los()

    def pointing_error_deg(self, C, zeta, target_los):
        """Angle between the LOS and the target LOS (degrees); atan2 keeps small angles exact."""
        los = self.los_inertial(C, zeta)
        s = np.linalg.norm(np.cross(los, target_los), axis=-1)
        c = np.sum(los * target_los, axis=-1)
        return np.degrees(np.arctan2(s, c))

    def elastic_energy(self, zeta, zeta_dot):
        """Kinetic plus strain energy of the elastic modes (J)."""
        n = self.n_modes
        return self.dynamics.elastic_energy(zeta[..., :n], zeta_dot[..., :n])

    def vibration_energy(self, C, zeta, zeta_dot):
        """Kinetic plus strain energy of the elastic vibration about the static equilibrium at
        attitude C (J; see ``dynamics.static_deflection``): the elastic energy in orbit."""
        n = self.n_modes
        return self.dynamics.vibration_energy(C, zeta[..., :n], zeta_dot[..., :n])

    def describe(self):
        lines = [f"SCOLE model: config={self.config}, n_modes={self.n_modes}, n_elements={self.params.n_elements}"]
        lines.append("frequencies (Hz): " + ", ".join(f"{f:.4f}" for f in self.frequencies_hz[:10]))
        return "\n".join(lines)


class ReferenceCommand:
    """The zero-order command of a maneuver on a model: ``u0(t) -> (..., 5)``, the shuttle
    moments that fly the rigid body along the bang-bang slew (against gravity in the
    laboratory), the reflector forces zero.  Built by :meth:`SCOLEModel.reference_command`; a
    plain object (not a closure), so that models, environments and controllers pickle."""

    def __init__(self, model, maneuver):
        dyn = model.dynamics
        self.maneuver = maneuver
        self.inertia = dyn.rigid_inertia
        self.gravity_torque = dyn.rigid_gravity_torque if model.config == "lab" else None
        self.Je = self.inertia @ maneuver.axis
        self.gyro = np.cross(maneuver.axis, self.Je)
        self.T, self.alpha = maneuver.duration, maneuver.alpha
        self.e3 = tuple(maneuver.axis.tolist())
        if self.gravity_torque is not None:
            self.g_I = dyn.g_inertial.tolist()
            self.S0 = dyn.S0.tolist()

    def __call__(self, t):
        if np.ndim(t) == 0:  # fast scalar path (called at every integrator stage)
            t = float(t)
            T, alpha = self.T, self.alpha
            if t < 0.0 or t >= T:
                td = tdd = 0.0
            elif t < T / 2:
                td, tdd = alpha * t, alpha
            else:
                td, tdd = alpha * (T - t), -alpha
            out = np.zeros(5)
            out[:3] = tdd * self.Je + (td * td) * self.gyro
            if self.gravity_torque is not None:
                # the weight's moment about B at the nominal attitude, in plain floats:
                # S0 x (C0 g) with C0 = R(axis, theta)^T
                if t <= 0.0:
                    th = 0.0
                elif t < T / 2:
                    th = 0.5 * alpha * t * t
                elif t < T:
                    th = self.maneuver.angle - 0.5 * alpha * (T - t) ** 2
                else:
                    th = self.maneuver.angle
                c, s_ = math.cos(th), math.sin(th)
                gv, S0, e3 = self.g_I, self.S0, self.e3  # C0 g = g c + (g x e) s + e (e.g)(1 - c)
                ex, ey, ez = e3
                eg = ex * gv[0] + ey * gv[1] + ez * gv[2]
                gxe = (gv[1] * ez - gv[2] * ey, gv[2] * ex - gv[0] * ez, gv[0] * ey - gv[1] * ex)
                gb = [gv[i] * c + gxe[i] * s_ + e3[i] * eg * (1 - c) for i in range(3)]
                out[0] -= S0[1] * gb[2] - S0[2] * gb[1]
                out[1] -= S0[2] * gb[0] - S0[0] * gb[2]
                out[2] -= S0[0] * gb[1] - S0[1] * gb[0]
            return out
        M = self.maneuver.command(t, self.inertia, self.gravity_torque)
        return np.concatenate([M, np.zeros(M.shape[:-1] + (2,))], axis=-1)


#: make_model's models (scole_gym.caching's FIFO: keyed by the parameters' values, not by the
#: objects passed, so not functools.lru_cache), and each model's perturbation models (a dict
#: pickled with the model).  160 holds the hard challenge tier's structures (9 structures, each
#: in a drift chain of 8 segments of both signs: 153 models), so that a second env on a tier
#: solves no eigenproblem again; at 16 every build of that tier missed every one.  A model is
#: about 0.5 MB, but its perturbation models are up to 6.7 MB each (the orbit's roll20 record):
#: only the newest :data:`_MODELS_WITH_MAPS` models inserted keep theirs, an older one drops them
#: when a new model comes in (an env that flies them holds them still; a later one builds or
#: reads them again), so the maps kept stay what a cache of 16 models kept.
_MODEL_CACHE: dict = {}
_MODEL_CACHE_SIZE = 160
_MODELS_WITH_MAPS = 16
_PERTURBATION_CACHE_SIZE = 8


def _insert_model(key, build):
    """Build the model of ``key`` into the cache (a miss), and drop the perturbation models of
    the one that falls past the newest :data:`_MODELS_WITH_MAPS`."""
    model = fifo_put(_MODEL_CACHE, key, build(), _MODEL_CACHE_SIZE)
    if len(_MODEL_CACHE) > _MODELS_WITH_MAPS:
        _MODEL_CACHE[list(_MODEL_CACHE)[-_MODELS_WITH_MAPS - 1]].drop_perturbations()
    return model


def _freeze(value):
    if isinstance(value, np.ndarray):
        return ("__array__", tuple(value.shape), tuple(value.ravel().tolist()))
    return value


def make_model(config="orbit", n_modes=10, align_modes_to=None, **overrides):
    """Build (or fetch from an in-process cache) the SCOLE model for ``config``.

    Args:
        config: ``"orbit"`` (Meirovitch, Quinn and Norris 1984, Eqs. 1-18) or ``"lab"`` (Eqs. 19-33).
        n_modes: number of retained elastic modes (the lowest free-free ones).
        align_modes_to: None, or another model of the same configuration, ``n_modes`` and
            discretization (the nominal structure, say, of a perturbed one): the modes retained
            are those that match its modes one for one by the modal assurance criterion, in its
            order and with its signs (:func:`free_free_modes`; ``mode_mac`` gives each match), so
            that a modal coordinate of this model means the motion it means in the other.  An
            eigensolver's signs are arbitrary: without it, a 0.1 % change of the stiffness can
            flip modes, and a feedback designed on the other model then pushes where it should
            damp.  The structural variants of the environments' ``randomize`` are aligned to the
            nominal model.
        **overrides: any field of :class:`OrbitParameters` / :class:`LabParameters` (SI units).
    """
    if config not in CONFIGS:
        raise ValueError(f"config must be one of {list(CONFIGS)}, got {config!r}")
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
        raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
    cls = _PARAMETER_CLASSES[config]
    names = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ValueError(f"unknown parameter(s) {bad} for config {config!r}; allowed: {sorted(names)}")
    params = cls(**overrides)  # validates
    key = tuple(sorted((k, _freeze(getattr(params, k))) for k in names))
    if align_modes_to is not None:
        _alignment_reference(align_modes_to, config, params, int(n_modes))
    ref_key = None if align_modes_to is None else _model_params_key(align_modes_to)
    key = (config, int(n_modes), key, ref_key)
    if key in _MODEL_CACHE:
        return _MODEL_CACHE[key]
    return _insert_model(key, lambda: SCOLEModel(config, params, int(n_modes), align_modes_to=align_modes_to))


def _model_params_key(model):
    """What defines an unaligned model: its configuration, number of modes and parameters."""
    names = [f.name for f in dataclasses.fields(model.params)]
    return (model.config, int(model.n_modes), tuple(sorted((k, _freeze(getattr(model.params, k))) for k in names)))
