"""The slew problem of one environment: what a controller may know, frozen.

:class:`SlewProblem` is the public description of the task an environment poses: the nominal
model, the maneuver, the discretization, the scales of the observation, the command limits,
the per-step reference tables and the initial state.  It holds no episode state and no
randomized truth.  The environment's :class:`~scole_gym.envs.task.SlewTask` is built on it
(``task.problem``); the baselines and :mod:`scole_gym.bounds` read it, through
:func:`problem_of`, instead of the task's internals::

    problem = problem_of(gymnasium.make("scole_gym/OrbitSlew-v0"))
    problem.dt, problem.u_max, problem.initial_state()
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..physics import make_model
from ..physics.maneuver import Maneuver
from .reward import TOLERANCE_RAD

ACTUATORS = {"both": (0, 1, 2, 3, 4), "shuttle": (0, 1, 2), "reflector": (3, 4)}
DEFAULT_CONTROL_DT = {"orbit": 0.05, "lab": 0.02}
MAX_STEPS = 200_000  # steps per episode (max_time_s / control_dt)
MAX_TABLE_GIB = 4.0  # memory of the per-step tables of one environment
#: the episode's length beyond the bang-bang slew when max_time_s is not given (s)
EXTRA_TIME_S = {"orbit": 40.0, "lab": 15.0}


def _frozen(a):
    """A read-only view of ``a`` (the problem's arrays are shared, never written)."""
    v = np.asarray(a).view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class SlewProblem:
    """The nominal problem of a slew environment (read-only; arrays are read-only views).

    Model: config (``"orbit"``/``"lab"``), nominal_model (the unrandomized ``SCOLEModel``),
    dynamics (``"perturbation"``/``"nonlinear"``), maneuver (the reference flown), target_maneuver
    (the slew to the target), reference (the option as given), feedforward (the env applies the
    reference command, so the action is the feedback).  Discretization: dt (s), max_time_s (s),
    max_steps.  Scales: state_scale (n_x,) (units of the pointing tolerance), energy_ref_j (E_ref:
    a first-mode vibration whose LOS amplitude is the tolerance), sensor_scale (14,), los_length (m).
    Limits: u_max (5,), actuators and act_idx (what the action drives), du_lo/du_hi (max_steps + 1,
    5): per-interval feedback bounds that keep ``u0 + du`` within ``u_max``.
    Tables (k = 0..max_steps, t = k dt): u0_start (.., 5), the reference command (zeros without
    feedforward); C0_table (.., 3, 3), om0_table (.., 3): the nominal attitude and rate; tgt_body
    (.., 3): the target LOS in nominal body axes.  Observation: observation, sensor_noise (1 sigma
    per sensor kind), initial_spread (``randomize["initial"]``): see :meth:`initial_state`;
    observe_target (the observation ends with the target's three entries).  The observation's
    layout (:attr:`time_index`, :attr:`obs_dim`, :attr:`n_target`) is read from here, by the env
    that writes it and by the controllers that read it.
    """

    config: str
    dynamics: str
    nominal_model: object
    maneuver: Maneuver
    target_maneuver: Maneuver
    feedforward: bool
    reference: object
    dt: float
    max_time_s: float
    max_steps: int
    state_scale: np.ndarray
    energy_ref_j: float
    sensor_scale: np.ndarray
    los_length: float
    u_max: np.ndarray
    actuators: str
    act_idx: np.ndarray
    du_lo: np.ndarray
    du_hi: np.ndarray
    u0_start: np.ndarray
    C0_table: np.ndarray
    om0_table: np.ndarray
    tgt_body: np.ndarray
    observation: str
    sensor_noise: dict
    initial_spread: float
    observe_target: bool = False

    @property
    def angle_deg(self):
        """The slew angle to the target (deg; 0 for the hold)."""
        return math.degrees(self.target_maneuver.angle)

    @property
    def n_x(self):
        """The number of perturbation coordinates: attitude (3), elastic (n_p), rates (3 + n_p)."""
        return 6 + 2 * self.nominal_model.dynamics.n_p

    @property
    def n_measured(self):
        """The observation's leading measured entries (linear units, ``value / scale``): the
        state's n_x (``observation="state"``) or the 14 sensor readings (``"sensors"``)."""
        return self.n_x if self.observation == "state" else 14

    @property
    def n_target(self):
        """The observation's trailing target entries: 3 with ``observe_target``, else 0."""
        return 3 if self.observe_target else 0

    @property
    def time_index(self):
        """The index of the observation's ``t / max_time_s`` entry (the maneuver's phase follows
        it, then the target's entries where ``observe_target``)."""
        return self.n_measured

    @property
    def obs_dim(self):
        """The observation's size: the measured entries, the two time entries and the target's."""
        return self.n_measured + 2 + self.n_target

    @property
    def diverge_deg(self):
        """The divergence angle of this maneuver flown alone (deg): its angle + 30, at most 179
        (an env of a library diverges at the largest of its maneuvers')."""
        return min(self.angle_deg + 30.0, 179.0)

    def replace(self, **changes):
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def initial_state(self, rng=None, fraction=1.0):
        """The state at t = 0 in perturbation coordinates, (n_x,).

        Without ``rng`` the nominal one: zero, or for the hold (a zero-angle maneuver) a
        structure ringing in its first two modes, each giving a LOS error of 5 x the tolerance.
        With a generator, plus ``fraction * initial_spread * state_scale * uniform(-1, 1)`` per
        entry (the env's reset draws it from the episode's generator; ``fraction``, in [0, 1], is
        the episode band's (:mod:`scole_gym.envs.band`): the draw is made whatever its value, so the generator's later draws do
        not depend on it).
        """
        x = np.zeros(self.n_x)
        if self.angle_deg == 0.0:
            n = self.nominal_model.n_modes
            x[3 : 3 + min(2, n)] = 5.0 * self.state_scale[3 : 3 + min(2, n)]
        scale = self.initial_spread
        if rng is not None and scale:
            x += scale * self.state_scale * rng.uniform(-1, 1, x.size) * fraction
        return x

    # ---- construction -------------------------------------------------------------------------
    @classmethod
    def from_options(cls, opts, maneuver=None, max_time_s=None):
        """The problem of validated :class:`~scole_gym.envs.options.TaskOptions` for one of its
        maneuvers (``maneuver``, a preset name or pair of ``opts.maneuver_set``; default its
        first), with the episode length ``max_time_s`` (default the option's, else the slew plus
        :data:`EXTRA_TIME_S`); raises ValueError where the episode's per-step tables would not
        fit in memory."""
        model = nominal_model(opts)
        spec = opts.maneuver_set.maneuvers[0] if maneuver is None else maneuver
        if isinstance(opts.reference, Maneuver):
            maneuver = opts.reference
            target_maneuver = model.maneuver((opts.reference.axis, math.degrees(opts.reference.angle)))
        else:
            maneuver = model.maneuver(spec)
            target_maneuver = maneuver
        feedforward = opts.reference != "none"
        if max_time_s is None:
            max_time_s = default_max_time_s(opts, [maneuver])
        dt = opts.control_dt
        _check_horizon(opts, model, maneuver, max_time_s, dt)
        max_steps = int(math.ceil(max_time_s / dt - 1e-9))
        state_scale, energy_ref_j, sensor_scale, los_length = _scales(model)
        du_lo, du_hi, u0_start = _reference_bounds(model, maneuver, feedforward, dt, max_steps)
        t = dt * np.arange(max_steps + 1)
        C0_table = maneuver.dcm(t)
        tgt_body = C0_table @ model.target_los(target_maneuver)
        return cls(
            config=opts.config, dynamics=opts.dynamics, nominal_model=model, maneuver=maneuver,
            target_maneuver=target_maneuver, feedforward=feedforward, reference=opts.reference, dt=dt,
            max_time_s=max_time_s, max_steps=max_steps, state_scale=_frozen(state_scale), energy_ref_j=energy_ref_j,
            sensor_scale=_frozen(sensor_scale), los_length=los_length, u_max=_frozen(model.u_max),
            actuators=opts.actuators, act_idx=_frozen(np.array(ACTUATORS[opts.actuators])), du_lo=_frozen(du_lo),
            du_hi=_frozen(du_hi), u0_start=_frozen(u0_start), C0_table=_frozen(C0_table),
            om0_table=_frozen(maneuver.omega(t)), tgt_body=_frozen(tgt_body), observation=opts.observation,
            sensor_noise=dict(opts.sensor_noise), initial_spread=(opts.randomize or {}).get("initial", 0.0),
            observe_target=bool(opts.observe_target),
        )


def nominal_model(opts):
    """The unrandomized model of validated options (``make_model``'s in-process cache)."""
    return make_model(opts.config, n_modes=int(opts.n_modes), **(opts.model_overrides or {}))


def default_max_time_s(opts, maneuvers):
    """The episode length of options whose maneuvers are ``maneuvers`` (zero-order
    :class:`Maneuver` objects): ``max_time_s`` if given, else :func:`record_length`."""
    if opts.max_time_s is not None:
        return opts.max_time_s
    return record_length(opts.config, maneuvers)


def record_length(config, maneuvers):
    """The default record of ``config`` for ``maneuvers``: the longest slew plus
    :data:`EXTRA_TIME_S`, in whole seconds."""
    return math.ceil(max(m.duration for m in maneuvers) + EXTRA_TIME_S[config])


def problem_of(obj):
    """The :class:`SlewProblem` of a (possibly wrapped) single or vector SCOLE env, of a
    :class:`~scole_gym.envs.task.SlewTask`, or the problem itself; raises ValueError for
    anything else."""
    if isinstance(obj, SlewProblem):
        return obj
    problem = getattr(obj, "problem", None)
    if problem is None:
        task = getattr(getattr(obj, "unwrapped", obj), "task", None)
        problem = getattr(task, "problem", None)
    if not isinstance(problem, SlewProblem):
        raise ValueError(f"expected a scole_gym slew environment (possibly wrapped), its task or its problem, got {obj!r}")
    return problem


def _check_horizon(opts, model, maneuver, max_time_s, dt):
    """The episode's steps and per-step tables must fit in memory (MAX_STEPS, MAX_TABLE_GIB)."""
    steps = max_time_s / dt
    n_x = 6 + 2 * model.dynamics.n_p
    # the perturbation model keeps ~3 maps of n_x x (n_x + 6) per step
    gib = steps * 8.0 * (3 * n_x * (n_x + 6) if opts.dynamics == "perturbation" else 64) / 2**30
    if not (steps <= MAX_STEPS and gib <= MAX_TABLE_GIB):
        why = "" if opts.max_time_s is not None else (
            f" (the default: the {maneuver.duration:.6g} s slew + margin"
            + (f", with model_overrides={opts.model_overrides!r})" if opts.model_overrides else ")"))
        raise ValueError(
            f"max_time_s={max_time_s!r}{why} at control_dt={dt!r} is {steps:.6g} steps, whose per-step "
            f"tables need {gib:.3g} GiB; allowed: at most {MAX_STEPS:,} steps and {MAX_TABLE_GIB} GiB (a shorter "
            "max_time_s, a larger control_dt or fewer n_modes)"
        )


def _scales(model):
    """``(state_scale, energy_ref_j, sensor_scale, los_length)``: scales that make every
    observation entry of order one (units of the tolerance)."""
    dyn = model.dynamics
    n, n_p = model.n_modes, dyn.n_p
    r = dyn.los_base
    L = float(np.linalg.norm(r))
    los_hat = r / L
    perp = np.eye(3) - np.outer(los_hat, los_hat)
    sens = np.linalg.norm(perp @ dyn.los_phi, axis=0) / L  # LOS angle per unit modal coordinate
    w = model.modal_frequencies_rad
    w1 = float(w[0])
    s1 = TOLERANCE_RAD / max(sens[0], 1e-12)
    # reference elastic energy: a first-mode vibration whose LOS amplitude is the tolerance
    energy_ref_j = 0.5 * w1**2 * s1**2
    s_modes = np.minimum(TOLERANCE_RAD / np.maximum(sens, 1e-12), np.sqrt(2 * energy_ref_j) / w)
    att = np.full(3, TOLERANCE_RAD)
    rate = np.full(3, TOLERANCE_RAD * w1)
    pos = [s_modes]
    vel = [s_modes * w]
    if n_p > n:  # laboratory cable coordinates (m): a B displacement of tolerance x mast length
        nc = n_p - n
        pos.append(np.full(nc, TOLERANCE_RAD * L))
        vel.append(np.full(nc, TOLERANCE_RAD * L * 2 * math.pi * 0.4))
    state_scale = np.concatenate([att, *pos, rate, *vel])
    # sensors: gyro, reflector gyro, accelerometers (shuttle, reflector), LOS (2)
    acc = TOLERANCE_RAD * L * w1**2
    sensor_scale = np.concatenate([rate, rate, np.full(3, acc), np.full(3, acc), np.full(2, TOLERANCE_RAD)])
    return state_scale, energy_ref_j, sensor_scale, L


def _reference_bounds(model, maneuver, feedforward, dt, K):
    """``(du_lo, du_hi, u0_start)``: per-interval bounds on the feedback so that u0(t) + du stays
    within the limits, and the reference command at each interval's start."""
    u_max = model.u_max
    lo = np.tile(-u_max, (K + 1, 1))
    hi = np.tile(u_max, (K + 1, 1))
    u0_start = np.zeros((K + 1, 5))
    if feedforward:
        u0 = model.reference_command(maneuver)
        ts = dt * (np.arange(K)[:, None] + np.linspace(0, 1, 9)[None, :])
        ts = np.clip(ts, 0, None)
        vals = u0(ts.ravel()).reshape(K, 9, 5)
        u0_start[:K] = vals[:, 0]  # the reference command at each interval start
        # include the values just either side of the breakpoints
        for bp in maneuver.breakpoints:
            k = int(bp // dt)
            if 0 <= k < K:
                side = u0(np.array([bp - 1e-9, bp + 1e-9]))
                vals[k, 0] = np.minimum(vals[k, 0], side.min(axis=0))
                vals[k, -1] = np.maximum(vals[k, -1], side.max(axis=0))
        lo[:K] = -u_max - vals.min(axis=1)
        hi[:K] = u_max - vals.max(axis=1)
    return np.minimum(lo, 0.0), np.maximum(hi, 0.0), u0_start
