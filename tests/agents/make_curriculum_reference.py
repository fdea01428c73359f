"""Makes ``tests/agents/curriculum_reference.json``, and holds the runs it records, which
``tests/agents/test_curriculum_training.py`` repeats with the callback.

Run it on main's tree, where the curriculum was the env option ``env_kwargs["curriculum"]`` and
each env counted its copies' steps itself (:func:`hyperparams` with ``old=True``)::

    git worktree add --detach /tmp/wt-main-ref main
    cd /tmp/wt-main-ref && PYTHONPATH=/tmp/wt-main-ref OMP_NUM_THREADS=1 \\
        python /path/to/this/tree/tests/agents/make_curriculum_reference.py /path/to/this/tree/tests/agents/curriculum_reference.json
    git worktree remove /tmp/wt-main-ref

The runs (each function's ``old=False`` is the callback, :class:`agents.callbacks.CurriculumCallback`):

* :func:`drive_fixed`: a ``DummyVecEnv`` of 2 (continuous schedule of the band and the initial
  fraction) and a ``BatchedVecEnv`` of 3 (staged) stepped with a fixed sequence of actions
  (numpy, seeded), in the calls an on-policy algorithm makes (rollouts of 32 steps): no torch;
* :func:`run_ppo`: tiny PPO runs on the same two envs (the first under ``VecNormalize``);
* :func:`run_ars`: a tiny ``BatchedARS`` run (8 copies) whose near-zero candidates (zero policy,
  ``delta_std`` 1e-12) fly the free plant, so that the copies' episodes end where the env's
  numpy arithmetic says, some at their first step (settled in the loose band), some at the
  record's end: an iteration's copies take different numbers of steps; in one ``learn`` call,
  and in one call an iteration as ``benchmarks/learnability.py`` trains.
"""

import hashlib
import json
import sys
import types

import numpy as np

ENV_ID = "scole_gym/OrbitSlew-v0"
KW = {"maneuver": "hold", "n_modes": 3, "max_time_s": 1.0, "randomize": {"initial": 1.0}}
CASES = {
    "dummy": dict(vec_env="dummy", n_envs=2, normalize=True, curriculum={"tolerance_deg": 1.0, "initial": 0.25, "steps": 80}),
    "batched": dict(vec_env="batched", n_envs=3, normalize=False,
                    curriculum={"tolerance_deg": 0.5, "initial": 0.5, "steps": 60, "stages": 3}),
}
N_STEPS, ROLLOUTS, SEED = 32, 3, 5
#: the fixed actions' amplitude (of the env's [-1, 1] action) and their generator's seed
ACTION_AMPLITUDE, ACTION_SEED = 0.05, 2026
ARS_CURRICULUM = {"tolerance_deg": 0.2, "initial": 0.5, "steps": 300}
ARS_HP = {"policy": "LinearPolicy", "n_timesteps": 1, "n_delta": 2, "n_top": 1, "n_eval_episodes": 2, "learning_rate": 0.02,
          "delta_std": 1e-12, "zero_policy": True}
ARS_TIMESTEPS = 400  # (the live copies' steps: about 8 iterations of up to 20 batch steps)


def hyperparams(algo, base, curriculum, old):
    """The validated set: the curriculum as the env option (``old``, main's) or the ``train.py`` key."""
    from agents.hyperparams import validate_hyperparams

    kw = dict(KW, curriculum=curriculum) if old else dict(KW)
    return validate_hyperparams({**base, "env_kwargs": kw, **({} if old else {"curriculum": curriculum})}, algo)


def _ppo_hp(name, old):
    c = CASES[name]
    return hyperparams("ppo", {"n_timesteps": 1, "n_steps": N_STEPS, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]},
                               "n_envs": c["n_envs"], "vec_env": c["vec_env"], "normalize": c["normalize"]}, c["curriculum"], old)


def fixed_actions(name):
    """The (steps, copies, 5) float32 actions of :func:`drive_fixed`: uniform in +-ACTION_AMPLITUDE."""
    rng = np.random.default_rng(ACTION_SEED)
    return (ACTION_AMPLITUDE * rng.uniform(-1.0, 1.0, size=(N_STEPS * ROLLOUTS, CASES[name]["n_envs"], 5))).astype(np.float32)


def _bands(venv):
    return [float(t) for t in venv.get_attr("tolerance_deg")] + [float(f) for f in venv.get_attr("initial_fraction")]


def _info_bands(infos):
    return [float(i["tolerance_deg"]) if "tolerance_deg" in i else None for i in infos]


