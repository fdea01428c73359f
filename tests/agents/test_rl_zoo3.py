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
    # ppo, sac, ars (residual) for both envs; pure: orbit ppo, sac, ars and lab ars; any (the distribution): orbit ars;
    # scratch (PPO and SAC from scratch): orbit ppo, sac; medium (the challenge tier): orbit ars;
    # robust (the distribution on the +-10 % structure): orbit ars; settle (the laboratory residual
    # scored by its settling time, ars_objective, which rl-zoo3 does not read: it trains on the return): lab ars;
    # hard (the challenge tier, past_actions, which rl-zoo3 does not read: it trains without them): orbit ars;
    # student (the planner's clone, fine-tuned; the student key, which rl-zoo3 does not read): orbit ppo;
    # sensors (a residual over LQG on the sensor observation) and sensors_pure (a pure policy on it),
    # frame_stack and past_actions, which rl-zoo3 does not read: orbit ars each;
    # easy (the challenge tier): orbit ars; any_hard (the distribution on the hard tier's delays and
    # actuators, past_actions): orbit ars; hard also the laboratory's (a residual over a detuned LQR,
    # base_kwargs, past_actions and ars_objective): lab ars
    assert len(FILES) == 23, FILES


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
    env_kwargs = dict(em.env_kwargs)
    if isinstance(env_kwargs.get("maneuver"), dict):  # a distribution: a library of 2 of it (its 32 take a minute)
        env_kwargs["maneuver"] = {**env_kwargs["maneuver"], "n": 2}
    zoo_env = wrapper(gym.make(env_id, **env_kwargs))
    # over the residual, the observation transform train.py's policy observes (observation_transform)
    from scole_gym.wrappers import AsinhObservation, AsinhRoundTrip

    transform = ours["observation_transform"]
    assert type(zoo_env) is {"asinh": AsinhObservation, "linear": AsinhRoundTrip}[transform]
    env = zoo_env.env
    assert zoo_env.observation_space == agents.wrappers.transformed_space(env.observation_space, transform,
                                                                          agents.wrappers.unscaled_entries(env))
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
    model = cls(env=DummyVecEnv([lambda: zoo_env]), device="cpu", **small)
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


# -- the rl-zoo3 commands the project prints ---------------------------------------------------
#
# rl-zoo3 builds its evaluation env (EvalCallback, on by default) from --eval-env-kwargs, or else
# from --env-kwargs, never from the file's env_kwargs; so every printed command passes the file's
# env_kwargs as --eval-env-kwargs, and these tests hold each printed command to its file.

README = os.path.join(ROOT, "README.md")
TRAINING_DOC = os.path.join(ROOT, "docs", "training.md")


def _printed_commands(path):
    """Every ``python -m rl_zoo3.train ...`` command printed in ``path`` (Markdown, or a YAML
    file's comments), its backslash-continued lines joined, as an argv list."""
    import shlex

    lines = open(path).read().splitlines()
    if path.endswith(".yml"):
        lines = [ln.lstrip("#") if ln.startswith("#") else "" for ln in lines]
    commands, i = [], 0
    while i < len(lines):
        if lines[i].strip().startswith("python -m rl_zoo3.train"):
            text = lines[i].strip()
            while text.endswith("\\") and i + 1 < len(lines):
                i += 1
                text = text[:-1] + " " + lines[i].strip()
            commands.append(shlex.split(text))
        i += 1
    return commands


def _parse_command(argv):
    """The options of an rl-zoo3 command line that name the problem, parsed as rl-zoo3 parses them
    (its StoreDict for the env kwargs)."""
    from rl_zoo3.utils import StoreDict

    assert argv[:3] == ["python", "-m", "rl_zoo3.train"], argv
    p = argparse.ArgumentParser()
    p.add_argument("--algo")
    p.add_argument("--env")
    p.add_argument("--gym-packages", nargs="+", default=[])
    p.add_argument("-conf", "--conf-file")
    p.add_argument("--env-kwargs", nargs="+", action=StoreDict)
    p.add_argument("--eval-env-kwargs", nargs="+", action=StoreDict)
    args, rest = p.parse_known_args(argv[3:])
    assert rest == [], rest
    return args


