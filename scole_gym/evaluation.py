"""Evaluation of controllers on the SCOLE slew environments, on fixed-length records.

The settling time (``docs/scole.md`` section 4) is *the first time after which the pointing error
stays at or below 0.02 degrees for the rest of the record*, measured on a fixed-length record:
:func:`evaluate` always builds the environment with ``terminate_on_settle=False`` and runs every
episode to ``max_time_s`` (or to a divergence, which makes the settling time infinite).

    from scole_gym.evaluation import evaluate
    from baselines import LQR
    res = evaluate(LQR.from_env, "orbit", episodes=3, env_kwargs={"maneuver": "roll20"})
    res.summary["settling_time_s"], res.episodes[0]["trace"]["pointing_error_deg"]

The lower bounds results are compared with live in :mod:`scole_gym.bounds`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .controller_options import controller_env_kwargs, record_env_kwargs, required_env_options
from .envs import resolve_env_id
from .envs.maneuvers import maneuver_key, pair_of_info
from .envs.task import TOLERANCE_DEG
from .validation import check_int

__all__ = ["DEFAULT_ENV", "EvaluationResult", "build_controller", "evaluate", "settling_time"]

#: the environment where none is given: the orbiting spacecraft (:func:`evaluate`,
#: ``evaluate.py --env``, ``train.py --env``)
DEFAULT_ENV = "scole_gym/OrbitSlew-v0"

#: per-episode scalar metrics that :attr:`EvaluationResult.summary` averages
METRICS = (
    "settling_time_s",
    "env_settle_time_s",
    "peak_pointing_error_deg",
    "peak_pointing_error_after_slew_deg",
    "final_pointing_error_deg",
    "residual_elastic_energy_j",
    "control_effort",
    "peak_command_fraction",
    "return",
    "diverged",
    "record_length_s",
)


#: the keys of :attr:`EvaluationResult.summary` that are metrics (means of METRICS but the
#: bookkeeping ones, and the aggregates :func:`_summarize` adds): what a sweep may rank by
SUMMARY_METRICS = (
    ("settling_time_s", "settling_time_s_median", "settled_fraction")
    + tuple(m for m in METRICS[1:] if m not in ("diverged", "record_length_s"))
    + ("diverged_fraction",)
)


def settling_time(times, pointing_error_deg, tol=TOLERANCE_DEG):
    """The settling time of a sampled record (``docs/scole.md`` section 4).

    The time of the first sample of the final run of samples whose pointing error is ``<= tol``
    (``times[j + 1]``, ``j`` the last sample above ``tol``; nothing is interpolated): ``math.inf``
    if the last sample is above ``tol``, ``times[0]`` if none is, the *last* entry for an error
    that enters the band, leaves it and comes back.  A NaN error counts as out of tolerance.  The
    resolution is one sample interval (the control interval for :func:`evaluate`'s records).

    Args:
        times: 1-D increasing sample times (s).
        pointing_error_deg: the error at those times (degrees), same length.
        tol: the tolerance (degrees), default 0.02.
    """
    t = np.asarray(times, dtype=float)
    e = np.asarray(pointing_error_deg, dtype=float)
    if t.ndim != 1 or e.shape != t.shape:
        raise ValueError(f"times and pointing_error_deg must be 1-D of the same length, got shapes {t.shape} and {e.shape}")
    if t.size == 0:
        raise ValueError("settling_time needs at least one sample")
    if np.any(np.diff(t) <= 0):
        raise ValueError("times must be strictly increasing")
    outside = ~(e <= tol)  # NaN -> outside
    if outside[-1]:
        return math.inf
    idx = np.flatnonzero(outside)
    return float(t[0] if idx.size == 0 else t[idx[-1] + 1])


@dataclass
class EvaluationResult:
    """What :func:`evaluate` returns.

    Attributes:
        episodes: one dict per episode with the metrics of :data:`METRICS`, plus ``seed``,
            ``maneuver`` (the episode's ``((x, y, z), angle_deg)``, a unit axis: the pair
            :func:`~scole_gym.envs.maneuvers.pair_of_info` makes of ``info["maneuver"]``;
            hashable, and a ``maneuver`` option that flies it again), ``settled`` (finite
            settling time), ``env_settled`` (the env's own flag came on), ``n_steps`` and ``trace``:
            ``time_s`` (T+1,), ``pointing_error_deg`` (T+1,), ``elastic_energy_j`` (T+1,) from
            the reset sample on, and ``command`` (T, 5), the total command held over
            ``[time_s[i], time_s[i+1])`` in physical units ([Mx, My, Mz] N m, [Fx, Fy] N).
        summary: the mean over episodes of every metric in :data:`METRICS` (an infinite
            settling time makes its mean infinite), ``settled_fraction``, ``diverged_fraction``,
            ``settling_time_s_median``, ``episodes`` (count).
        env_id, env_kwargs: what the environment was made with (``terminate_on_settle=False``
            included).
    """

    episodes: list
    summary: dict
    env_id: str = ""
    env_kwargs: dict = field(default_factory=dict)

    def __repr__(self):
        s = self.summary
        return (
            f"EvaluationResult(env_id={self.env_id!r}, episodes={len(self.episodes)}, "
            f"settling_time_s={s.get('settling_time_s')!r}, settled_fraction={s.get('settled_fraction')!r})"
        )


def build_controller(controller, env):
    """The controller that :func:`evaluate` runs on ``env``, from what it was given.

    An object with ``for_env(env)`` (an agent of ``agents.load``) gives ``controller.for_env(env)``
    (a residual agent's base controller built for this env); one with ``predict`` is used as is;
    a class is built by its ``from_env(env)`` (or called with ``env``); another callable is
    called with ``env``.  Anything else raises ``TypeError``.
    """
    if isinstance(controller, type):
        return controller.from_env(env) if hasattr(controller, "from_env") else controller(env)
    if hasattr(controller, "for_env"):
        return controller.for_env(env)
    if hasattr(controller, "predict"):
        return controller
    if callable(controller):
        return controller(env)
    raise TypeError(f"controller must have predict(observation, state, episode_start, deterministic) or be a callable "
                    f"env -> controller, got {type(controller).__name__}")


def _label(controller):
    """A name for ``controller`` in messages: its ``path`` or ``name`` (a factory's class's, for
    a bound classmethod such as ``TimeOptimal.from_env``), else its type's name."""
    owner = getattr(controller, "__self__", None)
    for obj in (controller, owner) if isinstance(owner, type) else (controller,):
        for attr in ("path", "name"):
            val = getattr(obj, attr, None)
            if isinstance(val, str):
                return val
    return type(controller).__name__


def _progress(iterable, enabled, total):
    if not enabled:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:  # optional dependency: no bar
        return iterable
    return tqdm(iterable, total=total, desc="evaluate", unit="episode")


def _episode_controller(env, task, info, per_maneuver):
    """The controller of a maneuver library's episode (its maneuver in ``info``): ``per_maneuver``'s
    ``(builder, cache)``, built after the reset for the episode's maneuver (once each)."""
    builder, cache = per_maneuver
    m = maneuver_key(info["maneuver"], task.continuous)
    if m not in cache:
        if task.continuous:  # a fresh maneuver each episode: keep none of the earlier ones' controllers
            cache.clear()
        cache[m] = build_controller(builder, env)  # the env's problem is the episode's now
    return cache[m]


def _fly(env, controller, obs, info):
    """Fly the episode from the reset's ``(obs, info)`` until it ends or diverges: the records
    ``(times, pe, energy, commands)`` (lists, the reset's entry first but for the commands), the
    return, the cost's total (None without a cost), whether it diverged, the env's settling time
    and the last ``info``."""
    times = [float(info["time_s"])]
    pe = [float(info["pointing_error_deg"])]
    energy = [float(info["elastic_energy_j"])]
    commands = []
    total_reward = 0.0
    total_cost = 0.0 if "cost" in info else None  # (the challenge "loads": the cost's total, of the steps)
    state = None
    first = True
    diverged = False
    env_settle_time = math.inf
    while True:
        action, state = controller.predict(obs, state=state, episode_start=np.array([first]), deterministic=True)
        first = False
        obs, reward, terminated, truncated, info = env.step(action)
        total_reward += float(reward)
        if total_cost is not None:
            total_cost += float(info["cost"])
        times.append(float(info["time_s"]))
        pe.append(float(info["pointing_error_deg"]))
        energy.append(float(info["elastic_energy_j"]))
        commands.append(np.asarray(info["command"], dtype=float).copy())
        if info["settled"] and not math.isfinite(env_settle_time):
            env_settle_time = float(info["time_s"])
        if info["diverged"]:
            diverged = True
            break
        if terminated or truncated:
            break
    return times, pe, energy, commands, total_reward, total_cost, diverged, env_settle_time, info


def _run_episode(env, controller, seed, u_max, per_maneuver=None):
    """One fixed-length episode; ``per_maneuver`` (a maneuver library's env): ``(builder,
    cache)``, the controller built after the reset for the episode's maneuver (once each)."""
    obs, info = env.reset(seed=seed)
    task = env.unwrapped.task
    if per_maneuver is not None:
        controller = _episode_controller(env, task, info, per_maneuver)
    duration = float(task.maneuver.duration)
    if hasattr(controller, "reset") and callable(controller.reset):
        controller.reset()
    times, pe, energy, commands, total_reward, total_cost, diverged, env_settle_time, info = _fly(env, controller, obs, info)
    t = np.array(times)
    e = np.array(pe)
    en = np.array(energy)
    cmd = np.array(commands).reshape(-1, 5)
    dt = np.diff(t)
    frac = np.abs(cmd) / u_max
    after = e[t >= duration - 1e-9]
    extra = {} if total_cost is None else {"total_cost": total_cost}
    return {
        "seed": seed,
        "maneuver": pair_of_info(info["maneuver"]),
        "settling_time_s": math.inf if diverged else settling_time(t, e),
        "env_settle_time_s": math.inf if diverged else env_settle_time,
        "peak_pointing_error_deg": float(np.max(e)),
        "peak_pointing_error_after_slew_deg": float(np.max(after)) if after.size else math.nan,
        "final_pointing_error_deg": float(e[-1]),
        "residual_elastic_energy_j": float(en[-1]),
        "control_effort": float(np.sum(frac.sum(axis=1) * dt)),
        "peak_command_fraction": float(frac.max()) if frac.size else 0.0,
        "return": total_reward,
        "diverged": diverged,
        "settled": (not diverged) and math.isfinite(settling_time(t, e)),
        "env_settled": (not diverged) and math.isfinite(env_settle_time),
        "record_length_s": float(t[-1] - t[0]),
        "n_steps": len(commands),
        "trace": {"time_s": t, "pointing_error_deg": e, "elastic_energy_j": en, "command": cmd},
        **extra,
    }


def _summarize(episodes):
    summary = {}
    for key in METRICS:
        vals = np.array([float(ep[key]) for ep in episodes])
        summary[key] = float(np.mean(vals))
    settle = np.array([ep["settling_time_s"] for ep in episodes], dtype=float)
    summary["settling_time_s_median"] = float(np.median(settle))
    summary["settled_fraction"] = float(np.mean(np.isfinite(settle)))
    summary["diverged_fraction"] = summary["diverged"]
    summary["episodes"] = len(episodes)
    if episodes and all("total_cost" in ep for ep in episodes):  # (the challenge "loads")
        summary["total_cost"] = float(np.mean([ep["total_cost"] for ep in episodes]))
    return summary


def evaluate(controller, env_id=DEFAULT_ENV, episodes=1, seed=0, env_kwargs=None, progress=True):
    """Run ``controller`` for ``episodes`` fixed-length episodes and measure them.

    Args:
        controller: anything with the stable-baselines3 ``predict(observation, state=None,
            episode_start=None, deterministic=True) -> (action, state)`` (optionally ``reset()``);
            a callable or class without ``predict`` (e.g. ``LQR.from_env``) is called once with the
            env to build it; an object with ``for_env(env)`` (an ``agents.load`` agent) is replaced
            by ``controller.for_env(env)``.  On a maneuver distribution (``env_kwargs["maneuver"]``
            a dict or list) such a builder is called after each reset, for the episode's own
            maneuver (once per maneuver of the library), and each episode records its
            ``maneuver``.
        env_id: a registered id (default :data:`DEFAULT_ENV`) or ``"orbit"`` / ``"lab"`` (else
            ``ValueError``); episodes, seed:
            episode i is reset with ``seed + i``.
        env_kwargs: the env's options (``terminate_on_settle`` forced to False); the controller adds the options it needs, its ``env_options`` (a saved
            agent's interface, a baseline's reference; a contradiction: ValueError).
        progress: a tqdm bar over the episodes (silently none if tqdm is missing).
    Returns an :class:`EvaluationResult`; the metrics of :data:`METRICS`: ``docs/training.md``.
    """
    import gymnasium as gym

    import scole_gym  # noqa: F401  (registers the ids)

    resolved = resolve_env_id(env_id)
    episodes, seed = check_int("episodes", episodes, 1), check_int("seed", seed)
    # the controller brings the options it needs (its ``env_options``: a saved agent's interface, a baseline's reference)
    kwargs = record_env_kwargs(controller_env_kwargs(_label(controller), env_kwargs, required_env_options(controller),
                                                     source="env_kwargs"))
    env = gym.make(resolved, disable_env_checker=True, **kwargs)
    try:
        task = env.unwrapped.task
        u_max = np.asarray(task.u_max, dtype=float)
        per_maneuver = None
        ready = hasattr(controller, "predict") and not hasattr(controller, "for_env") and not isinstance(controller, type)
        if task.is_distribution and not ready:
            # a maneuver distribution: a builder (a baseline's from_env, an agent's for_env) is
            # built for each episode's own maneuver; a ready controller flies them all
            per_maneuver = (controller, {})
        else:
            controller = build_controller(controller, env)
        results = []
        for i in _progress(range(int(episodes)), progress, int(episodes)):
            results.append(_run_episode(env, controller, int(seed) + i, u_max, per_maneuver))
    finally:
        env.close()
    return EvaluationResult(episodes=results, summary=_summarize(results), env_id=resolved, env_kwargs=kwargs)
