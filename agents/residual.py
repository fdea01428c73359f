"""Residual control: a learned correction on top of a stabilizing classical controller.

The rigid attitude of the spacecraft is a double integrator, so a policy that leaves any bias in
its command drifts off the target; a learner that starts from a stabilizing controller and adds a
bounded correction does not have to discover stabilization first.  The applied action is

    applied = clip(base.predict(obs) + scale * clip(a, -1, 1), -1, 1)

where ``a`` is the agent's action and ``base`` a controller with the stable-baselines3 ``predict``
interface (the classical baselines of ``baselines``), built for the environment and reset at each
episode's start; ``scale`` is the residual authority, a fraction of the actuator limits (one
number, or one per actuator of the env).  :class:`ResidualPipeline` is its one definition -- the
base's stepping and reset, one base or one per copy of a batch, and :func:`residual_action` --
which every path uses: :class:`ResidualWrapper` (a single training env), the batched env
(:class:`agents.batched.BatchedVecEnv`), a loaded agent (:meth:`agents.inference.LoadedAgent.predict`)
and the learnability study's policy (``benchmarks/learnability.py``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from baselines import STANDARD
from scole_gym.envs.maneuvers import maneuver_key
from scole_gym.validation import fail
from scole_gym.wrappers import transform_wrapper

__all__ = ["BASES", "DEFAULT_RESIDUAL_SCALE", "PER_COPY_BASES", "PURE_SCALE", "ResidualPipeline", "ResidualWrapper", "ZeroController",
           "base_name", "default_scale", "make_base", "residual_action"]

#: base controller names accepted by :func:`make_base` (``None`` / ``"none"``: no base): the
#: standard baselines (:data:`baselines.STANDARD`) and LQG (``observation="sensors"`` only: it
#: filters the sensor readings)
BASES = STANDARD + ("lqg",)
#: the bases with a state of their own over an episode (LQG's Kalman filter): the batched env
#: keeps one for each copy (:class:`agents.batched.BatchedVecEnv`), reset with that copy
PER_COPY_BASES = ("lqg",)
#: the residual authority over a base controller where none is given: 10 % of the actuator
#: limits (:class:`ResidualWrapper`, :class:`agents.batched.BatchedVecEnv`, a hyperparameter set)
DEFAULT_RESIDUAL_SCALE = 0.1
#: the authority of a pure policy (no base) where none is given: the whole actuator limits
PURE_SCALE = 1.0


def default_scale(base):
    """The residual scale where none is given: :data:`DEFAULT_RESIDUAL_SCALE` over a base
    (``base`` a name or controller), :data:`PURE_SCALE` for none (``None`` or ``"none"``)."""
    return PURE_SCALE if base is None or base == "none" else DEFAULT_RESIDUAL_SCALE


def _rl_zoo3_hint(name, env):
    """How to make the env a base needs when rl-zoo3 built it: its evaluation env comes from
    ``--eval-env-kwargs`` (or else ``--env-kwargs``), never from the file's ``env_kwargs``."""
    spec = getattr(env, "spec", None)
    made = dict(getattr(spec, "kwargs", None) or {})
    from baselines import ENV_OPTIONS  # what each base needs of the env

    example = " ".join(f"{k}:\"{v!r}\"" for k, v in ENV_OPTIONS.get(name, {}).items()) or "KEY:VALUE"
    return (f"The env it wraps was made with env kwargs {made!r}. Under rl-zoo3 this is its evaluation env when the "
            "command lacks --eval-env-kwargs: rl-zoo3 builds the evaluation env from --eval-env-kwargs (or else "
            "--env-kwargs), never from the hyperparameter file's env_kwargs. Fix: add --eval-env-kwargs with all of "
            f"the file's env_kwargs, each as key:value with a Python literal, e.g. --eval-env-kwargs {example} ... "
            "(each shipped file under agents/hyperparams/ prints its full rl-zoo3 command in its header).")


def base_name(name):
    """The base controller ``name`` stands for: None for no base (``None`` or ``"none"``, the name
    of "no base" on the command line and in ``env_wrapper``), else a name of :data:`BASES`
    (``ValueError`` for any other)."""
    if name is None or name == "none":
        return None
    if name not in BASES:
        fail("residual base", name, list(BASES) + [None])
    return name


def make_base(name, env, **kwargs):
    """The classical controller ``name`` built for ``env`` (``baselines.make_baseline``); None
    for ``name`` in (None, "none")."""
    name = base_name(name)
    if name is None:
        return None
    from baselines import make_baseline

    return make_baseline(name, env, **kwargs)


