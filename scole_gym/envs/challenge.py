"""Real-world challenges (the ``challenge`` option): what a flight controller meets, on top of
the ideal problem (issue 30, part 1).

``challenge=None`` (the default) makes no :class:`Challenge` at all: the task's hooks are
``if task.challenge is not None`` and the envs step as they did, bit for bit.  Otherwise the
option is a tier name (:data:`~scole_gym.envs.challenge_spec.TIERS`) or a dict of single
challenges (:data:`~scole_gym.envs.challenge_spec.CHALLENGE_KEYS`), validated by
:func:`check_challenge`, and the task holds a :class:`Challenge` of its batch of copies (arrays
with a leading copy axis: the single env is a batch of one, the vector and the batched envs
share the code).

The single challenges, in the order a step applies them:

* the action side, on the scaled command (the feedback with ``reference="bang-bang"``, the whole
  command with ``"none"``), before the task's saturation of the total, which stays as it is:

  - ``action_delay`` (control steps, an integer >= 0): the command applied over step k is the
    action given at step k - d (zero before the episode's first d steps);
  - ``dead_band`` (a fraction of the limit in (0, 1)): a command component smaller than
    ``dead_band * u_max`` gives none (a thruster's minimum impulse); larger ones pass unchanged;
  - ``quantization`` (a fraction of the limit in (0, 1]): the command is rounded to a multiple of
    ``quantization * u_max`` (a DAC's or a thruster valve's resolution);
  - ``lag_hz`` (the bandwidth f, Hz, > 0): a first-order lag ``u' = 2 pi f (c - u)``, exact for
    a command held over the step: ``u_k = u_{k-1} + (1 - exp(-2 pi f dt)) (c_k - u_{k-1})``,
    from rest at the reset; the output over step k is u_k;
  - ``rate_limit`` (a fraction of the limit per second, > 0; a number for both, or a dict
    ``{"torque": r, "force": r}``, either left out: no limit on it): the command changes by at
    most ``r * u_max * dt`` from one step to the next (from zero at the reset): it holds at
    every step, on the command before the saturation;

* ``disturbance`` (``{"torque": a, "noise": s}``, fractions of the shuttle's torque limit): a
  torque on the shuttle, added to what the actuators apply (not saturated, not part of
  ``info["command"]``, not in the effort): a constant per episode of magnitude ``a * M_max``
  about an axis uniform on the sphere, plus white noise of ``s * M_max`` (1 sigma per axis) drawn
  each control step and held over it.  The accelerometers feel it.  Levels: see
  :data:`~scole_gym.envs.challenge_spec.DISTURBANCE_LEVELS`;

* the sensing, on the 14 sensor readings (``observation="sensors"`` only), after their white
  noise (``sensor_noise``):

  - ``bias`` (a dict with ``gyro`` (rad/s), ``accel`` (m/s^2), ``los`` (rad), 1 sigma): a bias
    per reading, drawn once per episode at its reset (Gaussian), constant within the episode;
  - ``los_quantization`` (rad, > 0): the LOS sensor's two readings rounded to its multiples;
  - ``dropped`` and ``stuck`` (each ``{"probability": p, "steps": n}``): at every observation
    each of the five sensors (shuttle gyro, reflector gyro, root accelerometer, reflector
    accelerometer, LOS sensor) not already in a fault starts one with probability p (a drop
    first, then a stick), which lasts n observations (the first included): a dropped sensor reads
    zero (its nominal value: the readings are deviations from it), a stuck one repeats the
    reading it gave at the observation before the fault began (the first observation of an
    episode cannot stick);

* ``observation_delay`` (control steps, an integer >= 0): the observation's measured entries (the
  state or the sensor readings; not the time and target entries, which the controller knows) at
  step k are those of step max(k - d, 0).

The structural-load cost, ``loads`` (True, or a dict of limits ``{"bending_nm", "torsion_nm",
"accel_ms2"}``, each left out: :data:`~scole_gym.envs.structural_loads.LOAD_LIMITS`): at every
step (and reset) the record, and ``info``, get ``cost``, the number of limits exceeded (0 to 3;
the Safety-Gymnasium convention of a cost beside the reward, which stays as it is), and
``structural_loads``, the mast-root bending moment and torsion (N m) and the reflector's
acceleration (m/s^2) (:meth:`Challenge.loads
<scole_gym.envs.structural_loads.StructuralLoads.loads>`);
:func:`scole_gym.evaluation.evaluate` totals it per episode (``total_cost``).

The structure, ``structure``: a dict of ``randomize``'s structural keys, ``stiffness``,
``mass``, ``damping`` (relative spreads in [0, 1), default 0), ``n_variants`` (1 to 64, default
4) and ``variant_seed`` (default 0), and the drift's, ``drift`` (in (-1, 1), default 0),
``drift_steps`` (1 to :data:`~scole_gym.envs.challenge_spec.MAX_DRIFT_STEPS`, default 8) and ``drift_sign`` (``"fixed"``, the
default, or ``"random"``):

* the per-episode part is ``randomize``'s (:mod:`scole_gym.envs.randomizer`), bit for bit: the
  ``n_variants`` structures built once from ``variant_seed``'s generator, their modes aligned
  to the nominal's, and each reset's one draw (:func:`~scole_gym.envs.randomizer.pick_variant`)
  of the nominal or one of them.  ``randomize`` may not give structural keys beside it (a
  ValueError naming both); its ``initial`` goes with it;
* the drift: the mast's stiffnesses ``EI_x``, ``EI_y`` and ``GJ`` (not its mass, nor the
  damping ratio) change within the episode by the factor ``1 + drift * t / T`` (``T`` the
  record's length, ``max_steps * dt``) on the structure drawn, the same every episode; with
  ``drift_sign="random"`` by ``1 +- drift * t / T``, the sign drawn at each reset (one draw,
  after the structure's; a chain for each sign).  Both dynamics fly it as a chain: each
  structure is ``drift_steps`` structures (at most one per step), one per segment of the record
  (of equal lengths, to a step), each at the factor of its segment's midpoint; a copy flies
  segment j's structure from the segment's first step on, its state carried over as it is
  (``task.variant``: each copy's structure, ``task.drift_factors`` and ``task.drift_signs``).
  The mast is axially rigid, so scaling its three stiffnesses by one factor scales its
  stiffness matrix: a chain's modes are its base's (to the eigensolver's accuracy) and its
  frequencies the base's times the factor's square root, so a modal coordinate means the same
  motion on every structure of the chain and the deflection and its rate are continuous at a
  switch (in the laboratory the coordinates are about each structure's own sag under its
  weight: the sag follows the stiffness at each switch, quasi-statically, and with it the LOS
  at rest, by a fraction of the sag's).  What is approximated: the stiffness is a staircase,
  not a ramp; each switch is a sudden change by about ``drift / drift_steps``, which changes a
  mode's amplitude by up to half that fraction (its phase by up to a quarter), depending on its
  phase at the switch.  Once a segment is short against the modes' periods the staircase
  converges to the ramp (about as the square of the segment's length: the midpoint rule); with
  the default 8 segments over a record much longer than the modes' periods it is a stiffness
  that changes in 8 small steps.  A drift of 0 builds no chain: the flight is the drift-free
  one, bit for bit.  On the perturbation dynamics each structure of a chain holds the maps of
  its segment alone (a ``window`` of :class:`~scole_gym.physics.perturbation.PerturbationModel`:
  the record's maps of those steps), so a chain costs about one structure's maps, plus a model
  (an eigensolve) per segment; a maneuver library's chains hold the whole record's maps for
  every structure (its disk cache's).

Every draw comes from the copy's own episode generator (the env's ``np_random``; the vector env's
per-copy generators), a fixed number of draws per copy whatever its state: the bias and the
disturbance's constant at each reset, and the disturbance's noise and the sensors' fault draws in
blocks of a record's steps (or observations), drawn at the reset and again whenever a block runs
out; so the same seed gives the same draws in the single, the vector and the batched envs, and a
step draws nothing one copy at a time.  With ``observation="state"`` a tier's sensing entries
do not apply (the state observation is an ideal estimator's); a dict that asks for them raises
ValueError.

The option's keys, tiers and validation are :mod:`scole_gym.envs.challenge_spec`'s, the
structural loads' computation :mod:`scole_gym.envs.structural_loads`'s; both are imported from
here too.
"""

