"""The single SCOLE slew environments (``scole_gym/OrbitSlew-v0``, ``scole_gym/LabSlew-v0``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..validation import check_positive
from .band import BandAccess, split_band_options
from .fast_step import FastStepper
from .observation import info_of_first, observation_scale, observation_space
from .task import DEFAULT_REWARD_WEIGHTS, DEFAULT_SENSOR_NOISE, TOLERANCE_DEG, SlewTask, TaskOptions, as_action

_DOC = """
    ## Description

    The NASA SCOLE problem{where}: a rigid Space Shuttle carries a flexible mast (two bending
    planes and torsion) with a reflector whose centre of mass is offset from the mast tip. Slew
    the line of sight (LOS, from the mast root to the reflector c.m.) through the maneuver in
    minimum time, then hold it within {tol} degrees while the lightly damped mast (0.3 % of
    critical) rings. The dynamics are the perturbation model of Meirovitch, Quinn and Norris
    (1984, Eq. 34) about a rigid bang-bang slew, or their hybrid nonlinear equations
    ({eqs}); see ``scole_gym.physics``.

    ## Action Space

    ``Box(-1, 1, (n_act,), float32)``, scaled to the actuator limits. With
    ``reference="bang-bang"`` the action is the feedback added to the zero-order bang-bang
    command; with ``reference="none"`` it is the whole command. The total command saturates at
    the limits; actions outside [-1, 1] are clipped; a NaN, infinite, complex or non-numeric
    action, or one of another shape than ``(n_act,)`` (``(1, n_act)`` too), raises ``ValueError``.

    | index (actuators="both") | meaning | min | max | unit |
    |---|---|---|---|---|
    | 0, 1, 2 | shuttle moments about body x, y, z | -{mmax} | {mmax} | N m |
    | 3, 4 | reflector forces along body x, y (at its c.m.) | -{fmax} | {fmax} | N |

    ``actuators="shuttle"`` keeps indices 0-2, ``"reflector"`` indices 3-4.

    ## Observation Space

    ``Box(low, high, (d,), float32)``, in linear units: every measured entry is ``value / scale``
    (within +-1e30, where a diverged state is held), one *scale* the 0.02 degree tolerance (or
    the rate, modal amplitude or acceleration that produces it), so 1 means one tolerance; the
    scales are ``env.unwrapped.observation_scale`` (rad, rad/s, the modal coordinates' units;
    the sensors' rad/s, m/s^2, rad). The trailing entries lie in [-1, 1] (bounds +-10). A
    state feedback is linear in it. ``scole_gym.wrappers.AsinhObservation(env)`` observes
    ``asinh(value / scale) / asinh(1000)`` instead (``Box(-10, 10)``: 1 means 1000
    tolerances, so the small errors that matter stay visible to a neural network), the
    learners' default.

    * ``observation="state"`` (d = 6 + 2 n_p + 2): attitude error (3, body, relative to the
      nominal maneuver; relative to the target with ``reference="none"``), the generalized
      coordinates (n_p: the n elastic modes{cable}), the rate error (3), the generalized rates
      (n_p); then ``t / max_time_s`` and the maneuver phase in [-1, 1]; then, with
      ``observe_target`` (the default for a maneuver distribution; d + 3), the episode's target:
      the slew's rotation vector (unit axis times angle, rad) over pi.
    * ``observation="sensors"`` (d = 16): rate gyros on the shuttle and on the reflector (3 + 3),
      accelerometers at the mast root and at the reflector (3 + 3), a LOS sensor (2), with white
      noise (``sensor_noise``, default {noise}); then the two time entries (and the target's three).

    ## Rewards

    Per step, with ``f = control_dt / T_ref`` (``T_ref`` the rigid bang-bang time of the
    maneuver, at least 5 first-mode periods) so that returns compare across maneuvers:

        r = - f [ w_time 1(not settled) + w_pointing ln(1 + e/0.02 deg)/ln(1001)
                  + w_energy ln(1 + E/E_ref)/ln(1001) + w_effort mean((u/u_max)^2) ]
            + w_settle_bonus 1(settles now) - w_diverge_penalty 1(diverged)

    e the pointing error, E the vibration energy (the elastic modes' kinetic plus strain energy
    about their static deflection at the current attitude: in the laboratory a structure at rest
    at any attitude has none; in orbit it is the elastic energy), ``E_ref`` the energy of a
    first-mode vibration whose LOS amplitude is the tolerance. Default weights: {weights}. Every component is in
    ``info["reward_components"]``. An episode's band set from outside takes the place of the 0.02 deg (see Band).

    ## Starting State

    At rest at the initial attitude. For ``maneuver="hold"`` the structure starts ringing in its
    first two modes, each giving a LOS error of 5 tolerances. ``randomize={{"initial": s}}`` adds a
    uniform deviation of s scale units to every state entry; ``"stiffness"``, ``"damping"``,
    ``"mass"`` (relative spreads) build ``n_variants`` (default 4) perturbed structures once, from
    a generator of their own seeded by ``"variant_seed"`` (default 0), so that the same options
    give the same structures in every env and the same reset seed gives the same episode
    whenever it is given; each reset picks one of them or the nominal one. The zero-order
    maneuver and the observation scales always come from the nominal model. A variant's modes
    are matched to the nominal's (signs, and order where frequencies cross: ``make_model``'s
    ``align_modes_to``), so its modal coordinates mean the nominal's motions; its pointing
    error, vibration energy and sensor readings are those of its own structure, and its target
    is the nominal's (an inertial direction).

    ## Episode End

    * ``terminated`` when settled: pointing error <= 0.02 deg, vibration energy <= E_ref and
      rate error <= 0.005 deg/s (the tolerance per 4 s) at a sample; so the flag comes on where
      the pointing error enters the band for good, the settling time that
      ``scole_gym.evaluation`` measures on the whole record (``terminate_on_settle=False`` runs
      on to the time limit);
    * ``terminated`` when diverged: a non-finite state or a pointing error beyond the maneuver
      angle + 30 deg (``info["diverged"]``, with the penalty);
    * ``truncated`` at ``max_time_s`` (default: slew time + {extra} s), that is after
      ``env.unwrapped.max_episode_steps`` = ceil(max_time_s / control_dt) steps.

    The env enforces this limit itself, so ``env.spec.max_episode_steps`` is ``None``: the
    number depends on the options (the maneuver's slew time, ``max_time_s``, ``control_dt``),
    and a fixed registered value would make ``gymnasium.make`` add a ``TimeLimit`` that cuts
    longer slews short (and would be passed to the vector entry point as an option). Read
    ``env.unwrapped.max_episode_steps`` (the vector env: ``envs.unwrapped.max_episode_steps``),
    for example for sb3-contrib's ``TimeFeatureWrapper(env, max_steps=...)``.

    ``info`` always holds ``pointing_error_deg``, ``elastic_energy_j`` (the vibration energy E),
    ``settled``, ``diverged``, ``time_s``, ``command`` (total [Mx, My, Mz] N m and [Fx, Fy] N),
    ``feedback`` (the part added to the reference), ``reward_components`` (a dict of the terms) and
    ``maneuver``, ``{{"axis": the unit axis (3,), "angle_deg": float, "index": int}}`` (the
    maneuver's index in the library; 0 for a fixed maneuver, -1 on a continuous distribution); once
    a band was set before the episode began (see Band) also ``tolerance_deg``, the episode's band; with the challenge ``loads`` also
    ``cost`` and ``structural_loads``. Every value is a number, a numpy array or a dict of them, so
    that Gymnasium's vector envs stack it into numeric arrays; the vector env gives that stacked
    form itself (one row per copy, and a bool mask ``_key`` beside each entry, nested ones too).

    ## Band

    The band of the reward's pointing term and of the settle test is 0.02 deg unless set from
    outside, for the episodes from the next reset on: ``env.unwrapped.set_band(tolerance_deg=t,
    initial_fraction=f)`` or ``env.reset(options={{"tolerance_deg": t, "initial_fraction": f}})``
    (the same, at this reset; either key may be left out). ``t`` (deg, in [0.02, 10]) replaces the
    0.02 deg in the pointing term and the settle test, whose energy and rate thresholds scale with
    it (by ``(t / 0.02)^2`` and ``t / 0.02``); ``f`` (in [0, 1], with ``randomize["initial"] > 0``)
    scales the randomized initial deviation (the draw is made and then scaled, so a seed draws
    what it draws with f = 1). Each reset fixes its episode's band (``env.unwrapped.tolerance_deg``,
    ``initial_fraction``). The env counts nothing across episodes: a training curriculum
    (``agents.curriculum``, the ``curriculum`` key of a hyperparameter file's ``train.py``
    section) is a schedule of bands that ``agents.callbacks.CurriculumCallback`` sets from the
    model's steps. The env option ``curriculum`` is refused with that pointer. With the band at
    0.02 deg and 1 the env steps as one with none set (``info`` then still holds ``tolerance_deg``).
    ``info`` holds ``tolerance_deg`` from the first episode begun after a value was set (a band set
    mid-episode enters the next one's, as its values do); ``set_band()`` with no value sets nothing.

    ## Arguments

    ```python
    import gymnasium as gym
    import scole_gym

    env = gym.make("scole_gym/{env_id}", maneuver="roll20", dynamics="perturbation",
                   n_modes=10, control_dt={dt}, reference="bang-bang", actuators="both",
                   observation="state")
    ```

    * ``maneuver``: ``"roll20"`` (20 deg about body x), ``"pitch90"``, ``"hold"``, or
      ``(axis, angle_deg)``; or a distribution drawn from at every reset (from the episode's own
      generator): ``{{"axis": "random", "angle_deg": [lo, hi]}}`` (an axis uniform on the sphere,
      the angle uniform in the range), ``{{"axis": [x, y, z], "angle_deg": [lo, hi]}}``, or a list
      of maneuvers. A distribution is a library of ``n`` maneuvers (default 32) drawn once from
      its own ``seed`` (default 0), each with its perturbation model built once and cached on disk
      (``scole_gym.envs.library``); ``info["maneuver"]`` is the episode's axis, angle and library
      index at reset and every step, and after a reset ``env.unwrapped.task.problem`` is the episode's
      (a baseline's ``from_env`` plans it). The reward's ``T_ref`` and the divergence angle are
      those of the library's longest and largest slews, ``max_time_s`` (default) its longest
      slew's. On ``dynamics="nonlinear"`` a dict may ask for a continuous distribution instead,
      ``{{"axis": "random", "angle_deg": [lo, hi], "n": "continuous"}}`` (no library, no ``seed``):
      every reset draws a fresh axis and angle from the episode's own generator and makes the
      episode's tables for it; the record, ``T_ref`` and the divergence angle are then those of
      the distribution's longest slew (at ``hi`` about its slowest axis,
      ``scole_gym.envs.maneuvers.longest_slew``) and largest angle, whatever the draw (the
      perturbation dynamics refuse it: each maneuver needs a model); ``observe_target``: None
      (the default: for a distribution), True or False;
    * ``dynamics``: ``"perturbation"`` (linear time-varying, one matrix-vector product per step)
      or ``"nonlinear"`` (Lawson RK4 in substeps of at most 25 ms, 5 ms in the laboratory: 2 and 4
      per step at the default control intervals);
    * ``n_modes``, ``control_dt`` (s), ``max_time_s``;
    * ``reference``: ``"bang-bang"``, ``"none"`` or a ``scole_gym.physics.Maneuver`` (for
      example ``model.maneuver("roll20", authority=0.8)``, a slower slew that leaves feedback
      margin). With ``"none"`` the perturbation model is still linearized about the bang-bang
      trajectory of the maneuver (not about rest), so it is accurate for slews that stay near it
      and loses accuracy for ones far from it (see ``benchmarks/reference_none_error.py``);
    * ``actuators``: ``"both"``, ``"shuttle"``, ``"reflector"``;
    * ``observation``: ``"state"`` or ``"sensors"``; ``sensor_noise``: dict with ``gyro`` (rad/s),
      ``accel`` (m/s^2), ``los`` (rad);
    * ``randomize``: None or a dict (see Starting State); ``reward_weights``: dict of weights;
    * ``model_overrides``: physical parameters passed to ``scole_gym.make_model``;
    * ``challenge``: None (the default: the ideal problem, stepped as without the option), a tier
      ``"easy"``, ``"medium"`` or ``"hard"`` (``scole_gym.envs.challenge.TIERS``, chosen by
      measurement: docs/scole.md's table of them), or a dict of single challenges
      (``scole_gym.envs.challenge``; docs/scole.md, "Real-world challenges"): ``action_delay`` and
      ``observation_delay`` (control steps; the observation's measured entries, not its time and
      target entries); on the agent's scaled command (the feedback with ``reference="bang-bang"``),
      before the saturation, which stays as it is: ``dead_band`` and ``quantization`` (fractions
      of the limit), ``lag_hz`` (a first-order lag of that bandwidth), ``rate_limit`` (a fraction
      of the limit per second, or ``{{"torque": r, "force": r}}``); ``disturbance``
      (``{{"torque": a, "noise": s}}``, fractions of the shuttle's torque limit: a torque on the
      shuttle, constant per episode about a random axis, plus white noise; 1e-4 is ~1.4 N m, the
      aerodynamic torque at 300 km); with ``observation="sensors"`` only, ``bias`` (1 sigma per
      kind as ``sensor_noise``, drawn per episode), ``los_quantization`` (rad), ``dropped`` and
      ``stuck`` (``{{"probability": p, "steps": n}}``: a sensor reads zero or repeats its last
      reading for n observations); ``loads`` (True, or a dict of limits ``bending_nm``,
      ``torsion_nm``, ``accel_ms2``; defaults ``LOAD_LIMITS``): ``info["cost"]`` at every step, the
      number of limits exceeded by the mast-root bending moment and torsion and the reflector's
      acceleration (``info["structural_loads"]``), the reward unchanged; ``structure`` (``randomize``'s
      structural keys, which ``randomize`` may then not give, and ``drift``, ``drift_steps``,
      ``drift_sign``): the per-episode structure ``randomize`` draws, and the mast's stiffnesses
      times ``1 + drift * t / T`` within the episode (a chain of ``drift_steps`` structures; with
      ``drift_sign="random"`` the sign drawn per episode). Every draw is from the episode's own generator; a tier's
      sensing entries do not apply on ``observation="state"``. A challenge steps by the batched
      path (slower than the single env's fast step);
    * ``render_mode``: ``"rgb_array"`` or ``"human"``; ``render_exaggeration`` (default 100).

    ## Version History

    * v0: initial version.
"""


class SCOLESlewEnv(BandAccess, gym.Env):
    """Base class; use :class:`OrbitSlewEnv` or :class:`LabSlewEnv`."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    config = "orbit"

    def __init__(
        self,
        maneuver="roll20",
        dynamics="perturbation",
        n_modes=10,
        control_dt=None,
        max_time_s=None,
        reference="bang-bang",
        actuators="both",
        observation="state",
        sensor_noise=None,
        randomize=None,
        reward_weights=None,
        terminate_on_settle=True,
        model_overrides=None,
        curriculum=None,
        observe_target=None,
        challenge=None,
        render_mode=None,
        render_exaggeration=100.0,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not allowed; allowed: {self.metadata['render_modes'] + [None]}")
        check_positive("render_exaggeration", render_exaggeration)
        opts = TaskOptions(
            config=self.config, maneuver=maneuver, dynamics=dynamics, n_modes=n_modes, control_dt=control_dt,
            max_time_s=max_time_s, reference=reference, actuators=actuators, observation=observation,
            sensor_noise=sensor_noise, randomize=randomize, reward_weights=reward_weights,
            terminate_on_settle=terminate_on_settle, model_overrides=model_overrides, curriculum=curriculum,
            observe_target=observe_target, challenge=challenge,
        )
        self.task = SlewTask(opts, n_envs=1)
        self.model = self.task.nominal_model
        self.render_mode = render_mode
        self.render_exaggeration = float(render_exaggeration)
        n_act = len(self.task.act_idx)
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.observation_space = observation_space(self.task)
        self._rngs = None
        self._window = None
        self._needs_reset = True
        #: the step: a :class:`~scole_gym.envs.fast_step.FastStepper` where it applies, else a
        #: :class:`BatchedStepper`; chosen at the first reset, once the structural variants are
        #: built (one set before, a BatchedStepper for example, is kept)
        self.stepper = None

    def __getstate__(self):
        # a display window does not travel (the copy opens its own)
        state = self.__dict__.copy()
        state["_window"] = None
        return state

    @property
    def control_dt(self):
        return self.task.dt

    @property
    def max_time_s(self):
        """The episode's time limit (s)."""
        return self.task.max_time_s

    @property
    def max_episode_steps(self):
        """The steps after which an episode is truncated: ceil(max_time_s / control_dt)."""
        return self.task.max_steps

    @property
    def observation_scale(self):
        """The physical size of one unit of each measured entry of the observation (float64, a
        new array; see "Observation Space"): with ``observation="state"`` the n_x state scales,
        else the 14 sensor readings'; an observation's entry i < len(observation_scale) is
        ``value_i / observation_scale[i]``."""
        return observation_scale(self.task)

    @staticmethod
    def _per_copy(values):  # the band's per-copy values (BandAccess) of a batch of one
        return float(values[0])

    def reset(self, *, seed=None, options=None):
        """Start an episode: ``(observation, info)``.

        ``seed`` seeds the env's generator (the maneuver picked from a distribution, the
        randomized initial state, the structural variant picked, the sensor noise); ``options``
        may hold the band of this episode and the next ones, ``tolerance_deg`` and
        ``initial_fraction`` (:meth:`set_band`; see Band), and nothing else (``ValueError``:
        the env's other options are its constructor's arguments).
        """
        band = split_band_options(options)
        if band:  # (checked before the generator is re-seeded: a bad value changes nothing)
            self.set_band(**band)
        super().reset(seed=seed)
        self._rngs = [self.np_random]
        task = self.task
        task.ensure_variants()
        if self.stepper is None:
            # (with a challenge, the batched path: its hooks are there)
            fast = FastStepper.applies(task) and task.challenge is None
            self.stepper = FastStepper(task) if fast else BatchedStepper(task)
        task.reset(np.array([0]), self._rngs)
        self._needs_reset = False
        obs, info = self.stepper.reset(self._rngs)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        """Apply ``action`` for one control interval: ``(observation, reward, terminated,
        truncated, info)``, as the class docstring describes them ("Action Space" to "Episode
        End").

        ``RuntimeError`` before the first :meth:`reset` and after an episode has ended.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        out = self.stepper.step(action)
        self._needs_reset = out[2] or out[3]
        if self.render_mode == "human":
            self.render()
        return out

    # ---- rendering --------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        from .rendering import show_frame

        self._window = show_frame(frame, self._window)
        return None

    def _frame(self):
        from .rendering import render_frame

        task, model = self.task, self.model
        if self._rngs is None:
            raise RuntimeError("call reset() before render()")
        last = self.stepper.record()
        x = last["x"][0]
        t = float(last["time_s"][0])
        C, zeta, _ = _configuration(task, x, t)
        ex = self.render_exaggeration
        mm = model.full_mass_model
        q = model.mode_shapes @ zeta[: model.n_modes]
        if model.config == "lab":
            q = q + model.static_deflection
        a = mm.positions
        on_mast = (np.abs(a[:, 0]) + np.abs(a[:, 1]) < 1e-12) & (a[:, 2] < 0)
        pts_body = np.vstack([[0.0, 0.0, 0.0], a[on_mast] + ex * (mm.phi[on_mast] @ q)])
        order = np.argsort(-pts_body[:, 2])
        pts_body = pts_body[order]
        tip = np.array([0.0, 0.0, -model.params.mast_length])
        tip_disp = ex * (mm.reflector_phi @ q)
        refl_body = tip + model.params.reflector_offset + tip_disp
        R = C.T
        los = model.los_inertial(C, zeta)
        p = model.params
        half = np.array([max(p.mast_length * 0.47, 0.1), max(p.mast_length * 0.30, 0.05), max(p.mast_length * 0.06, 0.02)])
        return render_frame(
            pts_body @ R.T, R @ refl_body, los, task.target_los, R, half, ex,
            time_s=t, pointing_error_deg=float(last["pointing_error_deg"][0]),
        )

    def close(self):
        if self._window is not None:
            try:
                import matplotlib.pyplot as plt

                plt.close(self._window)
            except Exception:  # noqa: BLE001 - closing a display must never raise
                pass
            self._window = None


class BatchedStepper:
    """The single env's step by the batched path (``task.step`` + ``task.measure`` +
    ``task.observe``), where :class:`~scole_gym.envs.fast_step.FastStepper` does not apply
    (sensors, structural variants); the same interface."""

    def __init__(self, task):
        self.task = task
        self._rngs = None
        self._last = None

    def reset(self, rngs):
        """The reset's ``(obs, info)``, after ``task.reset`` (``rngs``: the env's generators,
        for the sensor noise)."""
        self._rngs = rngs
        m = self._last = self.task.measure(np.zeros((1, 5)), update=False)
        return self.task.observe(m, rngs)[0], info_of_first(m)

    def step(self, action):
        task = self.task
        m = self._last = task.step(as_action(action, (len(task.act_idx),))[None, :])
        obs = task.observe(m, self._rngs)[0]
        # the record's end of the episode (scole_gym.envs.reward.step_end)
        return obs, float(m["reward"][0]), bool(m["terminated"][0]), bool(m["truncated"][0]), info_of_first(m)

    def record(self):
        """The batched record of the last step or reset."""
        return self._last


def _configuration(task, x, t):
    from ..physics.rotation import rotvec_to_dcm

    n_p = task.nominal_model.dynamics.n_p
    C = rotvec_to_dcm(x[:3]) @ task.maneuver.dcm(t)
    zeta = x[3 : 3 + n_p]
    w = x[3 + n_p :].copy()
    w[:3] += task.maneuver.omega(t)
    return C, zeta, w


def _doc(where, eqs, env_id, dt, extra, mmax, fmax, cable):
    return _DOC.format(
        where=where, eqs=eqs, tol=TOLERANCE_DEG, env_id=env_id, dt=dt, extra=extra, mmax=mmax, fmax=fmax,
        cable=cable, weights=DEFAULT_REWARD_WEIGHTS, noise=DEFAULT_SENSOR_NOISE,
    )


class OrbitSlewEnv(SCOLESlewEnv):
    config = "orbit"


class LabSlewEnv(SCOLESlewEnv):
    config = "lab"


OrbitSlewEnv.__doc__ = "SCOLE in a circular orbit: Meirovitch, Quinn and Norris (1984), Eqs. 1-18.\n" + _doc(
    " in orbit (300 km circular orbit, gravity gradient on the rigid body and the elastic coordinates)",
    "1984, Eq. 18", "OrbitSlew-v0", 0.05, 40, "13,558 (10,000 ft lbf)", "3,559 (800 lbf)", "",
)
LabSlewEnv.__doc__ = "The SCOLE laboratory model hung from a cable: Meirovitch, Quinn and Norris (1984), Eqs. 19-33.\n" + _doc(
    " in the laboratory (the representative article hangs upside down from a cable by a ball joint"
    " with friction; uniform gravity)",
    "1984, Eq. 33", "LabSlew-v0", 0.02, 15, "50", "5", ", then the cable's 2 x n_cable_functions coordinates",
)
