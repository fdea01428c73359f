"""Hyperparameters: YAML files in the rl-zoo3 layout, one per environment id and algorithm.

``agents/hyperparams/<EnvName>_<algo>.yml`` loads in rl-zoo3 as it is and in ``train.py``
(as a :class:`agents.config.RunConfig`, :meth:`~agents.config.RunConfig.load`).  It holds two top-level mappings: one keyed by the full environment id
(the stable-baselines3 arguments, ``policy``/``policy_kwargs``, ``n_timesteps``, ``n_envs``,
``normalize``, ``env_kwargs`` and the residual as ``env_wrapper``), which rl-zoo3 reads, and
``train.py`` (:data:`PROJECT_SECTION`: ``vec_env``, ``eval``, ``checkpoint_every``,
``save_replay_buffer``, ``observation_transform``, ``past_actions`` ...), which only this project reads.

As a flat set (what :func:`load_hyperparams` and :func:`validate_hyperparams` return and
:meth:`agents.config.RunConfig.hyperparams` gives; ``train.py`` and ``sweep.py`` work on the
:class:`~agents.config.RunConfig` itself) a set is one flat dict: the keys of the env section, with
``env_wrapper`` replaced by ``residual: {base, scale, base_kwargs}``, plus ``eval``,
``checkpoint_every`` and ``save_replay_buffer``; :func:`to_file_document` turns it back into the
file layout.  Every key, ARS's included: ``docs/training.md``.

The configuration of a run is one :class:`agents.config.RunConfig`, whose
:meth:`~agents.config.RunConfig.hyperparams` is this flat set: :func:`load_hyperparams`,
:func:`from_file_document` and :func:`validate_hyperparams` build one and return its set (kept
for their many callers); the keys, defaults and rules are :mod:`agents.config`'s.
"""

from __future__ import annotations

import copy
import os

import yaml

from scole_gym.envs import resolve_env_id
from scole_gym.envs.options import parse_env_kwargs  # noqa: F401  (re-exported: train.py reads it here)
from scole_gym.validation import fail

from .config import AGENT_KEYS, ALGOS, ARS_KEYS, ARS_OBJECTIVES, EVAL_DEFAULTS, PROJECT_KEYS, VEC_ENVS, RunConfig
from .config_rules import ACTIVATION_CLASSES, PROJECT_SECTION, RESIDUAL_WRAPPER, parse_policy_kwargs, refuse_unknown, set_eval
from .wrappers import DEFAULT_OBSERVATION_TRANSFORM, TRANSFORM_WRAPPERS

__all__ = [
    "AGENT_KEYS",
    "ALGOS",
    "ARS_KEYS",
    "ARS_OBJECTIVES",
    "DEFAULT_HYPERPARAMS_DIR",
    "EVAL_DEFAULTS",
    "env_name",
    "flat_set_of_document",
    "from_file_document",
    "hyperparams_path",
    "load_hyperparams",
    "parse_env_kwargs",
    "read_document",
    "set_eval",
    "resolve_env_id",
    "PROJECT_KEYS",
    "PROJECT_SECTION",
    "VEC_ENVS",
    "RESIDUAL_WRAPPER",
    "sb3_kwargs",
    "to_file_document",
    "validate_hyperparams",
]

DEFAULT_HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")


def env_name(env_id):
    """``scole_gym/OrbitSlew-v0`` -> ``OrbitSlew-v0`` (file and directory names)."""
    return resolve_env_id(env_id).split("/", 1)[1]


def hyperparams_path(env_id, algo, directory=None):
    """Path of the shipped YAML file for ``env_id`` and ``algo``: ``<EnvName>_<algo>.yml``, or,
    where the directory has none and its ``pure/`` has one (ARS: a pure policy only),
    ``pure/<EnvName>_<algo>.yml``."""
    if algo not in ALGOS:
        fail("algo", algo, list(ALGOS))
    d = directory or DEFAULT_HYPERPARAMS_DIR
    name = f"{env_name(env_id)}_{algo}.yml"
    path = os.path.join(d, name)
    if not os.path.isfile(path) and os.path.isfile(os.path.join(d, "pure", name)):
        return os.path.join(d, "pure", name)
    return path


def read_document(env_id, algo, path=None):
    """``(doc, path)``: the parsed YAML file ``path`` (default the shipped one for ``env_id``
    and ``algo``); ``FileNotFoundError`` or a ``ValueError`` for a file that is not YAML."""
    path = path or hyperparams_path(env_id, algo)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"hyperparameter file not found: {path}")
    try:
        with open(path) as f:
            return yaml.safe_load(f), path
    except yaml.YAMLError as exc:
        raise ValueError(f"hyperparameter file {path} is not valid YAML: {exc}") from exc


def load_hyperparams(env_id, algo, path=None):
    """The validated hyperparameters (a new flat dict, see the module docstring) for ``env_id``
    and ``algo``, from ``path`` (a YAML file in the rl-zoo3 layout) or the shipped file.  A
    compatibility function: ``RunConfig.load(env_id, algo, path).hyperparams()``
    (:class:`agents.config.RunConfig`, which ``train.py`` and ``sweep.py`` use)."""
    return RunConfig.load(env_id, algo, path).hyperparams()


