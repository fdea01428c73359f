"""Evaluation of controllers on the SCOLE slew environments, on fixed-length records.

``docs/scole.md`` (section 4) defines the settling time as *the first time after which the
pointing error stays at or below 0.02 degrees for the rest of the record*, measured on a
fixed-length record, not at an early termination.  :func:`evaluate` therefore always builds the
environment with ``terminate_on_settle=False`` and runs every episode to ``max_time_s`` (or to a
divergence, which ends the record and makes the settling time infinite).

    from scole_gym.evaluation import evaluate, settling_time, EvaluationResult
    from baselines import LQR

    res = evaluate(LQR.from_env, "orbit", episodes=3, env_kwargs={"maneuver": "roll20"})
    res.summary["settling_time_s"], res.episodes[0]["trace"]["pointing_error_deg"]

The lower bounds that results are compared with (rigid and flexible time-optimal times) live in
``scole_gym.bounds``, not here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .envs.task import TOLERANCE_DEG

__all__ = ["ENV_ALIASES", "EvaluationResult", "build_controller", "evaluate", "resolve_env_id", "settling_time"]

#: short names accepted by :func:`evaluate` for the registered ids
ENV_ALIASES = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}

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

    Definition (on the samples; nothing is interpolated between them): the time of the first
    sample of the final run of samples whose pointing error is ``<= tol``, i.e. ``times[j + 1]``
    where ``j`` is the last sample above ``tol``.  Consequently

    * the last sample above ``tol`` (the record ends out of tolerance): ``math.inf``;
    * never above ``tol``: ``times[0]`` (0.0 for the records of :func:`evaluate`, which start at
      the reset, t = 0);
    * an error that enters the band, leaves it and comes back: the time of the *last* entry.

    A NaN error counts as out of tolerance.  The resolution is one sample interval (the control
    interval for :func:`evaluate`'s records).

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
            ``settled`` (finite settling time), ``env_settled`` (the env's own flag came on),
            ``n_steps`` and ``trace``:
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


def resolve_env_id(env_id):
    """The registered id for ``env_id``: an id, its bare name (``OrbitSlew-v0``), ``orbit`` /
    ``lab``, or the ``scole_gym:`` form that names the module to import."""
    from .envs import ENV_IDS

    if isinstance(env_id, str):
        key = env_id.split(":", 1)[1] if env_id.startswith("scole_gym:") else env_id
        if key in ENV_ALIASES:
            return ENV_ALIASES[key]
        if key in ENV_IDS:
            return key
        if "scole_gym/" + key in ENV_IDS:
            return "scole_gym/" + key
    allowed = sorted(ENV_ALIASES) + list(ENV_IDS) + [i.split("/", 1)[1] for i in ENV_IDS]
    raise ValueError(f"env_id={env_id!r} is not allowed; allowed: {allowed}")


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
    """A name for ``controller`` in messages: its ``path`` or ``name``, else its type's name."""
    for attr in ("path", "name"):
        val = getattr(controller, attr, None)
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


