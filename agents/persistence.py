"""Saving and loading trained agents: run directories, atomic checkpoints, :func:`load`.

A run directory (``train.py --out DIR``) holds ``model.zip``, ``vecnormalize.pkl``,
``config.json`` (what the model needs to act), ``hyperparams.yml`` and ``checkpoints/`` (with
``latest.json`` naming the last complete checkpoint).  Every file is written atomically (a
temporary file, fsynced, then ``os.replace``), and a checkpoint becomes the latest only once all
its files are in place, so an interrupted run always leaves the last good checkpoint.  Each
file's contents: ``docs/training.md``.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import tempfile
import zipfile

import numpy as np

__all__ = [
    "AgentFileError",
    "CorruptFileError",
    "LoadedAgent",
    "MissingFileError",
    "atomic_write",
    "latest_checkpoint",
    "load",
    "load_model",
    "load_vecnormalize",
    "read_config",
    "save_best",
    "save_checkpoint",
    "save_model_files",
]

CONFIG_FILE = "config.json"
HYPERPARAMS_FILE = "hyperparams.yml"
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
CHECKPOINT_DIR = "checkpoints"
LATEST_FILE = "latest.json"


class AgentFileError(RuntimeError):
    """A model, normalization, checkpoint or config file is missing or unreadable (the message
    names the path)."""

    def __init__(self, message, path):
        super().__init__(message)
        self.path = path


class MissingFileError(AgentFileError, FileNotFoundError):
    """The file does not exist."""


class CorruptFileError(AgentFileError):
    """The file exists but cannot be read (truncated, not a model, not a pickle ...)."""


# ---------------------------------------------------------------------------------------------
# atomic writes
# ---------------------------------------------------------------------------------------------
def atomic_write(path, write):
    """Call ``write(f)`` with a binary file object on a temporary file in the directory of
    ``path``, flush and fsync it, then ``os.replace`` it onto ``path``.  On any error the
    temporary file is removed and ``path`` is untouched."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def _write_text(path, text):
    return atomic_write(path, lambda f: f.write(text.encode()))


def _save_vecnormalize(vecnorm, path):
    return atomic_write(path, lambda f: pickle.dump(vecnorm, f))


def save_model_files(model, vecnorm, model_path, vecnorm_path=None):
    """Write ``model`` (SB3 ``save``) and, if given, the ``VecNormalize`` ``vecnorm``, atomically."""
    atomic_write(model_path, model.save)
    if vecnorm is not None and vecnorm_path is not None:
        _save_vecnormalize(vecnorm, vecnorm_path)


def save_best(best_dir, model, vecnorm, config, record):
    """Write the best model so far to ``best_dir`` (a loadable run directory: ``model.zip``,
    ``vecnormalize.pkl``, ``config.json``) and ``best.json`` (its evaluation ``record``)."""
    os.makedirs(best_dir, exist_ok=True)
    save_model_files(model, vecnorm, os.path.join(best_dir, MODEL_FILE), os.path.join(best_dir, VECNORM_FILE))
    _write_text(os.path.join(best_dir, CONFIG_FILE), json.dumps(config, indent=2) + "\n")
    rec = {k: (v if not isinstance(v, float) or np.isfinite(v) else str(v)) for k, v in record.items()}
    _write_text(os.path.join(best_dir, "best.json"), json.dumps(rec, indent=2) + "\n")


# ---------------------------------------------------------------------------------------------
# checkpoints
# ---------------------------------------------------------------------------------------------
def _ckpt_names(steps):
    stem = f"ckpt_{int(steps):012d}"
    return stem + ".zip", stem + "_vecnormalize.pkl", stem + "_replay_buffer.pkl"