def drive_fixed(name, old):
    """Step case ``name``'s env (no VecNormalize) with :func:`fixed_actions` in an on-policy
    algorithm's calls: every step's rewards, dones, infos' band and every copy's band and
    fraction (``attr``; its first row after the first reset)."""
    from agents.factory import make_vec_env

    hp = _ppo_hp(name, old)
    venv = make_vec_env(ENV_ID, hp, seed=SEED, normalize=False)
    cb = model = None
    if not old:
        from agents.callbacks import CurriculumCallback

        model = types.SimpleNamespace(num_timesteps=0, n_envs=venv.num_envs, logger=None, get_env=lambda: venv)
        cb = CurriculumCallback(hp["curriculum"], model, randomize=KW["randomize"])
        cb.init_callback(model)
    venv.reset()
    out = {"rewards": [], "dones": [], "bands": [], "attr": [_bands(venv)]}
    if cb is not None:
        cb.on_training_start({}, {})
    for t, act in enumerate(fixed_actions(name)):
        if cb is not None and t % N_STEPS == 0:
            cb.on_rollout_start()
        _, rewards, dones, infos = venv.step(act)
        if cb is not None:
            model.num_timesteps += venv.num_envs
            cb.on_step()
            if (t + 1) % N_STEPS == 0:
                cb.on_rollout_end()
        out["rewards"].append([float(r) for r in rewards])
        out["dones"].append([bool(d) for d in dones])
        out["bands"].append(_info_bands(infos))
        out["attr"].append(_bands(venv))
    return out


def _recorder():
    from stable_baselines3.common.callbacks import BaseCallback

    class Record(BaseCallback):
        """Every step's rewards and infos' band (where the algorithm passes them), every copy's band
        and fraction, the model's step count; the bands at each rollout's start."""

        def __init__(self):
            super().__init__()
            self.rec = {"rewards": [], "bands": [], "attr": [], "num_timesteps": [], "rollout_start": []}

        def _on_rollout_start(self):
            self.rec["rollout_start"].append(_bands(self.training_env))

        def _on_step(self):
            if "rewards" in self.locals:
                self.rec["rewards"].append([float(r) for r in self.locals["rewards"]])
                self.rec["bands"].append(_info_bands(self.locals["infos"]))
            self.rec["attr"].append(_bands(self.training_env))
            self.rec["num_timesteps"].append(int(self.model.num_timesteps))
            return True

    return Record()


def _learn(algo, hp, timesteps, old, chunked=False):
    import torch

    from agents.factory import make_agent, make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(ENV_ID, hp, seed=SEED)
    model = make_agent(algo, venv, hp, seed=SEED)
    rec = _recorder()
    cbs = [rec]
    if not old:
        from agents.callbacks import CurriculumCallback

        cbs.insert(0, CurriculumCallback(hp["curriculum"], model, randomize=KW["randomize"]))
    if chunked:  # benchmarks/learnability.py's ARS: one iteration a call, the same callbacks
        while model.num_timesteps < timesteps:
            model.learn(1, reset_num_timesteps=False, callback=cbs)
    else:
        model.learn(timesteps, callback=cbs)
    params = [p.detach().numpy().astype(np.float64).ravel().tolist() for p in model.policy.parameters()]
    raw = b"".join(p.detach().numpy().tobytes() for p in model.policy.parameters())
    return {**rec.rec, "params": params, "params_sha256": hashlib.sha256(raw).hexdigest(), "final_num_timesteps": int(model.num_timesteps)}


def run_ppo(name, old):
    """A tiny PPO run of case ``name`` (3 rollouts of 32 steps of each copy)."""
    return _learn("ppo", _ppo_hp(name, old), N_STEPS * CASES[name]["n_envs"] * ROLLOUTS, old)


def run_ars(old, chunked=False):
    """A tiny BatchedARS run with :data:`ARS_CURRICULUM` (no rewards: ARS passes no locals);
    ``chunked``: in ``learn(1, reset_num_timesteps=False)`` calls, as benchmarks/learnability.py
    trains its ``ars-*`` rows."""
    out = _learn("ars", hyperparams("ars", ARS_HP, ARS_CURRICULUM, old), ARS_TIMESTEPS, old, chunked)
    del out["rewards"], out["bands"]
    return out


def main(path):
    import subprocess

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    ref = {"_made_by": f"tests/agents/make_curriculum_reference.py on main {commit}, the curriculum given as the env option "
                       "env_kwargs['curriculum'] (no callback): the env counted each copy's steps itself",
           "fixed": {name: drive_fixed(name, old=True) for name in CASES},
           "ppo": {name: run_ppo(name, old=True) for name in CASES},
           "ars": run_ars(old=True), "ars_chunked": run_ars(old=True, chunked=True)}
    with open(path, "w") as f:
        json.dump(ref, f)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
