"""Hyperparameters: rl-zoo3-style YAML files, one per environment id and algorithm.

``agents/hyperparams/<EnvName>_<algo>.yml`` (for example ``OrbitSlew-v0_ppo.yml``) holds one
mapping keyed by the full environment id (``scole_gym/OrbitSlew-v0``), as rl-zoo3 does.  Keys:

* the stable-baselines3 constructor arguments of the algorithm (``learning_rate``, ``batch_size``,
  ``n_steps``, ``gamma``, ``buffer_size``, ...), passed through unchanged, except that
  ``learning_rate: lin_3e-4`` is a linear schedule from 3e-4 to 0 (rl-zoo3's notation) and
  ``policy_kwargs.activation_fn`` may be a name (``tanh``, ``relu``, ``elu``, ``leaky_relu``);
* ``policy`` (default ``MlpPolicy``) and ``policy_kwargs`` (``net_arch`` ...);
* ``n_timesteps``: the total training budget (environment steps, all envs together);
* ``n_envs``: parallel environments, all in one process;
* ``vec_env``: ``dummy`` (default: SB3's ``DummyVecEnv`` of single envs) or ``batched`` (every
  copy in one native batched env, :class:`agents.batched.BatchedVecEnv`: the same episodes, ten
  times the steps per second);
* ``normalize``: ``false`` or ``{norm_obs, norm_reward, clip_obs, clip_reward}`` (``VecNormalize``;
  its ``gamma`` is the algorithm's);
* ``env_kwargs``: keyword arguments of the environment (JSON-serializable values only);
* ``residual``: ``{base: "tracking-lqr" | "time-optimal" | "lqr" | "bang-bang" | null, scale:
  fraction of the limits, base_kwargs: {...}}``; ``base: null`` trains a pure policy on the env's
  own action, scaled by ``scale`` (default 1: the whole authority);
* ``eval``: ``{every: steps, episodes: n, seed: s}`` for the periodic evaluation with
  ``scole_gym.evaluation.evaluate``;
* ``checkpoint_every``: steps between checkpoints (default: ``eval.every``);
* ``save_replay_buffer``: off-policy algorithms: keep the replay buffer in the checkpoints so
  that ``--resume`` continues with it (default true).
"""

from __future__ import annotations

import copy
import json
import os

import yaml

from scole_gym.evaluation import resolve_env_id

__all__ = [
    "AGENT_KEYS",
    "ALGOS",
    "DEFAULT_HYPERPARAMS_DIR",
    "env_name",
    "hyperparams_path",
    "load_hyperparams",
    "resolve_env_id",
    "sb3_kwargs",
    "validate_hyperparams",
    "VEC_ENVS",
]

ALGOS = ("ppo", "sac")
DEFAULT_HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
#: keys of a hyperparameter set that are not constructor arguments of the SB3 algorithm
AGENT_KEYS = ("n_timesteps", "n_envs", "vec_env", "normalize", "env_kwargs", "residual", "eval", "checkpoint_every", "save_replay_buffer")
#: the training vector envs (``vec_env``)
VEC_ENVS = ("dummy", "batched")
_NORMALIZE_KEYS = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
_EVAL_DEFAULTS = {"every": 50_000, "episodes": 3, "seed": 1000}


def env_name(env_id):
    """``scole_gym/OrbitSlew-v0`` -> ``OrbitSlew-v0`` (file and directory names)."""
    return resolve_env_id(env_id).split("/", 1)[1]


def _check_algo(algo):
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r} is not allowed; allowed: {list(ALGOS)}")


def hyperparams_path(env_id, algo, directory=None):
    """Path of the shipped YAML file for ``env_id`` and ``algo``."""
    _check_algo(algo)
    return os.path.join(directory or DEFAULT_HYPERPARAMS_DIR, f"{env_name(env_id)}_{algo}.yml")