def save_checkpoint(run_dir, model, vecnorm=None, save_replay_buffer=False, keep=3, extra=None):
    """Write checkpoint ``checkpoints/ckpt_<num_timesteps>`` of ``model`` (and its normalization
    statistics, and for off-policy models optionally the replay buffer), then make it the latest.
    Keeps the ``keep`` newest checkpoints.  Returns the ``latest.json`` record."""
    d = os.path.join(run_dir, CHECKPOINT_DIR)
    os.makedirs(d, exist_ok=True)
    steps = int(model.num_timesteps)
    mname, vname, rname = _ckpt_names(steps)
    atomic_write(os.path.join(d, mname), model.save)
    record = {"num_timesteps": steps, "model": mname, "vecnormalize": None, "replay_buffer": None}
    if vecnorm is not None:
        _save_vecnormalize(vecnorm, os.path.join(d, vname))
        record["vecnormalize"] = vname
    if save_replay_buffer and getattr(model, "replay_buffer", None) is not None:
        atomic_write(os.path.join(d, rname), model.save_replay_buffer)
        record["replay_buffer"] = rname
    record.update(extra or {})
    _write_text(os.path.join(d, LATEST_FILE), json.dumps(record, indent=2) + "\n")
    _prune(d, keep, steps)
    return record


def _prune(d, keep, current):
    steps = sorted(
        int(n[5:17]) for n in os.listdir(d) if n.startswith("ckpt_") and n.endswith(".zip") and n[5:17].isdigit()
    )
    for s in steps[: max(0, len(steps) - max(1, keep))]:
        if s == current:
            continue
        for name in _ckpt_names(s):
            try:
                os.unlink(os.path.join(d, name))
            except FileNotFoundError:
                pass


def latest_checkpoint(run_dir):
    """The latest complete checkpoint of ``run_dir``: a dict with ``num_timesteps`` and the
    absolute paths ``model``, ``vecnormalize``, ``replay_buffer`` (None where not saved).
    Raises :class:`MissingFileError` / :class:`CorruptFileError` naming the path."""
    d = os.path.join(run_dir, CHECKPOINT_DIR)
    path = os.path.join(d, LATEST_FILE)
    if not os.path.isfile(path):
        raise MissingFileError(f"no checkpoint to resume from: {path} does not exist", path)
    try:
        with open(path) as f:
            rec = json.load(f)
        steps = int(rec["num_timesteps"])
        if not isinstance(rec["model"], str):
            raise TypeError(f"model entry {rec['model']!r} is not a file name")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CorruptFileError(f"checkpoint index {path} is corrupt: {exc!r}", path) from exc
    out = {"num_timesteps": steps}
    for key in ("model", "vecnormalize", "replay_buffer"):
        name = rec.get(key)
        out[key] = os.path.join(d, name) if name else None
    if not os.path.isfile(out["model"]):
        raise MissingFileError(f"checkpoint model file {out['model']} (listed in {path}) does not exist", out["model"])
    return out


# ---------------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------------
def load_model(path, algo, env=None, device="cpu", **kwargs):
    """``PPO.load`` / ``SAC.load`` / ``BatchedARS.load`` of ``path``, with a clear error for a missing or corrupt file."""
    from .factory import algo_class

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"model file {path} does not exist", path)
    if not zipfile.is_zipfile(path):
        raise CorruptFileError(f"model file {path} is corrupt (not a valid zip archive; truncated?)", path)
    cls = algo_class(algo)  # ImportError naming the extra when the algorithm's package is missing
    try:
        return cls.load(path, env=env, device=device, **kwargs)
    except Exception as exc:
        raise CorruptFileError(f"model file {path} is corrupt or not a {algo.upper()} model: {exc!r}", path) from exc