def _file_section(path):
    doc = yaml.safe_load(open(path))
    (env_id,) = set(doc) - {PROJECT_SECTION}
    return env_id, doc[env_id]


def _check_command(argv):
    """The command trains the file it names, on its env and algorithm, and evaluates on the
    problem the file trains on (the file's env_kwargs as --eval-env-kwargs)."""
    args = _parse_command(argv)
    path = os.path.join(ROOT, args.conf_file)
    assert path in FILES, args.conf_file
    env_id, section = _file_section(path)
    assert (args.env, args.algo) == _env_and_algo(path) == (env_id, args.algo)
    assert "scole_gym" in args.gym_packages
    if section.get("policy") == "LinearMlpPolicy":
        assert "agents.policies" in args.gym_packages
    assert args.env_kwargs is None  # it would replace the file's env_kwargs
    assert args.eval_env_kwargs == section["env_kwargs"], (args.conf_file, args.eval_env_kwargs, section["env_kwargs"])
    return path


@pytest.mark.parametrize("doc", [README, TRAINING_DOC], ids=os.path.basename)
def test_documented_rl_zoo3_commands_evaluate_on_the_files_problem(doc):
    commands = _printed_commands(doc)
    assert commands, f"{doc} prints no rl-zoo3 command"
    for argv in commands:
        _check_command(argv)


@pytest.mark.parametrize("path", FILES, ids=lambda p: os.path.relpath(p, DEFAULT_HYPERPARAMS_DIR))
def test_every_shipped_file_prints_its_rl_zoo3_command(path):
    """Each file's header prints the rl-zoo3 command that trains it, evaluation on its problem."""
    assert path in [_check_command(argv) for argv in _printed_commands(path)], f"{path} prints no rl-zoo3 command for itself"


def test_readme_rl_zoo3_command_runs_with_evaluation(tmp_path):
    """The README's rl-zoo3 command, as printed, with a small budget and rl-zoo3's evaluation on
    (every 2000 steps, one episode): it exits 0 and rl-zoo3's EvalCallback has evaluated."""
    (argv,) = [c for c in _printed_commands(README) if "agents/hyperparams/OrbitSlew-v0_ppo.yml" in c]
    cmd = [sys.executable] + argv[1:] + ["-n", "4000", "--eval-freq", "2000", "--eval-episodes", "1",
                                         "-f", str(tmp_path), "--seed", "0"]
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (run,) = glob.glob(os.path.join(str(tmp_path), "ppo", "scole_gym-OrbitSlew-v0_*"))
    import numpy as np

    evals = np.load(os.path.join(run, "evaluations.npz"))
    assert len(evals["timesteps"]) >= 1 and evals["results"].shape[1] == 1
    assert os.path.isfile(os.path.join(run, "best_model.zip"))


def test_residual_base_on_the_wrong_env_says_how_to_fix_it_for_rl_zoo3():
    """A base that needs an env option the env lacks (rl-zoo3's evaluation env without
    --eval-env-kwargs) names the bad value, the one allowed, and the rl-zoo3 fix."""
    env = gym.make("scole_gym/OrbitSlew-v0")  # reference "bang-bang"
    with pytest.raises(ValueError) as err:
        agents.ResidualWrapper(env, "time-optimal", scale=0.02)
    msg = str(err.value)
    assert "reference='bang-bang'" in msg and "reference='none'" in msg
    assert "--eval-env-kwargs" in msg and "reference:\"'none'\"" in msg
    env = gym.make("scole_gym/OrbitSlew-v0", reference="none")
    with pytest.raises(ValueError) as err:
        agents.ResidualWrapper(env, "tracking-lqr", scale=0.02)
    msg = str(err.value)
    assert "reference='none'" in msg and "reference='bang-bang'" in msg and "reference:\"'bang-bang'\"" in msg
