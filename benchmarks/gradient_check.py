"""Do the learners' first updates point uphill?  Their gradient estimates at the zero policy
against the gradient of the return.

    python benchmarks/gradient_check.py --out docs/results/gradient_check

Every from-scratch run of the learnability study (``benchmarks/learnability.py``) starts at
the same policy: the linear feedback ``a = clip(W x + b, -1, 1)`` with ``W = 0, b = 0`` (x the
observation in tolerances, 10 % authority; nothing added to the env's bang-bang reference).
This script measures, at that policy, on ``scole_gym/OrbitSlew-v0`` roll20 with randomized
initial deviations (perturbation dynamics):

* ``reference``: the gradient of the expected episode return (the whole 53 s record,
  undiscounted) with respect to ``theta = [W | b]`` (5 x 29), smoothed at the exploration's
  scale: antithetic finite differences on ``--directions`` random directions of standard
  deviation ``--sigma`` per entry, each pair flown from the same ``--episodes`` initial states
  (common random numbers).  Its two halves give its own consistency (the cosine of the
  directions of two independent half-estimates);
* ``ars``: one ARS update (16 directions, the best 8 kept, 4 episodes each: the shipped
  settings), ``--repeats`` independent draws;
* ``ppo``: PPO's policy gradient at ratio 1 (advantage-weighted log-likelihood, advantages
  normalized over the batch) of one update's rollout (256 copies x 64 steps, gSDE held over the
  rollout with the same standard deviation per gain entry, ``agents.policies.LinearActorPolicy``)
  after its critic alone has been trained on ``--ppo-warmup`` steps of the zero policy, and the
  mean of ``--repeats`` such rollouts; the same for whole-episode rollouts (64 copies x 1,060
  steps, gamma 0.999, lambda 0.99: ``ppo-mc``);
* ``sac``: SAC's actor gradient (``alpha log pi - min Q`` by reparameterization, alpha 1e-4) on
  a batch of 256 replayed transitions, and on ``--repeats`` x 256, after its critics alone have
  been trained on ``--sac-warmup`` steps of the zero policy's gSDE transitions (16 copies, 8
  gradient steps after each of their steps from step 100;
  ``agents.policies.LinearActorSACPolicy``).

Reported: the cosine of each estimate with the reference (1 = uphill exactly, 0 = no
information, < 0 downhill), mean and standard deviation over the repeats, the cosine of the mean
of the repeats, and the cosine of that mean's signs (the direction of Adam's first steps, which
move every parameter by about the learning rate whatever its gradient's size; for the reference
row, the signs of the reference itself), in ``gradient_check.csv`` and ``gradient_check.md``
under ``--out``, with the estimates in ``gradient_check.npz``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time

import numpy as np

ENV_ID = "scole_gym/OrbitSlew-v0"
KW = {"maneuver": "roll20", "randomize": {"initial": 1.0}, "terminate_on_settle": False}
SCALE = 0.1
N_ACT, N_OBS = 5, 28


def _cos(a, b):
    a, b = np.ravel(a), np.ravel(b)
    return float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300))


def episode_returns(thetas, seeds):
    """Undiscounted returns of whole records, copy i flying ``thetas[i]`` (5 x 29) from the
    initial state of ``seeds[i]``."""
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv(ENV_ID, len(thetas), KW, residual={"base": None, "scale": SCALE}, observation_transform="linear")
    venv._seeds = [int(s) for s in seeds]
    obs = venv.reset().astype(np.float64)
    W, b = thetas[:, :, :N_OBS], thetas[:, :, N_OBS]
    ret = np.zeros(len(thetas))
    alive = np.ones(len(thetas), dtype=bool)
    while alive.any():
        act = np.clip(np.einsum("nij,nj->ni", W, obs) + b, -1.0, 1.0).astype(np.float32)
        obs, reward, done, _ = venv.step(act)
        obs = obs.astype(np.float64)
        ret += np.where(alive, reward, 0.0)
        alive &= ~done
    venv.close()
    return ret


def finite_differences(rng, n_dirs, n_ep, sigma, n_top=None, chunk=512):
    """Antithetic finite differences at theta = 0: per direction ``(R+ - R-) / 2`` (mean over
    ``n_ep`` shared initial states), the directions ``delta`` (n_dirs, 5, 29) and the estimate.
    With ``n_top`` the ARS update: the best ``n_top`` directions by ``max(R+, R-)``, scaled by
    the standard deviation of their returns."""
    deltas = rng.standard_normal((n_dirs, N_ACT, N_OBS + 1))
    seeds = rng.integers(0, 2**31 - 1, size=(n_dirs, n_ep))
    plus, minus = np.zeros(n_dirs), np.zeros(n_dirs)
    per = max(1, chunk // (2 * n_ep))
    for lo in range(0, n_dirs, per):
        d = deltas[lo:lo + per]
        th = np.concatenate([np.repeat(sigma * d, n_ep, axis=0), np.repeat(-sigma * d, n_ep, axis=0)])
        s = np.concatenate([seeds[lo:lo + per].ravel(), seeds[lo:lo + per].ravel()])
        r = episode_returns(th, s).reshape(2, len(d), n_ep).mean(axis=2)
        plus[lo:lo + per], minus[lo:lo + per] = r
    diff = (plus - minus) / 2.0
    if n_top is None:
        return diff, deltas, np.einsum("i,ijk->jk", diff, deltas) / (n_dirs * sigma)
    keep = np.argsort(-np.maximum(plus, minus))[:n_top]
    spread = np.concatenate([plus[keep], minus[keep]]).std() + 1e-12
    return diff, deltas, np.einsum("i,ijk->jk", (plus - minus)[keep], deltas[keep]) / (n_top * spread)


def _theta_grad(weight_grad, bias_grad):
    return np.concatenate([weight_grad, bias_grad[:, None]], axis=1)


def ppo_estimates(seed, warmup, repeats, n_envs=256, n_steps=64, gamma=0.995, gae_lambda=0.95, log_std=-3.9):
    """PPO's policy-gradient directions (one per rollout) after ``warmup`` steps of critic-only
    training on the zero policy."""
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.batched import BatchedVecEnv
    from agents.policies import LinearActorPolicy

    venv = BatchedVecEnv(ENV_ID, n_envs, KW, residual={"base": None, "scale": SCALE}, observation_transform="asinh")
    venv.seed(seed)
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)
    model = PPO(LinearActorPolicy, venv, n_steps=n_steps, batch_size=4096, n_epochs=5, gamma=gamma, gae_lambda=gae_lambda,
                use_sde=True, sde_sample_freq=-1, seed=seed, device="cpu",
                policy_kwargs={"net_arch": {"vf": [64, 64]}, "log_std_init": log_std, "full_std": True})
    pol = model.policy
    actor = [pol.action_net.weight, pol.action_net.bias, pol.log_std]
    for p in actor:
        p.requires_grad_(False)
    grads = []

    class Record(BaseCallback):
        def _on_step(self):
            return True

        def _on_rollout_end(self):
            if self.num_timesteps <= warmup:
                return
            buf = self.model.rollout_buffer
            obs = th.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]))
            act = th.as_tensor(buf.actions.reshape(-1, buf.actions.shape[-1]))
            adv = th.as_tensor(buf.advantages.reshape(-1))
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            for p in actor:
                p.requires_grad_(True)
            with th.enable_grad():
                _, logp, _ = pol.evaluate_actions(obs, act)
                gw, gb = th.autograd.grad((adv * logp).mean(), [pol.action_net.weight, pol.action_net.bias])
            for p in actor:
                p.requires_grad_(False)
            grads.append(_theta_grad(gw.numpy().astype(np.float64), gb.numpy().astype(np.float64)))

    steps = n_envs * n_steps
    model.learn(warmup + repeats * steps + 1, callback=Record())
    assert np.count_nonzero(pol.action_net.weight.detach().numpy()) == 0, "the actor moved"
    return grads[:repeats]


def sac_estimates(seed, warmup, repeats, batch=256, log_std=-3.9, ent_coef=1e-4):
    """SAC's actor-gradient directions (one per batch of ``batch`` replayed transitions) after
    ``warmup`` steps of critic-only training on the zero policy's gSDE transitions."""
    import torch as th
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.batched import BatchedVecEnv
    from agents.policies import LinearActorSACPolicy

    venv = BatchedVecEnv(ENV_ID, 16, KW, residual={"base": None, "scale": SCALE}, observation_transform="asinh")
    venv.seed(seed)
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=0.995)
    # linear_scale 1: the features [x, 1] in tolerances, the weight [W | b]; the critics train from
    # step 100, 8 gradient steps after every step of the 16 copies (train_freq 1; the recorded
    # results were made so)
    model = SAC(LinearActorSACPolicy, venv, buffer_size=1_000_000, learning_starts=100, batch_size=batch, train_freq=1,
                gradient_steps=8, gamma=0.995, ent_coef=ent_coef, use_sde=True, use_sde_at_warmup=True, seed=seed, device="cpu",
                policy_kwargs={"net_arch": {"pi": [], "qf": [256, 256]}, "log_std_init": log_std})
    params = list(model.actor.parameters())
    for p in params:
        p.requires_grad_(False)
    model.learn(warmup)
    mu = model.actor.mu[0]
    assert np.count_nonzero(mu.weight.detach().numpy()) == 0, "the actor moved"
    for p in params:
        p.requires_grad_(True)
    grads = []
    for _ in range(repeats):
        data = model.replay_buffer.sample(batch, env=model._vec_normalize_env)
        with th.enable_grad():
            model.actor.reset_noise()
            a, logp = model.actor.action_log_prob(data.observations)
            q = th.min(th.cat(model.critic(data.observations, a), dim=1), dim=1, keepdim=True)[0]
            (gw,) = th.autograd.grad((q - ent_coef * logp.reshape(-1, 1)).mean(), [mu.weight])
        grads.append(gw.numpy().astype(np.float64))  # (5, 29): the features are [x, 1], so the weight is [W | b]
    return grads


