"""Every shipped PPO and SAC hyperparameter file trains through train.py (a short run: a few
thousand steps on 2 copies of a 4-mode model flying 4 s records, the file's settings otherwise),
loads with ``agents.load`` and evaluates on the bare id (the agent brings the env options it
needs, these two included).  Those 2,000 steps are fewer than any SAC file's ``learning_starts``:
each SAC file also trains with a small ``learning_starts``, and takes gradient steps."""

import glob
import math
import os

import gymnasium as gym
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

import agents
import train
from scole_gym.evaluation import evaluate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# (the student's file is not here: its fit needs the teacher's dataset of its 64-maneuver library, the
# data of 4 s records on 4 modes being another; tests/agents/test_student.py checks the file and trains
# a small student through train.py)
FILES = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "agents", "hyperparams", "**", "*.yml"), recursive=True)
               if p.endswith(("_ppo.yml", "_sac.yml")) and os.sep + "student" + os.sep not in p)


def test_the_files_are_found():
    assert "agents/hyperparams/scratch/OrbitSlew-v0_ppo.yml" in FILES and len(FILES) >= 7


@pytest.mark.parametrize("path", FILES)
def test_a_shipped_file_trains_loads_and_evaluates_on_the_bare_id(path, tmp_path):
    algo = path.rsplit("_", 1)[1][:-4]
    with open(os.path.join(ROOT, path)) as f:
        env_id = next(k for k in yaml.safe_load(f) if k != "train.py")
    out = str(tmp_path / "run")
    train.run(["--algo", algo, "--env", env_id, "--hyperparams", os.path.join(ROOT, path), "--out", out, "--timesteps", "2000", "--n-envs", "2",
               "--env-kwargs", '{"n_modes": 4, "max_time_s": 4.0}', "--eval-every", "100000000", "--eval-episodes", "1",
               "--final-episodes", "1", "--no-progress", "--no-plots", "--no-baselines",
               "--verbose", "0"])
    agent = agents.load(out)
    assert agent.algo == algo
    res = evaluate(agent, env_id, episodes=1, seed=3, progress=False)
    assert agent.env_kwargs["n_modes"] == 4 and agent.env_kwargs["max_time_s"] == 4.0
    for key, value in agent.env_options.items():
        assert res.env_kwargs[key] == value
    ep = res.episodes[0]
    dt = gym.make(env_id, **agent.env_kwargs).unwrapped.task.dt
    assert math.isfinite(ep["return"]) and ep["n_steps"] == round(4.0 / dt)  # the agent's 4 s record (fixed length)


SAC_FILES = [p for p in FILES if p.endswith("_sac.yml")]


def test_the_sac_files_are_found():
    assert "agents/hyperparams/OrbitSlew-v0_sac.yml" in SAC_FILES and len(SAC_FILES) >= 2


@pytest.fixture(scope="module")
def parameter_watch():
    from stable_baselines3.common.callbacks import BaseCallback
    from torch.nn.utils import parameters_to_vector

    class ParameterWatch(BaseCallback):
        """The actor's and the critic's parameters at the start and the end of the training, and
        SB3's count of gradient steps."""

        def _params(self):
            return {part: parameters_to_vector(getattr(self.model, part).parameters()).detach().clone() for part in ("actor", "critic")}

        def _on_training_start(self):
            self.before = self._params()

        def _on_step(self):
            return True

        def _on_training_end(self):
            self.after, self.n_updates = self._params(), self.model._n_updates

    return ParameterWatch


@pytest.mark.parametrize("path", SAC_FILES)
def test_a_shipped_sac_file_takes_gradient_steps_through_train_py(path, tmp_path, parameter_watch):
    """The file through train.py with ``learning_starts`` 100 (and a critic warm-up, where it has
    one, ending at 200 steps) for 400 steps: SB3 takes gradient steps, the actor and the critic
    move, and the saved agent holds the trained actor."""
    import torch
    from torch.nn.utils import parameters_to_vector

    with open(os.path.join(ROOT, path)) as f:
        doc = yaml.safe_load(f)
    env_id = next(k for k in doc if k != "train.py")
    doc[env_id].update(learning_starts=100, batch_size=64, buffer_size=1000)  # the file's settings otherwise
    if doc.get("train.py", {}).get("critic_warmup"):
        doc["train.py"]["critic_warmup"] = 200
    hp = tmp_path / os.path.basename(path)
    hp.write_text(yaml.safe_dump(doc))
    out = str(tmp_path / "run")
    watch = parameter_watch()
    res = train.run(["--algo", "sac", "--env", env_id, "--hyperparams", str(hp), "--out", out, "--timesteps", "400", "--n-envs", "2",
                     "--env-kwargs", '{"n_modes": 4, "max_time_s": 4.0}', "--eval-every", "100000000", "--eval-episodes", "1",
                     "--final-episodes", "1", "--final-dynamics", "perturbation", "--no-progress", "--no-plots", "--no-baselines",
                     "--verbose", "0"], callbacks=[watch])
    assert res["num_timesteps"] >= 400
    assert watch.n_updates > 0  # SB3's count of gradient steps
    for part in ("actor", "critic"):
        assert not torch.equal(watch.before[part], watch.after[part]), part
    saved = agents.load(out)
    assert saved.model._n_updates == watch.n_updates  # the saved model is the trained one, its count too
    assert torch.equal(parameters_to_vector(saved.model.actor.parameters()).detach(), watch.after["actor"])
