"""What benchmarks/learnability.py builds for each row, without training it: the arguments of
every constructor its trainers call (the batched env, the return normalization, the shaping,
the PPO / SAC / ARS model, the behaviour cloning, the curriculum's callback) and the controller and options of its
evaluation, captured with those replaced by stand-ins (:func:`capture_row`).
tests/test_learnability_rows.py holds them to tests/data/learnability_rows.json, written by
``PYTHONPATH=<tree> python tests/learnability_capture.py OUT.json`` from the study as of 0a4f338
(its rows' private settings, before they went through :class:`agents.config.RunConfig`), every
value tagged with its type (:func:`describe`) and the record stamped with the commit it ran on
(``commit``; the test refuses a record made from another)."""

import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import learnability  # noqa: E402


#: the scalar types recorded by name (bool before int: a bool is an int)
SCALARS = (("None", type(None)), ("bool", bool), ("int", int), ("float", float), ("str", str))


def describe(value):
    """``value`` as JSON with its type beside it (1, 1.0 and True, a tuple and a list apart):
    a scalar ``{"int": 1}``, ``{"list": [...]}`` / ``{"tuple": [...]}``, a mapping
    ``{"dict": {...}}`` (sorted), classes and functions by name, other objects by type."""
    if isinstance(value, dict):
        return {"dict": {str(k): describe(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}}
    if isinstance(value, (list, tuple)):
        return {type(value).__name__ if type(value) in (list, tuple) else "list": [describe(v) for v in value]}
    if isinstance(value, type) or callable(value):
        return f"<{getattr(value, '__name__', type(value).__name__)}>"
    for name, cls in SCALARS:
        if isinstance(value, cls):
            return {name: value}
    return f"<{type(value).__name__}>"


def describe_callback(callback):
    """A learn's ``callback``: its class, a list's callbacks, a critic warm-up's steps."""
    if callback is None:
        return None
    if isinstance(callback, _Dummy):  # a stand-in (the curriculum's callback): the class it stands for
        return {"class": callback.name}
    out = {"class": type(callback).__name__}
    if hasattr(callback, "callbacks"):
        out["callbacks"] = [describe_callback(c) for c in callback.callbacks]
    if type(callback).__name__ == "CriticWarmup":
        out["steps"] = describe(callback.steps)
    return out


#: what the record holds of a row's evaluated controller (learnability._Policy)
CONTROLLER_ATTRIBUTES = ("_predict", "_t", "base", "base_name", "scale")


class _Recorder:
    """A stand-in constructor that records ``(call, args, kwargs)`` and returns a stand-in object."""

    def __init__(self, calls, name, real=None):
        self.calls, self.name, self.real = calls, name, real

    def __call__(self, *args, **kwargs):
        self.calls.append({"call": self.name, "args": describe(list(args)), "kwargs": describe(kwargs)})
        return _Dummy(self.calls, self.name)

    def n_envs_for(self, n_delta, n_eval_episodes):
        return self.real.n_envs_for(n_delta, n_eval_episodes)


class _Dummy:
    """A stand-in env or model: ``learn`` trains nothing, ``predict`` acts 0, attributes set are recorded."""

    num_timesteps = 0

    def __init__(self, calls, name):
        object.__setattr__(self, "calls", calls)
        object.__setattr__(self, "name", name)

    def __setattr__(self, key, value):
        self.calls.append({"call": f"{self.name}.{key}", "args": describe([value]), "kwargs": {}})

    def seed(self, seed):
        return None

    def learn(self, *args, callback=None, **kwargs):
        self.calls.append({"call": f"{self.name}.learn", "args": describe(list(args)), "kwargs": describe(kwargs),
                           "callback": describe_callback(callback)})
        return self

    def predict(self, observation, deterministic=True):
        return observation[..., :5] * 0, None


class _Result:
    episodes = [{"settling_time_s": 1.0, "final_pointing_error_deg": 0.0}, {"settling_time_s": 2.0, "final_pointing_error_deg": 0.0}]
    summary = {"return": 0.0}


def capture_row(name, monkeypatch):
    """The constructor calls of row ``name`` (a list of ``{call, args, kwargs}``, the evaluations'
    controller and options last); ``monkeypatch`` is pytest's (or any object with its
    ``setattr(obj, name, value)``)."""
    import stable_baselines3
    import stable_baselines3.common.vec_env as vec_env

    import agents.ars
    import agents.batched
    import agents.callbacks
    import agents.policies  # noqa: F401  (it registers its policies with the real PPO and SAC)
    import agents.shaping
    import scole_gym.evaluation

    calls = []

    def evaluate(controller, env_id, **kwargs):
        # the controller by what it acts with (its policy, transform, authority and base: None
        # before the evaluation's for_env), not by how it holds them (a ResidualPipeline since 68d3092)
        held = {k: getattr(controller, k) for k in CONTROLLER_ATTRIBUTES}
        calls.append({"call": "evaluate", "args": [env_id, describe(held)], "kwargs": describe(kwargs)})
        return _Result()

    def clone(model, teacher, kw, transform):
        calls.append({"call": "behaviour_clone", "args": describe([teacher, kw, transform]), "kwargs": {}})

    for obj, attr in ((agents.batched, "BatchedVecEnv"), (agents.shaping, "PotentialShaping"), (vec_env, "VecNormalize"),
                      (stable_baselines3, "PPO"), (stable_baselines3, "SAC"), (agents.callbacks, "CurriculumCallback")):
        monkeypatch.setattr(obj, attr, _Recorder(calls, attr))
    monkeypatch.setattr(agents.ars, "BatchedARS", _Recorder(calls, "BatchedARS", real=agents.ars.BatchedARS))
    monkeypatch.setattr(scole_gym.evaluation, "evaluate", evaluate)
    monkeypatch.setattr(learnability, "_behaviour_clone", clone)
    learnability.run_row(name, 0, 0.0, ["nonlinear"], episodes=2, progress=False)
    return calls


class _Patch:
    """A minimal ``monkeypatch`` for the script (never undone: the process ends)."""

    def setattr(self, obj, name, value):
        setattr(obj, name, value)


def source_commit():
    """``git rev-parse HEAD`` of the tree the study is imported from (the code a record is made from)."""
    return subprocess.run(["git", "-C", os.path.dirname(os.path.abspath(learnability.__file__)), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()


if __name__ == "__main__":
    rows = {name: capture_row(name, _Patch()) for name in learnability.ROWS}
    with open(sys.argv[1], "w") as f:
        json.dump({"commit": source_commit(), "rows": rows}, f, indent=1, sort_keys=True)