def load_hyperparams(env_id, algo, path=None):
    """The validated hyperparameters (a new dict) for ``env_id`` and ``algo``, from ``path``
    (a YAML file in the rl-zoo3 layout) or the shipped file."""
    env_id = resolve_env_id(env_id)
    path = path or hyperparams_path(env_id, algo)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"hyperparameter file not found: {path}")
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ValueError(f"hyperparameter file {path} is not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or env_id not in doc:
        keys = list(doc) if isinstance(doc, dict) else doc
        raise ValueError(f"hyperparameter file {path} has no entry for {env_id!r} (found {keys!r})")
    return validate_hyperparams(doc[env_id], algo, source=path)


def validate_hyperparams(hp, algo, source="hyperparameters"):
    """Fill the defaults of the agent keys and check them; returns a new dict."""
    _check_algo(algo)
    if not isinstance(hp, dict):
        raise ValueError(f"{source}: expected a mapping, got {hp!r}")
    hp = copy.deepcopy(hp)
    hp.setdefault("policy", "MlpPolicy")
    if "n_timesteps" not in hp:
        raise ValueError(f"{source}: n_timesteps (the training budget) is required")
    hp["n_timesteps"] = int(float(hp["n_timesteps"]))
    hp["n_envs"] = int(hp.get("n_envs", 1))
    if hp["n_timesteps"] < 1 or hp["n_envs"] < 1:
        raise ValueError(f"{source}: n_timesteps and n_envs must be >= 1, got {hp['n_timesteps']}, {hp['n_envs']}")
    hp["vec_env"] = hp.get("vec_env", "dummy")
    if hp["vec_env"] not in VEC_ENVS:
        raise ValueError(f"{source}: vec_env={hp['vec_env']!r} is not allowed; allowed: {list(VEC_ENVS)}")
    norm = hp.get("normalize", False)
    if norm is True:
        norm = dict(_NORMALIZE_KEYS)
    elif norm in (False, None):
        norm = False
    elif isinstance(norm, dict):
        bad = sorted(set(norm) - set(_NORMALIZE_KEYS))
        if bad:
            raise ValueError(f"{source}: unknown normalize key(s) {bad}; allowed: {list(_NORMALIZE_KEYS)}")
        norm = {**_NORMALIZE_KEYS, **norm}
        if not (norm["norm_obs"] or norm["norm_reward"]):
            norm = False
    else:
        raise ValueError(f"{source}: normalize must be true, false or a mapping, got {norm!r}")
    hp["normalize"] = norm
    env_kwargs = hp.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{source}: env_kwargs must be a mapping, got {env_kwargs!r}")
    try:
        json.dumps(env_kwargs)
    except TypeError as exc:
        raise ValueError(f"{source}: env_kwargs must be JSON-serializable (they are saved with the model): {exc}") from exc
    hp["env_kwargs"] = env_kwargs
    res = hp.get("residual")
    if res is None:
        res = {"base": None}
    if not isinstance(res, dict):
        raise ValueError(f"{source}: residual must be a mapping {{base, scale}}, got {res!r}")
    bad = sorted(set(res) - {"base", "scale", "base_kwargs"})
    if bad:
        raise ValueError(f"{source}: unknown residual key(s) {bad}; allowed: ['base', 'scale', 'base_kwargs']")
    base = res.get("base")
    if base == "none":
        base = None
    from .residual import BASES

    if base is not None and base not in BASES:
        raise ValueError(f"{source}: residual base={base!r} is not allowed; allowed: {list(BASES) + [None]}")
    res = {"base": base, "scale": res.get("scale", 0.1 if base else 1.0), "base_kwargs": dict(res.get("base_kwargs") or {})}
    hp["residual"] = res
    ev = {**_EVAL_DEFAULTS, **(hp.get("eval") or {})}
    bad = sorted(set(ev) - set(_EVAL_DEFAULTS))
    if bad:
        raise ValueError(f"{source}: unknown eval key(s) {bad}; allowed: {list(_EVAL_DEFAULTS)}")
    ev = {k: int(float(v)) for k, v in ev.items()}
    hp["eval"] = ev
    hp["checkpoint_every"] = int(float(hp.get("checkpoint_every") or ev["every"]))
    hp["save_replay_buffer"] = bool(hp.get("save_replay_buffer", True))
    return hp


def _schedule(value):
    if isinstance(value, str):
        if value.startswith("lin_"):
            start = float(value[4:])
            return lambda progress_remaining: progress_remaining * start
        return float(value)
    return value


_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


def sb3_kwargs(hp):
    """The SB3 constructor keyword arguments of a hyperparameter set (policy excluded)."""
    kw = {k: v for k, v in hp.items() if k not in AGENT_KEYS and k != "policy"}
    for key in ("learning_rate", "clip_range"):
        if key in kw:
            kw[key] = _schedule(kw[key])
    for key in ("buffer_size", "learning_starts", "n_steps", "batch_size", "n_epochs", "gradient_steps"):
        if key in kw and isinstance(kw[key], (float, str)):
            kw[key] = int(float(kw[key]))
    if "train_freq" in kw and isinstance(kw["train_freq"], list):
        kw["train_freq"] = tuple(kw["train_freq"])
    pk = dict(kw.get("policy_kwargs") or {})
    act = pk.get("activation_fn")
    if isinstance(act, str):
        from torch import nn

        table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        if act not in table:
            raise ValueError(f"policy_kwargs.activation_fn={act!r} is not allowed; allowed: {list(_ACTIVATIONS)}")
        pk["activation_fn"] = table[act]
    if pk:
        kw["policy_kwargs"] = pk
    return kw
