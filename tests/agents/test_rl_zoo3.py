"""The shipped hyperparameter files load in rl-zoo3 as they are (``-conf FILE``), and mean the
same agent there as in ``train.py``."""

import argparse
import glob
import inspect
import os
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("rl_zoo3")

import gymnasium as gym
import torch

import agents
import agents.policies  # noqa: F401  (registers LinearMlpPolicy with PPO, as --gym-packages agents.policies does)
import scole_gym  # noqa: F401  (registers the ids)
from agents.hyperparams import DEFAULT_HYPERPARAMS_DIR, PROJECT_SECTION

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FILES = sorted(glob.glob(os.path.join(DEFAULT_HYPERPARAMS_DIR, "*.yml")) + glob.glob(os.path.join(DEFAULT_HYPERPARAMS_DIR, "*", "*.yml")))


def _env_and_algo(path):
    name = os.path.basename(path)[: -len(".yml")]
    env, algo = name.rsplit("_", 1)
    return "scole_gym/" + env, algo


def test_every_shipped_file_is_found():
    assert len(FILES) == 10, FILES  # ppo, sac, ars (residual) for both envs; pure: orbit ppo, sac, ars and lab ars


@pytest.mark.parametrize("path", FILES, ids=lambda p: os.path.relpath(p, DEFAULT_HYPERPARAMS_DIR))
def test_shipped_file_goes_through_rl_zoo3_preprocessing(path, tmp_path, monkeypatch):
    """rl-zoo3's own reading and preprocessing of the file leave only constructor arguments of the
    algorithm, a policy_kwargs mapping SB3 builds, and the residual as the env wrapper.  (For ARS
    rl-zoo3 builds sb3-contrib's ARS, of which train.py's BatchedARS is a subclass.)"""
    from rl_zoo3 import ALGOS as ZOO_ALGOS
    from rl_zoo3.exp_manager import ExperimentManager

    monkeypatch.chdir(ROOT)  # rl-zoo3 imports agents.residual.ResidualWrapper by name
    env_id, algo = _env_and_algo(path)
    em = ExperimentManager(argparse.Namespace(), algo, env_id, str(tmp_path), config=path, verbose=0)
    hp, _ = em.read_hyperparameters()
    kwargs, wrapper, callbacks, vec_wrapper = em._preprocess_hyperparams(hp)
    cls = ZOO_ALGOS[algo]
    assert issubclass(agents.algo_class(algo), cls)
    allowed = set(inspect.signature(cls.__init__).parameters)
    assert set(kwargs) <= allowed, sorted(set(kwargs) - allowed)
    assert callbacks == [] and vec_wrapper is None
    # the same agent as train.py's: env kwargs, normalization, residual base and scale
    ours = agents.load_hyperparams(env_id, algo, path)
    assert em.env_kwargs == ours["env_kwargs"]
    if ours["normalize"]:
        norm = dict(em.normalize_kwargs)
        assert norm.pop("gamma") == ours["gamma"] and norm == ours["normalize"]
    else:
        assert not em.normalize
    env = wrapper(gym.make(env_id, **em.env_kwargs))
    assert isinstance(env, agents.ResidualWrapper)
    base = ours["residual"]["base"]
    assert (getattr(env.base, "name", None) == base) if base else isinstance(env.base, agents.residual.ZeroController)
    assert float(env.scale[0]) == pytest.approx(ours["residual"]["scale"], rel=1e-6)
    # the algorithm builds with these arguments (a small replay buffer, for speed; on one copy, a
    # rollout of n_steps, so the minibatch is at most that)
    from stable_baselines3.common.vec_env import DummyVecEnv

    small = {**kwargs, "buffer_size": 1000} if "buffer_size" in kwargs else dict(kwargs)
    if "n_steps" in small and "batch_size" in small:
        small["batch_size"] = min(small["batch_size"], small["n_steps"])
    model = cls(env=DummyVecEnv([lambda: env]), device="cpu", **small)
    act = (ours.get("policy_kwargs") or {}).get("activation_fn")
    if act is not None:  # rl-zoo3's nn.Tanh is the activation train.py's "tanh" names
        assert act == "tanh" and any(isinstance(m, torch.nn.Tanh) for m in model.policy.modules())
    # the project's own keys are in a section that rl-zoo3 does not read
    doc = yaml.safe_load(open(path))
    assert set(doc) == {env_id, PROJECT_SECTION}
    assert not {"residual", "eval", "save_replay_buffer", "checkpoint_every"} & set(doc[env_id])


def test_rl_zoo3_trains_on_the_shipped_default_file(tmp_path):
    """``python -m rl_zoo3.train ... -conf agents/hyperparams/OrbitSlew-v0_ppo.yml`` (a few hundred
    steps, one env) trains the residual agent and saves it."""
    path = os.path.join(DEFAULT_HYPERPARAMS_DIR, "OrbitSlew-v0_ppo.yml")
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "scole_gym/OrbitSlew-v0",
           "--gym-packages", "scole_gym", "-conf", path, "-n", "128", "--eval-freq", "-1",
           "--hyperparams", "n_envs:1", "n_steps:64", "batch_size:64", "n_epochs:1", "-f", str(tmp_path), "--seed", "0"]
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    run_dirs = glob.glob(os.path.join(str(tmp_path), "ppo", "scole_gym-OrbitSlew-v0_*"))
    assert len(run_dirs) == 1
    run = run_dirs[0]
    assert os.path.isfile(os.path.join(run, "scole_gym-OrbitSlew-v0.zip"))
    assert os.path.isfile(os.path.join(run, "scole_gym-OrbitSlew-v0", "vecnormalize.pkl"))
    saved = open(os.path.join(run, "scole_gym-OrbitSlew-v0", "config.yml")).read()  # rl-zoo3's record of what it used
    assert "agents.residual.ResidualWrapper" in saved and "time-optimal" in saved
