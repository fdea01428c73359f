"""TorchRL's readers of a vector env's info, run in a process of their own by
tests/envs/test_info_form.py (``python -m tests.envs.torchrl_probe``), because
``import torchrl`` sets the process's multiprocessing start method to spawn, which would change
every later test of a pytest process.  Prints one JSON line (the last) of what it found:

* ``gym_env``: TorchRL's ``GymEnv("scole_gym:scole_gym/OrbitSlew-v0", num_envs=4)`` (its own
  ``AsyncVectorEnv``; the ``scole_gym:`` prefix imports the package in its spawned workers, which
  Gymnasium >= 1.0 does not do for a bare id), reset and a rollout of a few steps; and the same
  for :class:`NestedInfo`, a minimal env whose info holds one nested dict, and for the same env
  with a flat info, so that a failure can be told to be TorchRL's with any nested info, not the
  env's.
* ``flat``: TorchRL's ``GymWrapper`` around a ``SyncVectorEnv`` (same-step autoreset, which
  TorchRL requires) of the orbit env with its info flattened (``maneuver.axis`` ...): every
  leaf read, with its shape.
"""

import json
import traceback

import gymnasium as gym
import numpy as np

ENV_ID = "scole_gym/OrbitSlew-v0"
NESTED_ID = "InfoFormNested-v0"
#: this module, as the spawned workers of TorchRL's AsyncVectorEnv import it (registering NESTED_ID)
MODULE = "tests.envs.torchrl_probe"
N_ENVS = 4
STEPS = 3


class NestedInfo(gym.Env):
    """The smallest env whose info holds a nested dict of arrays."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, nested=True, **kwargs):  # (TorchRL's GymEnv passes frameskip=1)
        super().__init__()
        self.nested = nested

    def _info(self):
        axis = np.ones(3)
        return {"m": {"axis": axis} if self.nested else axis, "t": np.float64(0.5)}

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), self._info()

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, False, self._info()


if NESTED_ID not in gym.registry:
    gym.register(NESTED_ID, entry_point=NestedInfo)


def flatten(info, prefix=""):
    """``{"maneuver": {"axis": a}}`` -> ``{"maneuver.axis": a}``."""
    out = {}
    for key, val in info.items():
        if isinstance(val, dict):
            out.update(flatten(val, f"{prefix}{key}."))
        else:
            out[prefix + key] = val
    return out


class FlatInfo(gym.Wrapper):
    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, flatten(info)

    def step(self, action):
        *out, info = self.env.step(action)
        return (*out, flatten(info))


def _rollout(make):
    """``{"ok": True, "batch": [...], "leaves": {key: shape}}`` of a reset and a rollout of the env
    ``make()`` gives, or ``{"ok": False, "error": "Type: message"}``."""
    try:
        env = make()
        env.reset()
        td = env.rollout(STEPS)
        leaves = {"/".join(k if isinstance(k, tuple) else (k,)): list(td.get(k).shape)
                  for k in td.keys(True, True)}
        env.close()
        return {"ok": True, "batch": list(td.batch_size), "leaves": leaves}
    except Exception as exc:  # noqa: BLE001 (reported to the test, which judges it)
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc()[-3000:]}


def gym_env():
    from torchrl.envs import GymEnv

    return {
        "scole": _rollout(lambda: GymEnv(f"scole_gym:{ENV_ID}", num_envs=N_ENVS, n_modes=2)),
        "nested": _rollout(lambda: GymEnv(f"{MODULE}:{NESTED_ID}", num_envs=1)),
        "flat": _rollout(lambda: GymEnv(f"{MODULE}:{NESTED_ID}", num_envs=1, nested=False)),
    }


def flat():
    import scole_gym  # noqa: F401
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    venv = gym.vector.SyncVectorEnv([lambda: FlatInfo(gym.make(ENV_ID, n_modes=2)) for _ in range(N_ENVS)],
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    _, info = gym.make(ENV_ID, n_modes=2).reset(seed=0)
    env = GymWrapper(venv)
    check_env_specs(env)
    out = _rollout(lambda: env)
    out["single"] = {k: list(np.shape(v)) for k, v in flatten(info).items()}
    return out


if __name__ == "__main__":
    print(json.dumps({"gym_env": gym_env(), "flat": flat()}))