def flat_set_of_document(doc, env_id, source="hyperparameters"):
    """The flat set, not yet validated, of a parsed hyperparameter file ``doc``: its ``env_id``
    section with the :data:`PROJECT_SECTION` keys added (each key in one of them)."""
    if not isinstance(doc, dict) or env_id not in doc:
        keys = list(doc) if isinstance(doc, dict) else doc
        raise ValueError(f"hyperparameter file {source} has no entry for {env_id!r} (found {keys!r})")
    hp = doc[env_id]
    if not isinstance(hp, dict):
        raise ValueError(f"{source}: the {env_id!r} entry must be a mapping, got {hp!r}")  # noqa: TRY004 (a file error)
    hp = dict(hp)
    project = doc.get(PROJECT_SECTION) or {}
    if not isinstance(project, dict):
        raise ValueError(f"{source}: the {PROJECT_SECTION!r} section must be a mapping, got {project!r}")  # noqa: TRY004
    refuse_unknown("key", project, PROJECT_KEYS, source,
                   allowed_text=f" in the {PROJECT_SECTION!r} section; allowed: {list(PROJECT_KEYS)}")
    both = sorted(set(project) & set(hp))
    if both:
        raise ValueError(f"{source}: {both} given both in the {env_id!r} entry and in the {PROJECT_SECTION!r} section; keep one")
    hp.update(project)
    return hp


def from_file_document(doc, env_id, algo, source="hyperparameters"):
    """The validated flat set of a parsed hyperparameter file ``doc`` (a compatibility function:
    ``RunConfig.from_document(doc, env_id, algo, source).hyperparams()``)."""
    return RunConfig.from_document(doc, env_id, algo, source).hyperparams()


def validate_hyperparams(hp, algo, source="hyperparameters"):
    """Fill the defaults of the settings and check the set; returns a new dict.  A compatibility
    function: ``RunConfig.from_hyperparams(hp, algo, source).hyperparams()``, the rules those of
    :data:`agents.config.SETTINGS`."""
    return RunConfig.from_hyperparams(hp, algo, source).hyperparams()


def to_file_document(env_id, hp):
    """The file layout (a dict for ``yaml.safe_dump``) of the flat set ``hp``: what
    :func:`load_hyperparams` reads back and rl-zoo3 loads (``policy_kwargs`` as rl-zoo3's
    string, the residual and then the observation transform's wrapper as ``env_wrapper``, the
    project's keys in :data:`PROJECT_SECTION`)."""
    section = {k: copy.deepcopy(v) for k, v in hp.items() if k not in PROJECT_KEYS and k != "residual"}
    if section.get("policy_kwargs"):
        section["policy_kwargs"] = _policy_kwargs_text(section["policy_kwargs"])
    from .residual import PURE_SCALE

    res = hp.get("residual") or {"base": None}
    scale = res.get("scale", PURE_SCALE)
    if res.get("base") is not None or not _all_one(scale):  # else the file's default, PURE_SCALE
        kwargs = {"base_controller": res.get("base"), "scale": scale}
        if res.get("base_kwargs"):
            kwargs["base_kwargs"] = dict(res["base_kwargs"])
        section["env_wrapper"] = [{RESIDUAL_WRAPPER: kwargs}]
    # then what the policy observes (rl-zoo3 applies it; train.py reads observation_transform)
    section.setdefault("env_wrapper", []).append(TRANSFORM_WRAPPERS[hp.get("observation_transform", DEFAULT_OBSERVATION_TRANSFORM)])
    return {env_id: section, PROJECT_SECTION: {k: copy.deepcopy(hp[k]) for k in PROJECT_KEYS if k in hp}}


def _all_one(scale):
    from .residual import PURE_SCALE

    return all(float(v) == PURE_SCALE for v in (scale if isinstance(scale, (list, tuple)) else [scale]))


def _policy_kwargs_text(pk):
    """rl-zoo3's string form of a ``policy_kwargs`` mapping (activation names -> ``nn.Class``)."""
    if isinstance(pk, str):
        return pk
    items = []
    for key, val in pk.items():
        if key == "activation_fn":
            items.append(f"activation_fn=nn.{ACTIVATION_CLASSES[val]}")
        else:
            items.append(f"{key}={val!r}")
    return "dict(" + ", ".join(items) + ")"


def _schedule(value):
    if isinstance(value, str):
        if value.startswith("lin_"):
            start = float(value[4:])
            return lambda progress_remaining: progress_remaining * start
        return float(value)
    return value


def sb3_kwargs(hp):
    """The SB3 constructor keyword arguments of a hyperparameter set (policy excluded)."""
    kw = {k: v for k, v in hp.items() if k not in AGENT_KEYS and k != "policy"}
    for key in ("learning_rate", "clip_range", "delta_std"):
        if key in kw:
            kw[key] = _schedule(kw[key])
    for key in ("buffer_size", "learning_starts", "n_steps", "batch_size", "n_epochs", "gradient_steps"):
        if key in kw and isinstance(kw[key], (float, str)):
            kw[key] = int(float(kw[key]))
    if "train_freq" in kw and isinstance(kw["train_freq"], list):
        kw["train_freq"] = tuple(kw["train_freq"])
    pk = parse_policy_kwargs(kw.get("policy_kwargs"), "hyperparameters")
    if isinstance(pk.get("activation_fn"), str):
        from torch import nn

        pk["activation_fn"] = getattr(nn, ACTIVATION_CLASSES[pk["activation_fn"]])
    if pk:
        kw["policy_kwargs"] = pk
    return kw