class ZeroController:
    """The zero command: the "base" of a pure policy whose authority is scaled down
    (``applied = scale * a``)."""

    def __init__(self, shape):
        self.shape = tuple(shape)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(self.shape, dtype=np.float32), state

    def reset(self):
        pass


def residual_action(base, action, scale):
    """The applied action of a residual policy, the one rule of every path (the wrapper, the
    batched env, a loaded agent): ``clip(base + scale * clip(a, -1, 1), -1, 1)``; with no base
    (``base=None``) ``clip(scale * clip(a, -1, 1), -1, 1)``, a pure policy of authority ``scale``:
    what :class:`ResidualWrapper` (None) gives with its :class:`ZeroController` (but the sign of
    a zero: 0 + -0 is +0 there).  The outer clip acts only at a scale above 1 (every shipped and
    study scale is at most 1: the same numbers as without it), and never changes a trajectory:
    the env clips its action to [-1, 1] first.  float32, as the action space is; rows of a batch alike."""
    a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
    if base is None:
        if np.all(scale == 1.0):
            return a
        applied = (scale * a).astype(np.float32)
        return np.clip(applied, -1.0, 1.0) if np.any(np.abs(scale) > 1.0) else applied
    return np.clip(np.asarray(base, dtype=np.float32) + scale * a, -1.0, 1.0).astype(np.float32)


def _check_scale(scale, n_act):
    s = np.asarray(scale, dtype=np.float64)
    if s.ndim > 1 or (s.ndim == 1 and s.shape != (n_act,)):
        fail("residual scale", scale, f"a number or {n_act} numbers (one per actuator)")
    if not np.all(np.isfinite(s)) or np.any(s < 0) or np.any(s > 2):
        fail("residual scale", scale, "finite numbers in [0, 2] (fractions of the actuator limits)")
    return np.broadcast_to(s, (n_act,)).astype(np.float32)


class ResidualPipeline:
    """The residual rule, one definition for every path (see the module docstring): the base
    controller's stepping and reset, and the applied action :func:`residual_action`.

    Args:
        base: None (a pure policy: ``applied = clip(scale * clip(a, -1, 1), -1, 1)``) or a controller with the
            SB3 ``predict`` (and optionally ``reset()``) on the plain env's observation: one
            observation, or a batch where the controller takes one (the baselines do).
        scale: the authority, a number or ``n_act`` numbers in [0, 2] (ValueError otherwise).
        n_act: the number of actuators of the action.
        copies: for a batch whose base has a state over the episode (:data:`PER_COPY_BASES`,
            LQG's filter): the number of copies, each with its own shallow copy of ``base`` (the
            design shared, the state its own), reset now; None: one base for the batch.

    ``base`` may be replaced (a maneuver distribution's base planned for each episode's maneuver).
    Use :meth:`apply` at each step and :meth:`reset` at each episode's start.
    """

    def __init__(self, base, scale, n_act, copies=None):
        #: the base controller (None: none)
        self.base = base
        #: the authority per actuator (float32, ``n_act``)
        self.scale = _check_scale(scale, n_act)
        #: each copy's base (``copies`` given), else None
        self.bases = None
        if copies is not None:
            import copy

            self.bases = [copy.copy(base) for _ in range(int(copies))]
            for b in self.bases:
                b.reset()

    def reset(self, idx=None):
        """An episode starts: reset the base of the copies ``idx`` (per-copy bases; None: every
        one), else the one base's ``reset()`` (the memoryless bases' is a no-op)."""
        if self.bases is not None:
            for i in (range(len(self.bases)) if idx is None else np.atleast_1d(idx)):
                self.bases[int(i)].reset()
        elif self.base is not None and callable(getattr(self.base, "reset", None)):
            self.base.reset()

    def base_action(self, obs):
        """The base's action (float32, in [-1, 1]) for the plain observation ``obs`` (a batch's
        rows, one per copy, with per-copy bases); None without a base."""
        if self.bases is not None:
            return np.stack([b.predict(obs[i], deterministic=True)[0] for i, b in enumerate(self.bases)]).astype(np.float32)
        if self.base is None:
            return None
        return np.asarray(self.base.predict(obs, deterministic=True)[0], dtype=np.float32)

    def apply(self, obs, action):
        """``(base, applied)``: the base's action for ``obs`` (None without a base) and the
        applied action :func:`residual_action` of it and the policy's ``action``."""
        base = self.base_action(obs)
        return base, residual_action(base, action, self.scale)