from __future__ import annotations

import math

import numpy as np

# the option's validation and the structural loads' functions, imported from here too
from .challenge_spec import (
    CHALLENGE_KEYS,
    DISTURBANCE_LEVELS,
    DRIFT_SIGNS,
    MAX_DELAY_STEPS,
    MAX_DRIFT_STEPS,
    SENSING_KEYS,
    STRUCTURE_DEFAULTS,
    STRUCTURE_KEYS,
    TIERS,
    check_challenge,
)
from .structural_loads import _LOAD_KEYS, LOAD_LIMITS, StructuralLoads, nominal_acceleration, root_load_rows, root_rows

#: the sensor groups (columns of the 14 readings) that fail together: gyros (shuttle, reflector),
#: accelerometers (root, reflector), the LOS sensor
SENSOR_GROUPS = ((0, 3), (3, 6), (6, 9), (9, 12), (12, 14))
_GROUP_OF_COLUMN = np.repeat(np.arange(len(SENSOR_GROUPS)), [b - a for a, b in SENSOR_GROUPS])


class Challenge(StructuralLoads):
    """The challenges of a batch of ``n_envs`` copies: their state (delay lines, the actuators'
    state, the episode's bias and disturbance, the sensors' faults) and the task's hooks,
    :meth:`reset`, :meth:`act`, :meth:`disturb`, :meth:`applied`, :meth:`sense` and
    :meth:`delay`.  ``spec``: a validated option (:func:`check_challenge`)."""

    def __init__(self, spec, n_envs, dt, u_max, n_measured, block=1):
        self.spec = spec
        n = self.n_envs = int(n_envs)
        #: the draws of a copy's episode made at once, at its reset (and again whenever they run
        #: out): a record's steps (the disturbance noise) or observations (the sensors' faults)
        self.block = max(1, int(block))
        u_max = np.asarray(u_max, dtype=float)
        self._rngs = [None] * n  # each copy's episode generator, taken at its reset
        d = spec.get("action_delay", 0)
        self._abuf = np.zeros((n, d, 5)) if d else None
        self._dead = spec["dead_band"] * u_max if "dead_band" in spec else None
        self._quant = spec["quantization"] * u_max if "quantization" in spec else None
        self._lag = -math.expm1(-2.0 * math.pi * spec["lag_hz"] * dt) if "lag_hz" in spec else None
        self._lag_state = np.zeros((n, 5))
        rl = spec.get("rate_limit")
        if rl is not None:
            r = np.full(5, np.inf)
            if "torque" in rl:
                r[:3] = rl["torque"] * u_max[:3] * dt
            if "force" in rl:
                r[3:] = rl["force"] * u_max[3:] * dt
            self._rate = r
        else:
            self._rate = None
        self._rate_prev = np.zeros((n, 5))
        dist = spec.get("disturbance")
        self._dist = None if dist is None else (dist["torque"] * u_max[:3], dist["noise"] * u_max[:3])
        self._dist_const = np.zeros((n, 3))
        noisy = self._dist is not None and bool(self._dist[1].any())
        self._noise = np.zeros((self.block, n, 3)) if noisy else None  # each copy's block of noise draws (a column)
        self._noise_at = np.zeros(n, dtype=np.int64)  # the next one's index in it
        #: the disturbance of each copy's last step (n_envs, 5: the shuttle's three moments, then zeros)
        self.disturbance = np.zeros((n, 5))
        b = spec.get("bias")
        self._bias_std = None if b is None else np.repeat([b["gyro"], b["accel"], b["los"]], [6, 6, 2])
        #: each copy's sensor bias of its episode (n_envs, 14)
        self.bias = np.zeros((n, 14))
        self._losq = spec.get("los_quantization")
        self._faults = spec.get("dropped"), spec.get("stuck")
        self._fault_left = np.zeros((n, len(SENSOR_GROUPS)), dtype=np.int64)
        self._fault_kind = np.zeros((n, len(SENSOR_GROUPS)), dtype=np.int64)  # 1 dropped, 2 stuck
        self._last_y = np.zeros((n, 14))
        groups = len(SENSOR_GROUPS)
        # each copy's block of fault draws, one row an observation: whether a drop, and a stick,
        # would start in each sensor group (its uniforms against the probabilities)
        self._fault_draws = np.zeros((n, self.block, 2, groups), dtype=bool) if any(self._faults) else None
        self._fault_at = np.zeros(n, dtype=np.int64)
        od = spec.get("observation_delay", 0)
        self._obuf = np.zeros((n, od + 1, n_measured), dtype=np.float32) if od else None
        self._fresh = np.ones(n, dtype=bool)  # the copy's next observation is its reset's
        lim = spec.get("loads")
        #: whether the step's record has the structural-load cost (``"loads"``)
        self.has_loads = lim is not None
        self._limits = None if lim is None else np.array([lim[k] for k in _LOAD_KEYS])
        self._load_rows = None
        self._acc_key = self._acc_tables = None  # the reflector acceleration's tables, and what they are of

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_acc_key"] = state["_acc_tables"] = None  # (tables of the task's models: rebuilt from them)
        return state

    # ---- the hooks ------------------------------------------------------------------------
    def reset(self, i, rng, clear=True):
        """Start copy ``i``'s episode, drawing its bias and disturbance from ``rng`` (its episode
        generator, kept for the episode's later draws); ``clear=False``: its actuators' state and
        faults are left for :meth:`clear` (of the copies reset together, at once)."""
        self._rngs[i] = rng
        if clear:
            self.clear(i)
        if self._dist is not None:  # a magnitude about an axis uniform on the sphere
            v = rng.standard_normal(3)
            v /= max(np.linalg.norm(v), 1e-300)
            self._dist_const[i] = v * self._dist[0]
        if self._bias_std is not None:
            self.bias[i] = rng.standard_normal(14) * self._bias_std
        if self._noise is not None:
            self._draw_noise(i)
        if self._fault_draws is not None:
            self._draw_faults(i)

    def clear(self, idx):
        """Clear the state of the copies ``idx`` (an index or an index array) for their new
        episodes (:meth:`reset`'s): the delay line, the actuators' state, the disturbance of the
        last step and the sensors' faults; their next observation is their reset's."""
        if self._abuf is not None:
            self._abuf[idx] = 0.0
        self._lag_state[idx] = 0.0
        self._rate_prev[idx] = 0.0
        self.disturbance[idx] = 0.0
        self._fault_left[idx] = 0
        self._fault_kind[idx] = 0
        self._fresh[idx] = True

    def _draw_noise(self, i):
        """Copy ``i``'s next block of disturbance noise (standard normal, per axis), from its generator."""
        self._noise[:, i] = self._rngs[i].standard_normal((self.block, 3))
        self._noise_at[i] = 0

    def _draw_faults(self, i):
        """Copy ``i``'s next block of fault draws, from its generator: a uniform per sensor group
        and kind at every observation, against the kind's probability."""
        groups = len(SENSOR_GROUPS)
        u = self._rngs[i].random((self.block, 2, groups))
        drop, stick = self._faults
        self._fault_draws[i, :, 0] = u[:, 0] < (drop["probability"] if drop is not None else -1.0)
        self._fault_draws[i, :, 1] = u[:, 1] < (stick["probability"] if stick is not None else -1.0)
        self._fault_at[i] = 0

    def act(self, u):
        """The scaled commands ``u`` (n_envs, 5) as the actuators give them, before the
        saturation: delayed, dead band, quantized, lagged, rate limited (a new array)."""
        if self._abuf is not None:
            buf = self._abuf
            out = buf[:, 0].copy()
            buf[:, :-1] = buf[:, 1:]
            buf[:, -1] = u
            u = out
        else:
            u = u.copy()
        if self._dead is not None:
            np.copyto(u, 0.0, where=np.abs(u) < self._dead)
        if self._quant is not None:
            np.divide(u, self._quant, out=u)
            np.rint(u, out=u)
            u *= self._quant
        if self._lag is not None:
            s = self._lag_state
            u -= s
            u *= self._lag
            s += u
            u = s.copy()
        if self._rate is not None:
            prev = self._rate_prev
            u -= prev
            r = self._rate
            np.minimum(u, r, out=u)  # (np.clip's bounds, without its wrapper's checks)
            np.maximum(u, self._neg_rate(), out=u)
            prev += u
            u = prev.copy()
        return u

    def _neg_rate(self):
        """``-rate`` of the rate limit, made once."""
        r = self.__dict__.get("_rate_lo")
        if r is None:
            r = self._rate_lo = -self._rate
        return r

    def disturb(self, du, skip=None):
        """The input the structure feels over the step: the saturated command ``du`` plus each
        copy's disturbance torque (the noise drawn from its generator, but for the copies
        ``skip``, which the step resets instead)."""
        if self._dist is None:
            return du
        if self._noise is None:
            self.disturbance[:, :3] = self._dist_const
        else:
            at = self._noise_at
            a0 = at[0]
            if (at == a0).all():  # (every copy at one draw of its block: one row of them)
                noise = self._noise[a0]
            else:  # each copy's own draw (a take of the flattened blocks: a third of fancy indexing's time)
                n = self.n_envs
                noise = np.take(self._noise.reshape(-1, 3), at * n + self._copy_index(), axis=0)
            at += 1
            if skip is not None and len(skip):  # (no draw used; their rows zero)
                if noise.base is not None:
                    noise = noise.copy()
                noise[skip] = 0.0
                at[skip] -= 1
            for i in np.flatnonzero(at >= self.block).tolist():  # (a block used up: the next one)
                self._draw_noise(i)
            self.disturbance[:, :3] = self._dist_const + noise * self._dist[1]
        return du + self.disturbance

    def _copy_index(self):
        """``arange(n_envs)``, made once."""
        r = self.__dict__.get("_arange")
        if r is None or len(r) != self.n_envs:
            r = self._arange = np.arange(self.n_envs)
        return r

    def applied(self, du):
        """The last step's input of every copy from its feedback ``du`` (the accelerometers')."""
        return du if self._dist is None else du + self.disturbance

    def sense(self, y, rows=None):
        """The sensor readings ``y`` (n, 14; of every copy, or of the copies ``rows``) with the
        episode's bias, the LOS quantization and the sensors' faults (a new array)."""
        idx = np.arange(self.n_envs) if rows is None else np.asarray(rows)
        y = y + self.bias[idx]
        if self._losq is not None:
            q = self._losq
            y[:, 12:14] = np.rint(y[:, 12:14] / q) * q
        drop, stick = self._faults
        if drop is not None or stick is not None:  # (one row of draws per copy, whatever its state)
            at = self._fault_at[idx]
            draws = self._fault_draws[idx, at]
            self._fault_at[idx] = at + 1
            for i in idx[at + 1 >= self.block].tolist():  # (a block used up: the next one)
                self._draw_faults(i)
            left, kind = self._fault_left[idx], self._fault_kind[idx]
            free = left == 0
            if drop is not None:
                start = free & draws[:, 0]
                left[start], kind[start] = drop["steps"], 1
                free &= ~start
            if stick is not None:  # (not at an episode's first observation: no reading before it)
                start = free & draws[:, 1] & ~self._fresh[idx, None]
                left[start], kind[start] = stick["steps"], 2
            active = left > 0
            if active.any():
                on, k = active[:, _GROUP_OF_COLUMN], kind[:, _GROUP_OF_COLUMN]
                y[on & (k == 1)] = 0.0
                stuck = on & (k == 2)
                y[stuck] = self._last_y[idx][stuck]
            self._fault_left[idx] = np.maximum(left - 1, 0)
            self._fault_kind[idx] = kind
            self._last_y[idx] = y
        return y

    def delay(self, obs, rows=None, n_measured=None):
        """The observations ``obs`` (n, d; changed in place and returned) with their measured
        entries (the first ``n_measured``) delayed; every call is an observation of its copies
        (the last hook of one)."""
        idx = np.arange(self.n_envs) if rows is None else np.asarray(rows)
        buf = self._obuf
        if buf is not None:
            d = buf.shape[2]
            fresh = self._fresh[idx]
            if fresh.any():
                buf[idx[fresh]] = obs[fresh, None, :d]
            b = buf[idx]
            b[:, :-1] = b[:, 1:]
            b[:, -1] = obs[:, :d]
            buf[idx] = b
            obs[:, :d] = b[:, 0]
        self._fresh[idx] = False
        return obs
