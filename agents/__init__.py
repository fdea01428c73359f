"""Learned controllers for the SCOLE slew environments: stable-baselines3 PPO and SAC, and
sb3-contrib's ARS (:class:`agents.ars.BatchedARS`, the ``contrib`` extra; a linear policy).

The default agent is *residual*: a bounded correction added to a stabilizing classical controller
(the shipped files: ``baselines.TimeOptimal``), because a plain policy on the double-integrator
attitude drifts.  A "pure" agent (no ``env_wrapper``) acts on the env's action directly.
In code::

    cfg = agents.RunConfig.load("scole_gym/OrbitSlew-v0", "ppo")       # agents/hyperparams/*.yml, validated
    venv = agents.make_vec_env("scole_gym/OrbitSlew-v0", cfg, seed=0)    # ResidualWrapper, VecNormalize
    model = agents.make_agent("ppo", venv, cfg, seed=0, tensorboard_log=None)  # (a flat set works too)
    hp = cfg.hyperparams()                                               # its flat set (agents.load_hyperparams too)
    model.learn(10_000)
    agent = agents.load("runs/OrbitSlew-v0_ppo_0")                        # run dir or model .zip
    agents.RunDirectory("runs/OrbitSlew-v0_ppo_0").latest_checkpoint()    # its files

A whole training run, as ``python train.py`` does it: :func:`agents.training.train_run`.
From the command line: ``python train.py`` (``docs/training.md``).
"""

from .config import RunConfig
from .factory import algo_class, make_agent, make_env, make_vec_env
from .hyperparams import (
    ALGOS,
    env_name,
    hyperparams_path,
    load_hyperparams,
    resolve_env_id,
    validate_hyperparams,
)
from .inference import LoadedAgent, load
from .persistence import AgentFileError, CorruptFileError, MissingFileError
from .residual import BASES, ResidualWrapper, make_base
from .rundir import RunDirectory

__all__ = [
    "ALGOS",
    "BASES",
    "AgentFileError",
    "CorruptFileError",
    "LoadedAgent",
    "MissingFileError",
    "ResidualWrapper",
    "RunConfig",
    "RunDirectory",
    "algo_class",
    "env_name",
    "hyperparams_path",
    "load",
    "load_hyperparams",
    "make_agent",
    "make_base",
    "make_env",
    "make_vec_env",
    "resolve_env_id",
    "validate_hyperparams",
]
