"""Building the environments and the stable-baselines3 agents from a run's configuration (an
:class:`agents.config.RunConfig`, or a flat hyperparameter set)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from scole_gym.validation import fail

from .config import RunConfig, thawed
from .config_rules import default_policy
from .hyperparams import ALGOS, resolve_env_id
from .residual import PURE_SCALE, ResidualWrapper, ZeroController, default_scale, make_base
from .wrappers import DEFAULT_OBSERVATION_TRANSFORM

__all__ = ["algo_class", "make_agent", "make_env", "make_vec_env", "policy_class"]


def algo_class(algo):
    """The class of ``algo`` (one of :data:`agents.hyperparams.ALGOS`): SB3's ``PPO`` or ``SAC``, or for ``"ars"``
    :class:`agents.ars.BatchedARS` (sb3-contrib's ARS on a batched env; imported here, on first
    use, and an ``ImportError`` naming the ``contrib`` extra when sb3-contrib is missing)."""
    if algo not in ALGOS:
        fail("algo", algo, list(ALGOS))
    if algo == "ars":
        try:
            from .ars import BatchedARS
        except ImportError as exc:
            raise ImportError(f'algo "ars" needs sb3-contrib, the optional extra "contrib": pip install -e ".[contrib]" ({exc})') from exc
        return BatchedARS
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def make_env(env_id, env_kwargs=None, residual=None, monitor=False, observation_transform=DEFAULT_OBSERVATION_TRANSFORM, past_actions=0,
             frame_stack=1):
    """One training environment: ``gym.make(env_id, **env_kwargs)``, wrapped in
    :class:`ResidualWrapper` when ``residual["base"]`` names a base controller (built for this
    env, acting on the env's own observation, in linear units), then in the wrapper of
    ``observation_transform`` (what the policy observes: :func:`agents.wrappers.wrap_observation`,
    the asinh observation or its round trip), then stacked for ``frame_stack`` > 1 (:func:`agents.wrappers.stack_frames`:
    gymnasium's ``FrameStackObservation``, the last k observations, zeros before the first),
    then in :class:`agents.wrappers.PastActions` for ``past_actions`` > 0 (the policy's last
    actions appended), then in SB3's ``Monitor`` if ``monitor``."""
    from .wrappers import PastActions, check_past_actions, stack_frames, wrap_observation

    import scole_gym  # noqa: F401  (registers the ids)

    env = gym.make(resolve_env_id(env_id), **dict(env_kwargs or {}))
    res = residual or {}
    base = make_base(res.get("base"), env, **dict(res.get("base_kwargs") or {}))
    scale = res.get("scale", default_scale(res.get("base")))  # (the one rule of the default scale)
    if base is not None:
        env = ResidualWrapper(env, base, scale)
    elif res and not np.all(np.asarray(scale) == PURE_SCALE):
        # a pure agent with a reduced authority: applied = scale * a (a residual over zero)
        env = ResidualWrapper(env, ZeroController(env.action_space.shape), scale)
    env = wrap_observation(env, observation_transform)
    env = stack_frames(env, frame_stack)
    if check_past_actions(past_actions):
        env = PastActions(env, past_actions)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    return env


def _vec_settings(hyperparams):
    """What :func:`make_vec_env` reads of its set: of a :class:`agents.config.RunConfig`, its
    fields (plain copies: the envs may keep them); of a flat set, whole or in part, its keys
    with these defaults (the flat set as the callers outside ``train.py`` pass it)."""
    if isinstance(hyperparams, RunConfig):
        cfg = hyperparams
        ars = (cfg.agent["n_delta"], cfg.agent.get("n_eval_episodes", 1)) if "n_delta" in cfg.agent else None
        return {"n_envs": cfg.n_envs, "env_kwargs": thawed(cfg.env_kwargs), "residual": cfg.residual.as_dict(),
                "transform": cfg.observation_transform, "past": cfg.past_actions or 0, "stack": cfg.frame_stack or 1, "ars": ars,
                "vec_env": cfg.vec_env, "normalize": thawed(cfg.normalize) or False, "gamma": cfg.agent.get("gamma", 0.99),
                "shaping": bool(cfg.shaping)}
    hp = hyperparams
    ars = (hp["n_delta"], hp.get("n_eval_episodes", 1)) if "n_delta" in hp else None
    return {"n_envs": hp.get("n_envs", 1), "env_kwargs": hp.get("env_kwargs") or {}, "residual": hp.get("residual") or {},
            "transform": hp.get("observation_transform", DEFAULT_OBSERVATION_TRANSFORM), "past": hp.get("past_actions", 0),
            "stack": hp.get("frame_stack", 1), "ars": ars, "vec_env": hp.get("vec_env", "dummy"),
            "normalize": hp.get("normalize") or False, "gamma": hp.get("gamma", 0.99), "shaping": bool(hp.get("shaping"))}


def make_vec_env(env_id, hyperparams, seed=0, n_envs=None, normalize=True):
    """The training vector env of a run's configuration ``hyperparams`` (an
    :class:`agents.config.RunConfig`, or a hyperparameter set: a flat dict, whole or in part):
    ``n_envs`` (default the configuration's ``n_envs``) monitored envs in a ``DummyVecEnv`` (or,
    with ``vec_env: batched``, the copies of one :class:`agents.batched.BatchedVecEnv`), observed
    through its ``observation_transform``, seeded ``seed, seed + 1, ...``, under a
    ``VecNormalize`` with its ``normalize`` options (gamma: the algorithm's) when ``normalize``
    is true and the configuration normalizes anything; with ``shaping``, the potential-based
    shaping of the reward under it (:class:`agents.shaping.PotentialShaping`, the algorithm's gamma).

    An ARS configuration (``algo: ars``, recognized by its ``n_delta``) always gets the batched env of
    ``BatchedARS.n_envs_for(n_delta, n_eval_episodes)`` copies and no ``VecNormalize``
    (:func:`agents.hyperparams.validate_hyperparams` derives its ``n_envs`` and refuses
    anything else); an ``n_envs`` argument that disagrees is a ``ValueError``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    s = _vec_settings(hyperparams)
    n = int(n_envs or s["n_envs"])
    env_kwargs, residual, transform, past, stack = s["env_kwargs"], s["residual"], s["transform"], s["past"], s["stack"]
    is_ars = s["ars"] is not None
    if is_ars:
        from .ars import BatchedARS

        need = BatchedARS.n_envs_for(*s["ars"])
        if n != need:
            raise ValueError(f"n_envs={n} is not allowed for ARS: it needs 2 * n_delta * n_eval_episodes = {need} copies")
        normalize = False
    if is_ars or s["vec_env"] == "batched":
        from .batched import BatchedVecEnv

        venv = BatchedVecEnv(env_id, n, env_kwargs, residual, observation_transform=transform, past_actions=past,
                             frame_stack=stack)
    else:
        venv = DummyVecEnv([lambda: make_env(env_id, env_kwargs, residual, monitor=True, observation_transform=transform, past_actions=past,
                                             frame_stack=stack)
                            for _ in range(n)])
    venv.seed(int(seed))
    if s["shaping"]:  # (under the normalization, with the learner's gamma: agents.shaping)
        from .shaping import PotentialShaping

        venv = PotentialShaping(venv, gamma=float(s["gamma"]))
    norm = s["normalize"]
    if normalize and norm:
        venv = VecNormalize(
            venv,
            norm_obs=bool(norm["norm_obs"]),
            norm_reward=bool(norm["norm_reward"]),
            clip_obs=float(norm["clip_obs"]),
            clip_reward=float(norm["clip_reward"]),
            gamma=float(s["gamma"]),
        )
    return venv


def policy_class(algo, name):
    """The policy of ``algo`` that a set's ``policy`` ``name`` stands for: this project's classes
    (``LinearMlpPolicy``; ``LinearActorPolicy``, SAC's :class:`agents.policies.LinearActorSACPolicy`)
    as classes, any other name as it is (SB3's own: ``MlpPolicy``, ``LinearPolicy``)."""
    if name == "LinearMlpPolicy":
        from .policies import LinearMlpPolicy

        return LinearMlpPolicy
    if name == "LinearActorPolicy":  # PPO's or SAC's (agents.policies registers both names)
        from . import policies

        return policies.LinearActorSACPolicy if algo == "sac" else policies.LinearActorPolicy
    return name


def make_agent(algo, env, hyperparams, seed=0, tensorboard_log=None, verbose=0, device="cpu"):
    """A new SB3 ``PPO`` or ``SAC`` (or :class:`agents.ars.BatchedARS`) on ``env`` (a VecEnv, for example :func:`make_vec_env`, or a
    gym env) with the constructor arguments of ``hyperparams``: an :class:`agents.config.RunConfig`
    (its ``agent``), or a hyperparameter set (a flat dict, see :mod:`agents.hyperparams`; one
    without a budget or residual is completed and validated first), made a configuration once
    here.  The project's settings -- budget, normalization, residual ... -- are not constructor
    arguments and are not read here, but BatchedARS's ``ars_objective`` (its ``objective``),
    ``ars_common_random_numbers`` (false: its ``common_random_numbers`` set after it is made) and
    ``ars_zero_time_weights`` (true: its ``zero_time_weights``, likewise)."""
    cls = algo_class(algo)
    config = _config_of(hyperparams, algo)
    kwargs = config.sb3_kwargs()
    policy = policy_class(algo, config.agent.get("policy", default_policy(algo)))
    if getattr(policy, "takes_n_unscaled", False) and "n_unscaled" not in kwargs.get("policy_kwargs", {}):
        # the linear policies leave the observation's trailing entries as they are: the time's,
        # and on a maneuver distribution the target's (5, not 2)
        n = _unscaled_entries_of(env)
        if n is not None:
            kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "n_unscaled": n}
    if algo == "ars" and config.ars_objective is not None:
        kwargs["objective"] = config.ars_objective  # BatchedARS's own (rl-zoo3's ARS has none)
    model = cls(policy, env, seed=seed, tensorboard_log=tensorboard_log, verbose=verbose, device=device, **kwargs)
    if algo == "ars" and config.ars_common_random_numbers is False:
        model.common_random_numbers = False  # (mirror candidates on independent initial states)
    if algo == "ars" and config.ars_zero_time_weights:
        n = _unscaled_entries_of(env)
        if n not in (None, 2):
            raise ValueError(f"ars_zero_time_weights=True needs the env's time entries last (2 trailing entries); its "
                             f"observation has {n} (the target's with observe_target)")
        model.zero_time_weights = True  # (the flown policy's weights on the time entries zeroed after each iteration)
    return model


def _config_of(hyperparams, algo):
    """``hyperparams`` as a :class:`agents.config.RunConfig`: itself, or of a flat set (one
    without ``n_timesteps`` or ``residual`` a set in part: a budget of 1 filled before it is validated)."""
    if isinstance(hyperparams, RunConfig):
        return hyperparams
    if not {"n_timesteps", "residual"} <= set(hyperparams):
        hyperparams = {"n_timesteps": 1, **hyperparams}
    return RunConfig.from_hyperparams(hyperparams, algo)


def _unscaled_entries_of(env):
    """The trailing unscaled entries of the SCOLE observation of ``env`` (a SCOLE env, its
    batched env, or a VecEnv of them: the first copy's), or None where it is no SCOLE env."""
    from .wrappers import unscaled_entries

    for _ in range(8):  # through VecNormalize / VecMonitor (venv) and DummyVecEnv (envs)
        try:
            return unscaled_entries(env)
        except ValueError:
            pass
        if hasattr(env, "venv"):
            env = env.venv
        elif getattr(env, "envs", None):
            env = env.envs[0]
        else:
            return None
    return None