def load_vecnormalize(path, venv=None):
    """The pickled ``VecNormalize`` at ``path`` (attached to ``venv`` if given)."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"normalization statistics file {path} does not exist", path)
    try:
        with open(path, "rb") as f:
            obj = pickle.load(f)
    except Exception as exc:
        raise CorruptFileError(f"normalization statistics file {path} is corrupt: {exc!r}", path) from exc
    if not isinstance(obj, VecNormalize):
        raise CorruptFileError(f"normalization statistics file {path} does not hold a VecNormalize (got {type(obj).__name__})", path)
    if venv is not None:
        obj.set_venv(venv)
    return obj


def read_config(run_dir):
    """The ``config.json`` of a run directory."""
    path = os.path.join(run_dir, CONFIG_FILE)
    if not os.path.isfile(path):
        raise MissingFileError(
            f"agent config {path} does not exist (it records the algorithm, env id, env kwargs and residual base the model needs)",
            path,
        )
    try:
        with open(path) as f:
            cfg = json.load(f)
        for key in ("algo", "env_id", "env_kwargs", "residual"):
            cfg[key]
    except (OSError, ValueError, KeyError) as exc:
        raise CorruptFileError(f"agent config {path} is corrupt: {exc!r}", path) from exc
    return cfg


class LoadedAgent:
    """A trained agent with the SB3 ``predict`` interface, acting on the *plain* env's observation.

    ``predict(observation, state=None, episode_start=None, deterministic=True)`` applies the run's
    ``observation_transform``, the saved ``VecNormalize`` statistics (if trained with
    ``norm_obs``) and the policy, and for a residual agent returns
    ``clip(base.predict(observation) + scale * a, -1, 1)``; a 2-D batch gives a batch of actions.
    ``reset()`` resets the base controller (``evaluate`` calls it at every episode start).

    The base is built lazily for ``gym.make(env_id, **env_kwargs)`` (it depends on the maneuver,
    modes, control interval, record length, reference, actuators and model overrides, not on the
    dynamics, randomization or reward); ``agent.for_env(env)`` returns a copy built for ``env``.

    Attributes: ``model``, ``algo``, ``env_id``, ``env_kwargs``, ``env_options`` (the interface
    options of ``env_kwargs``, which the evaluators set), ``residual``, ``observation_transform``,
    ``vecnormalize`` (or None), ``num_timesteps``, ``path``.
    """

    def __init__(self, model, config, vecnormalize=None, path=None):
        self.model = model
        self.algo = config["algo"]
        self.env_id = config["env_id"]
        self.env_kwargs = dict(config.get("env_kwargs") or {})
        self.residual = dict(config.get("residual") or {"base": None})
        self.config = dict(config)
        from .wrappers import transform_observation

        self.observation_transform = config.get("observation_transform") or "asinh"
        self._transform = transform_observation(self.observation_transform)
        #: the VecNormalize whose statistics normalize the observation (only ``normalize_obs`` is
        #: used, which reads and never updates them)
        self.vecnormalize = vecnormalize
        self.path = path
        self._base = None
        n_act = int(np.prod(model.action_space.shape))
        self._scale = np.broadcast_to(np.asarray(self.residual.get("scale", 1.0), dtype=np.float32), (n_act,))

    @property
    def num_timesteps(self):
        return int(self.model.num_timesteps)

    @property
    def env_options(self):
        """The env options this agent needs, which every evaluator makes its env with: those of
        its ``env_kwargs`` that define its observation and action
        (:data:`scole_gym.controller_options.AGENT_INTERFACE_OPTIONS`); the others it was trained
        with are conditions of the training."""
        from scole_gym.controller_options import AGENT_INTERFACE_OPTIONS

        return {k: v for k, v in self.env_kwargs.items() if k in AGENT_INTERFACE_OPTIONS}

    @property
    def is_residual(self):
        return self.residual.get("base") is not None

    @property
    def base(self):
        """The base controller (None for a pure agent), built on first use."""
        if self.is_residual and self._base is None:
            import gymnasium as gym

            import scole_gym  # noqa: F401  (registers the ids)

            env = gym.make(self.env_id, disable_env_checker=True, **self.env_kwargs)
            try:
                self._base = self._make_base(env)
            finally:
                env.close()
        return self._base

    def _make_base(self, env):
        from .residual import make_base

        return make_base(self.residual["base"], env, **dict(self.residual.get("base_kwargs") or {}))

    def for_env(self, env):
        """A copy of this agent whose base controller is built for ``env``."""
        other = copy.copy(self)
        other._base = other._make_base(env) if self.is_residual else None
        return other

    def reset(self):
        if self._base is not None and hasattr(self._base, "reset"):
            self._base.reset()

    def normalize_obs(self, observation):
        """What the policy observes: the plain env's ``observation`` transformed, then
        normalized."""
        obs = np.asarray(observation, dtype=np.float32)
        if self._transform is not None:
            obs = self._transform(obs)
        if self.vecnormalize is not None and self.vecnormalize.norm_obs:
            obs = self.vecnormalize.normalize_obs(obs).astype(np.float32)
        return obs

    def policy_action(self, observation, deterministic=True):
        """The policy's own action (the residual ``a`` for a residual agent)."""
        act, _ = self.model.predict(self.normalize_obs(observation), deterministic=deterministic)
        return np.asarray(act, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        a = np.clip(self.policy_action(obs, deterministic=deterministic), -1.0, 1.0)
        if self.is_residual:
            base, _ = self.base.predict(obs, deterministic=True)
            a = np.clip(np.asarray(base, dtype=np.float32) + self._scale * a, -1.0, 1.0)
        elif not np.all(self._scale == 1.0):  # a pure agent with a reduced authority (agents.factory.make_env)
            a = self._scale * a
        return a.astype(np.float32), state

    def __repr__(self):
        return (
            f"LoadedAgent(algo={self.algo!r}, env_id={self.env_id!r}, residual={self.residual!r}, "
            f"num_timesteps={self.num_timesteps}, path={self.path!r})"
        )


def _vecnorm_path_for(model_path):
    d, name = os.path.split(model_path)
    stem = name.removesuffix(".zip")
    if stem == "model":
        return os.path.join(d, VECNORM_FILE)
    return os.path.join(d, stem + "_vecnormalize.pkl")


def load(path, device="cpu"):
    """Load a trained agent from a run directory or a model ``.zip``; returns a
    :class:`LoadedAgent` that :func:`scole_gym.evaluation.evaluate` accepts::

        agent = agents.load("runs/OrbitSlew-v0_ppo_0")
        evaluate(agent, "scole_gym/OrbitSlew-v0", episodes=3)   # on the options it acts on

    A directory loads its ``model.zip`` (or, if there is none, its latest checkpoint) with its
    ``vecnormalize.pkl``; a ``.zip`` path loads that model with the statistics saved beside it
    (``checkpoints/ckpt_N.zip`` -> ``ckpt_N_vecnormalize.pkl``).  The run directory's
    ``config.json`` supplies ``algo``, ``env_id``, ``env_kwargs`` and the residual base.  A
    missing or corrupt file raises :class:`MissingFileError` / :class:`CorruptFileError` naming
    its path.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        run_dir = path
        model_path = os.path.join(path, MODEL_FILE)
        if os.path.exists(model_path):
            vec_path = os.path.join(path, VECNORM_FILE)
        else:
            try:
                ck = latest_checkpoint(path)
            except MissingFileError:
                raise MissingFileError(
                    f"no model in {path}: neither {model_path} nor a checkpoint ({os.path.join(path, CHECKPOINT_DIR, LATEST_FILE)}) exists",
                    model_path,
                ) from None
            model_path, vec_path = ck["model"], ck["vecnormalize"]
    else:
        if not os.path.exists(path):
            raise MissingFileError(f"model file {path} does not exist", path)
        model_path = path
        d = os.path.dirname(os.path.abspath(path))
        run_dir = os.path.dirname(d) if os.path.basename(d) == CHECKPOINT_DIR else d
        vec_path = _vecnorm_path_for(os.path.abspath(path))
    cfg = read_config(run_dir)
    model = load_model(model_path, cfg["algo"], device=device)
    vecnorm = None
    if cfg.get("normalize"):
        if vec_path is None:
            raise MissingFileError(f"the agent was trained with normalization but its checkpoint lists no statistics file ({model_path})", model_path)
        vecnorm = load_vecnormalize(vec_path)
    return LoadedAgent(model, cfg, vecnorm, path=model_path)