def _row(name, what, ref, estimates):
    cos = np.array([_cos(ref, g) for g in estimates])
    mean_dir = np.mean(estimates, axis=0)
    return {"estimate": name, "what": what, "n": len(cos), "cos_mean": float(cos.mean()),
            "cos_std": float(cos.std(ddof=1)) if len(cos) > 1 else float("nan"), "cos_of_mean": _cos(ref, mean_dir),
            "cos_sign_of_mean": _cos(ref, np.sign(mean_dir))}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/gradient_check.py", description=__doc__.splitlines()[0])
    ap.add_argument("--directions", type=int, default=4096)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--sigma", type=float, default=0.02)
    ap.add_argument("--repeats", type=int, default=8)
    ap.add_argument("--ppo-warmup", type=int, default=2_000_000)
    ap.add_argument("--sac-warmup", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/gradient_check")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    diff, deltas, ref = finite_differences(rng, args.directions, args.episodes, args.sigma)
    h = args.directions // 2
    half = [np.einsum("i,ijk->jk", diff[s], deltas[s]) for s in (slice(0, h), slice(h, None))]
    rows = [{"estimate": "reference halves", "what": f"two independent halves of the reference ({h} directions each)",
             "n": 1, "cos_mean": _cos(*half), "cos_std": float("nan"), "cos_of_mean": _cos(*half),
             "cos_sign_of_mean": _cos(ref, np.sign(ref))}]
    saved = {"reference": ref}
    print(f"reference: {time.time() - t0:.0f} s; |g| = {np.linalg.norm(ref):.4g}; halves cos {rows[0]['cos_mean']:.3f}", flush=True)
    ars = [finite_differences(rng, 16, 4, args.sigma, n_top=8)[2] for _ in range(args.repeats)]
    saved["ars"] = np.array(ars)
    rows.append(_row("ars", "one ARS update (16 directions, best 8, 4 episodes each)", ref, ars))
    print(json.dumps(rows[-1]), flush=True)
    ppo = ppo_estimates(args.seed, args.ppo_warmup, args.repeats)
    saved["ppo"] = np.array(ppo)
    rows.append(_row("ppo", "PPO, one update's rollout (256 x 64 steps), critic warmed on the zero policy", ref, ppo))
    print(json.dumps(rows[-1]), flush=True)
    ppo_mc = ppo_estimates(args.seed, args.ppo_warmup, args.repeats, n_envs=64, n_steps=1060, gamma=0.999, gae_lambda=0.99)
    saved["ppo_mc"] = np.array(ppo_mc)
    rows.append(_row("ppo-mc", "PPO, one update's whole-episode rollout (64 x 1,060 steps, gamma 0.999, lambda 0.99)", ref, ppo_mc))
    print(json.dumps(rows[-1]), flush=True)
    sac = sac_estimates(args.seed, args.sac_warmup, args.repeats * 8)
    saved["sac"] = np.array(sac)
    rows.append(_row("sac", "SAC, one batch of 256 replayed transitions, critics warmed on the zero policy", ref, sac))
    print(json.dumps(rows[-1]), flush=True)
    np.savez(os.path.join(args.out, "gradient_check.npz"), **saved)
    with open(os.path.join(args.out, "gradient_check.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| estimate | what | n | cosine with the reference, mean +- std | cosine of the mean estimate | "
             "cosine of its signs (Adam's first step) |", "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        sd = "" if not np.isfinite(r["cos_std"]) else f" +- {r['cos_std']:.3f}"
        lines.append(f"| {r['estimate']} | {r['what']} | {r['n']} | {r['cos_mean']:.3f}{sd} | {r['cos_of_mean']:.3f} | "
                     f"{r['cos_sign_of_mean']:.3f} |")
    with open(os.path.join(args.out, "gradient_check.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"total {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