def _run_episode(env, controller, seed, u_max, duration):
    obs, info = env.reset(seed=seed)
    if hasattr(controller, "reset") and callable(controller.reset):
        controller.reset()
    times = [float(info["time_s"])]
    pe = [float(info["pointing_error_deg"])]
    energy = [float(info["elastic_energy_j"])]
    commands = []
    total_reward = 0.0
    state = None
    first = True
    diverged = False
    env_settle_time = math.inf
    while True:
        action, state = controller.predict(obs, state=state, episode_start=np.array([first]), deterministic=True)
        first = False
        obs, reward, terminated, truncated, info = env.step(action)
        total_reward += float(reward)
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
    t = np.array(times)
    e = np.array(pe)
    en = np.array(energy)
    cmd = np.array(commands).reshape(-1, 5)
    dt = np.diff(t)
    frac = np.abs(cmd) / u_max
    after = e[t >= duration - 1e-9]
    return {
        "seed": seed,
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
    return summary


def evaluate(controller, env_id="orbit", episodes=1, seed=0, env_kwargs=None, progress=True):
    """Run ``controller`` for ``episodes`` fixed-length episodes and measure them.

    Args:
        controller: anything with the stable-baselines3 shape
            ``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``
            (an SB3 model works as is), optionally with ``reset()`` (called at every episode
            start).  ``episode_start=np.array([True])`` is passed on the first step of an
            episode.  A callable without ``predict`` (for example ``LQR.from_env``) is called
            once with the environment to build the controller; so is a class (through its
            ``from_env`` if it has one).  An object with ``for_env(env)`` (an agent of
            ``agents.load``) is replaced by ``controller.for_env(env)``: a residual agent's base
            controller is then built for the evaluation's env (its dynamics), not the training's.
        env_id: a registered id (``"scole_gym/OrbitSlew-v0"``, ``"scole_gym/LabSlew-v0"``) or
            ``"orbit"`` / ``"lab"``; anything else raises ``ValueError``.
        episodes: number of episodes; episode i is reset with ``seed + i``.
        seed: the first seed.
        env_kwargs: keyword arguments of the environment.  ``terminate_on_settle`` is forced to
            False: the metrics come from the whole record up to ``max_time_s``.  A ``curriculum``
            (a training device) is dropped: the evaluation is of the problem itself, at 0.02 deg
            and the full initial randomization.  A saved agent
            (a controller with an ``env_kwargs`` dict, as ``agents.load`` gives) adds the options
            it acts on (``scole_gym.reporting.AGENT_INTERFACE_OPTIONS``: reference, observation,
            actuators, modes, control interval, record length, maneuver), so
            ``evaluate(agents.load(run), "scole_gym/OrbitSlew-v0")`` works on the bare id; one
            that ``env_kwargs`` sets otherwise raises ``ValueError`` naming both values.
        progress: a tqdm bar over the episodes (silently none if tqdm is missing).

    Per-episode metrics (see :class:`EvaluationResult`): ``settling_time_s``
    (:func:`settling_time` of the pointing error on the whole record, including the reset
    sample; ``inf`` if it ends above the tolerance or diverged), ``peak_pointing_error_deg``
    (whole record, so at least the slew angle for a slew), ``peak_pointing_error_after_slew_deg``
    (from the end of the zero-order maneuver on), ``final_pointing_error_deg``,
    ``residual_elastic_energy_j`` (at the end of the record), ``control_effort`` (sum over steps
    and the 5 actuators of ``|command_i| / u_max_i * dt``, in seconds of full authority),
    ``peak_command_fraction`` (max of ``|command_i| / u_max_i``), ``return`` (sum of rewards),
    ``diverged``, ``env_settle_time_s`` (first time the env reports ``settled``), plus the trace.

    Settling has one definition, the pointing error's entry into the band for good.
    ``settling_time_s`` measures it on the whole record; the env's flag is its causal form, which
    cannot see the rest of the record and reads the state instead: in the band, with the
    vibration energy about the static deflection within E_ref and the rate within the tolerance
    per 4 s (``scole_gym.envs.slew``).  So ``env_settle_time_s`` is the settling time where the
    remaining motion cannot take the error out of the band again; it is later where a ringing
    that leaves the error in the band decays slowly (docs/settling.md gives both for the
    baselines).
    """
    import gymnasium as gym

    import scole_gym  # noqa: F401  (registers the ids)

    resolved = resolve_env_id(env_id)
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is not allowed; allowed: an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed={seed!r} is not allowed; allowed: an integer")
    from .reporting import controller_env_kwargs, required_env_options

    # a saved agent (an object with an ``env_kwargs`` dict: agents.load) brings the options it acts on
    kwargs = controller_env_kwargs(_label(controller), env_kwargs, required_env_options("agent", controller), source="env_kwargs")
    kwargs["terminate_on_settle"] = False
    kwargs.pop("curriculum", None)
    env = gym.make(resolved, disable_env_checker=True, **kwargs)
    try:
        controller = build_controller(controller, env)
        task = env.unwrapped.task
        u_max = np.asarray(task.u_max, dtype=float)
        duration = float(task.maneuver.duration)
        results = []
        for i in _progress(range(int(episodes)), progress, int(episodes)):
            results.append(_run_episode(env, controller, int(seed) + i, u_max, duration))
    finally:
        env.close()
    return EvaluationResult(episodes=results, summary=_summarize(results), env_id=resolved, env_kwargs=kwargs)