class ResidualWrapper(gym.Wrapper):
    """Residual action wrapper: the applied action is ``clip(base.predict(obs) + scale * a, -1, 1)``.

    Args:
        env: a single SCOLE slew env (or any env with a ``Box(-1, 1)`` action space), observing
            its own linear units: one under an observation transform's wrapper
            (:class:`scole_gym.wrappers.TransformedObservation`) is refused, the transform goes
            outside the residual (``agents.factory.make_env(..., residual=...)`` builds that).
        base_controller: an object with the SB3 ``predict`` (and optionally ``reset()``), acting
            on the *unnormalized* observation of ``env``; or a base name (:data:`BASES`), built
            with :func:`make_base`; or None: the zero command (a pure policy of authority ``scale``).
        scale: the residual authority, a fraction of the actuator limits (scalar or per actuator).
        base_kwargs: keyword arguments of :func:`make_base` when ``base_controller`` is a name.

    This is the ``env_wrapper`` of the shipped hyperparameter files (rl-zoo3 builds it too).  The
    action space is ``Box(-1, 1)`` of the env's shape; the observation is the env's own.
    ``base.reset()`` is called on every ``reset``; the last applied action is in ``last_applied``
    and, on every step, in ``info["residual"]`` = {"base": ..., "applied": ...}.
    """

    def __init__(self, env, base_controller, scale=DEFAULT_RESIDUAL_SCALE, base_kwargs=None):
        transformed = transform_wrapper(env)
        if transformed is not None:  # the base would read the transform's numbers as linear units
            raise ValueError(f"ResidualWrapper over {type(transformed).__name__}: the residual's base reads the env's own "
                             "observation (linear units), and under an observation transform it would read the "
                             "transformed one; build it with make_env(..., residual=...) (agents.factory), or wrap the "
                             "residual inside the transform: "
                             f"{type(transformed).__name__}(ResidualWrapper(gym.make(...), ...)) (an env_wrapper list "
                             "names the transform's wrapper last)")
        super().__init__(env)
        if isinstance(base_controller, str):
            base_controller = base_name(base_controller)
        #: a named base is built again for each maneuver of a maneuver distribution (at its resets)
        self._base_name = base_controller if isinstance(base_controller, str) else None
        self._base_kwargs = dict(base_kwargs or {})
        self._bases = {}
        if isinstance(base_controller, str):
            name = base_controller
            try:
                base_controller = make_base(name, env, **dict(base_kwargs or {}))
            except ValueError as err:  # the env lacks an option the base needs
                raise ValueError(f"ResidualWrapper(base_controller={name!r}): {err}. {_rl_zoo3_hint(name, env)}") from err
            task = getattr(env.unwrapped, "task", None)
            if task is not None:
                self._bases[task.maneuver_key(0)] = base_controller
        elif base_controller is None:
            base_controller = ZeroController(env.action_space.shape)
        if not hasattr(base_controller, "predict"):
            raise ValueError(f"base_controller must have predict(obs, ...); got {base_controller!r}")
        space = env.action_space
        if not isinstance(space, spaces.Box) or not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
            raise ValueError(f"ResidualWrapper needs a Box(-1, 1) action space, got {space!r}")
        #: the residual rule (:class:`ResidualPipeline`): the base and the authority
        self.pipeline = ResidualPipeline(base_controller, scale, space.shape[0])
        self.action_space = spaces.Box(-1.0, 1.0, space.shape, np.float32)
        self._obs = None
        self.last_applied = None

    @property
    def base(self):
        """The base controller (the episode's maneuver's, on a distribution)."""
        return self.pipeline.base

    @property
    def scale(self):
        """The residual authority per actuator (float32)."""
        return self.pipeline.scale

    def base_action(self, obs):
        """The base controller's action (in [-1, 1]) for an unnormalized observation."""
        return self.pipeline.base_action(obs)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        task = getattr(self.env.unwrapped, "task", None)
        if self._base_name is not None and getattr(task, "is_distribution", False):
            # a maneuver distribution: the named base planned for this episode's maneuver (once each;
            # a continuous one's, for each episode, none kept)
            m = maneuver_key(info["maneuver"], task.continuous)  # (task.maneuver_key(0), as __init__ keys its base)
            if m not in self._bases:
                if task.continuous:
                    self._bases.clear()
                self._bases[m] = make_base(self._base_name, self.env, **self._base_kwargs)
            self.pipeline.base = self._bases[m]
        self.pipeline.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float32)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite with shape {self.action_space.shape}, got {np.asarray(action).tolist()!r}")
        base, applied = self.pipeline.apply(self._obs, a)
        self.last_applied = applied
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._obs = obs
        info = dict(info)
        info["residual"] = {"base": base, "applied": applied}
        return obs, reward, terminated, truncated, info
