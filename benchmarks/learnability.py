"""The learnability study: what makes a pure learned controller settle ``roll20``.

Each row trains one learner for a wall-time budget on the batched environment
(:class:`agents.batched.BatchedVecEnv`), then scores it with the shared evaluator on 20
randomized episodes (seeds 2000-2019) and appends a line to ``--csv``::

    python benchmarks/learnability.py --list                       # the rows
    python benchmarks/learnability.py ars-linear --minutes 5 --seed 0
    python benchmarks/learnability.py ars-linear --minutes 5 --dynamics nonlinear   # evaluated there too

Every row is a pure policy on the bang-bang reference (no classical controller in the loop)
unless it says otherwise; the recorded table and its commands are in ``docs/results.md``.
A row's configuration is an :class:`agents.config.RunConfig` (:func:`row_config`): its
algorithm's base set of :data:`STUDY_SETS` with the row's settings over it (the row's shorthand
names, :data:`ROW_SETTINGS`, are keys of the flat set), validated by the same rules as
``train.py``'s; the trainers build the env and the model from it.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ENV_ID = "scole_gym/OrbitSlew-v0"
BASE_KW = {"maneuver": "roll20", "randomize": {"initial": 1.0}}

#: sac-gsde-linear-actor-scaled, and the SAC rows at a longer control interval made from it
_SAC_SCALED = {"learner": "sac", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9 + 4.605, "sde": True,
               "ent_coef": 1e-4, "policy": "linear-actor", "policy_kwargs": {"linear_scale": 100.0}, "warmup_sde": True,
               "critic_warmup": 50_000}
_SAC_DT025 = {**_SAC_SCALED, "critic_warmup": 10_000, "gamma": 0.98, "train_kw": {"control_dt": 0.25},
              "eval_kw": {"control_dt": 0.25}}
_SAC_DT05 = {**_SAC_DT025, "critic_warmup": 5_000, "gamma": 0.96, "train_kw": {"control_dt": 0.5}, "eval_kw": {"control_dt": 0.5}}
#: the reward's Markov terms only (no time term, no settle bonus), at 0.5 s: the sac-*-markov rows' training env
_MARKOV_DT05 = {**_SAC_DT05["train_kw"], "reward_weights": {"time": 0.0, "settle_bonus": 0.0}}


def _sac_scaled(cfg, linear_scale, noise=0.02, **policy_kwargs):
    """``cfg`` with the actor in units of 1/``linear_scale`` and the gSDE noise ``noise`` per tolerance."""
    return {**cfg, "log_std": math.log(noise * linear_scale), "policy_kwargs": {"linear_scale": linear_scale, **policy_kwargs}}


def _sac_moonshot(cfg, train_kw):
    """``cfg`` flying the whole slew (reference none) at full authority with the 30,000-transition
    buffer, in the torque units of the 10 % rows: the actor in units of 1/300, the noise 0.002 per
    tolerance; trained on ``train_kw``."""
    return {**_sac_scaled(cfg, 300.0, noise=0.002), "scale": 1.0, "buffer": 30_000, "train_kw": {**train_kw, "reference": "none"},
            "eval_kw": {**cfg["eval_kw"], "reference": "none"}}


#: the study's base set of each algorithm (a flat set of :class:`agents.config.RunConfig`, over
#: which a row's settings go: :func:`row_config`); the budget is a wall time (``--minutes``), which
#: stops every row long before its ``n_timesteps``
STUDY_SETS = {
    "ars": {"n_timesteps": 10**12, "n_delta": 16, "n_eval_episodes": 4, "n_top": 8, "learning_rate": 0.02, "delta_std": 0.02},
    "ppo": {"n_timesteps": 10**12, "n_envs": 256, "vec_env": "batched", "normalize": {"norm_obs": False, "norm_reward": True},
            "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.995, "gae_lambda": 0.95,
            "clip_range": 0.2, "target_kl": 0.02, "use_sde": False, "sde_sample_freq": -1,
            "policy_kwargs": {"net_arch": {"vf": [64, 64]}, "activation_fn": "tanh"}},
    "sac": {"n_timesteps": 10**12, "n_envs": 16, "vec_env": "batched", "normalize": {"norm_obs": False, "norm_reward": True},
            "buffer_size": 1_000_000, "learning_starts": 10_000, "batch_size": 256, "train_freq": 4, "gradient_steps": 8,
            "n_steps": 1, "learning_rate": 3e-4, "gamma": 0.995, "tau": 0.005, "ent_coef": "auto", "target_entropy": "auto",
            "use_sde": False, "sde_sample_freq": -1, "use_sde_at_warmup": False, "policy_kwargs": {"net_arch": {"qf": [256, 256]}}},
}
#: the env options each algorithm's training env has whatever the row: PPO and SAC fly on past settling
STUDY_ENV = {"ars": {}, "ppo": {"terminate_on_settle": False}, "sac": {"terminate_on_settle": False}}
#: the algorithm of each learner (None: no training)
LEARNER_ALGOS = {"none": None, "ars": "ars", "ppo": "ppo", "bc-ppo": "ppo", "sac": "sac"}
#: a row's shorthand settings and the key of the flat set (dotted: an entry of a mapping) each one sets
ROW_SETTINGS = {"scale": "residual.scale", "base": "residual.base", "transform": "observation_transform", "lr": "learning_rate",
                "buffer": "buffer_size", "batch": "batch_size", "sde": "use_sde", "warmup_sde": "use_sde_at_warmup",
                "log_std": "policy_kwargs.log_std_init", "net": "policy_kwargs.net_arch.pi", "qf": "policy_kwargs.net_arch.qf",
                **{k: k for k in ("gamma", "gae_lambda", "n_steps", "n_envs", "learning_starts", "train_freq", "gradient_steps", "tau",
                                  "ent_coef", "target_entropy", "sde_sample_freq", "critic_warmup", "n_delta", "n_top",
                                  "n_eval_episodes", "delta_std", "curriculum")}}
#: a row's ``policy`` and the set's policy it names
ROW_POLICIES = {"linear-mlp": "LinearMlpPolicy", "linear-actor": "LinearActorPolicy"}
#: a row's keys beside :data:`ROW_SETTINGS`: the study's own (``train_kw``: env options over
#: :data:`BASE_KW`; ``policy_kwargs``: entries over the set's; ``eval_kw``: the evaluation env's options)
STUDY_KEYS = ("learner", "minutes", "teacher", "crn", "no_time", "shaping", "eval_kw", "env", "train_kw", "policy", "policy_kwargs")


#: name -> (what changed, settings); learner "ars" (BatchedARS, linear policy), "ppo" or "sac" (SB3), "bc-ppo"
#: (PPO from a clone) or "none"
ROWS = {
    "nothing": ("doing nothing: the bang-bang reference alone", {"learner": "none"}),
    "ppo-shipped": ("PPO, the former pure settings (MLP 64x64, asinh observation, 5 % authority)",
                    {"learner": "ppo", "scale": 0.05, "transform": "asinh", "net": [64, 64], "log_std": -1.0}),
    "ppo-linear": ("PPO, linear policy (no hidden layer) on the linear observation, 10 % authority",
                   {"learner": "ppo", "scale": 0.1, "transform": "linear", "net": [], "log_std": -1.0}),
    "bc-ppo": ("PPO from a policy cloned from TrackingLQR (MLP 64x64, full authority)",
               {"learner": "bc-ppo", "scale": 1.0, "transform": "asinh", "net": [64, 64], "log_std": -3.0}),
    "bc": ("the policy cloned from TrackingLQR, before any PPO update (MLP 64x64, full authority)",
           {"learner": "bc-ppo", "scale": 1.0, "transform": "asinh", "net": [64, 64], "log_std": -3.0, "minutes": 0.0}),
    "ars-asinh": ("ARS, linear policy on the asinh observation (10 % authority)",
                  {"learner": "ars", "scale": 0.1, "transform": "asinh"}),
    "ars-linear": ("ARS, linear policy on the linear observation (10 % authority), episodes end on the env's settled flag",
                   {"learner": "ars", "scale": 0.1, "transform": "linear"}),
    "ars-full-authority": ("ARS as ars-linear, full authority", {"learner": "ars", "scale": 1.0, "transform": "linear"}),
    "ars-3pct": ("ARS as ars-linear, 3 % authority", {"learner": "ars", "scale": 0.03, "transform": "linear"}),
    "ars-horizon30": ("ARS as ars-linear, training episodes cut at 30 s (evaluated on the full 53 s)",
                      {"learner": "ars", "scale": 0.1, "transform": "linear", "train_kw": {"max_time_s": 30.0}}),
    "ars-run-on": ("ARS as ars-linear, training episodes run on after settling (terminate_on_settle false): the shipped settings",
                   {"learner": "ars", "scale": 0.1, "transform": "linear", "train_kw": {"terminate_on_settle": False}}),
    "ars-run-on-30": ("ARS as ars-linear, training episodes run on after settling, cut at 30 s",
                      {"learner": "ars", "scale": 0.1, "transform": "linear",
                       "train_kw": {"terminate_on_settle": False, "max_time_s": 30.0}}),
    "ars-no-bonus": ("ARS as ars-linear, no settle bonus", {"learner": "ars", "scale": 0.1, "transform": "linear",
                                                            "train_kw": {"reward_weights": {"settle_bonus": 0.0}}}),
    "ars-bonus10": ("ARS as ars-linear, settle bonus 10", {"learner": "ars", "scale": 0.1, "transform": "linear",
                                                           "train_kw": {"reward_weights": {"settle_bonus": 10.0}}}),
    "ars-no-crn": ("ARS as ars-linear, mirror candidates on independent initial states",
                   {"learner": "ars", "scale": 0.1, "transform": "linear", "crn": False}),
    "ars-residual-time-optimal": ("ARS, linear residual (2 % authority, zero start) over TimeOptimal, reference none",
                                  {"learner": "ars", "scale": 0.02, "transform": "linear", "base": "time-optimal",
                                   "train_kw": {"reference": "none"}, "eval_kw": {"reference": "none"}}),
    "ars-lab": ("ARS as ars-linear on LabSlew-v0", {"learner": "ars", "scale": 0.1, "transform": "linear", "env": "scole_gym/LabSlew-v0"}),
    "ars-moonshot-linear": ("ARS, linear policy flying the whole slew (reference none, full authority, linear observation)",
                            {"learner": "ars", "scale": 1.0, "transform": "linear", "delta_std": 0.002,
                             "train_kw": {"reference": "none"}, "eval_kw": {"reference": "none"}}),
    "ars-moonshot-asinh": ("ARS, linear policy flying the whole slew (reference none, full authority, asinh observation)",
                           {"learner": "ars", "scale": 1.0, "transform": "asinh",
                            "train_kw": {"reference": "none"}, "eval_kw": {"reference": "none"}}),
    "ars-nonlinear": ("ARS as ars-linear, trained on the nonlinear dynamics",
                      {"learner": "ars", "scale": 0.1, "transform": "linear", "train_kw": {"dynamics": "nonlinear"}}),
    "ppo-linear-mlp": ("PPO, a linear path beside an MLP 64x64 (zero start), full authority",
                       {"learner": "ppo", "scale": 1.0, "transform": "asinh", "net": [64, 64], "log_std": -3.0,
                        "policy": "linear-mlp"}),
    "bc-lqr": ("the linear path beside an MLP set to LQR's gain (least squares), before any PPO update, full authority",
               {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                "log_std": -3.0, "policy": "linear-mlp", "minutes": 0.0}),
    "bc-lqr-ppo": ("PPO from bc-lqr (critic from scratch)",
                   {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                    "log_std": -3.0, "policy": "linear-mlp"}),
    "bc-lqr-ppo-warm": ("PPO from bc-lqr, the critic trained alone on the clone's rollouts for the first 1 M steps",
                        {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                         "log_std": -3.0, "policy": "linear-mlp", "critic_warmup": 1_000_000}),
    "bc-lqr-ppo-warm-g99": ("bc-lqr-ppo-warm with discount 0.99 (PPO and the return normalization)",
                            {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                             "log_std": -3.0, "policy": "linear-mlp", "critic_warmup": 1_000_000, "gamma": 0.99}),
    "bc-lqr-ppo-warm-g999": ("bc-lqr-ppo-warm with discount 0.999",
                             {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                              "log_std": -3.0, "policy": "linear-mlp", "critic_warmup": 1_000_000, "gamma": 0.999}),
    "ars-curriculum": ("ARS as ars-linear, the band tightened from 0.2 deg to 0.02 deg over the first 40,000 steps of each copy "
                       "(5.1 M steps in all)",
                       {"learner": "ars", "scale": 0.1, "transform": "linear",
                        "curriculum": {"tolerance_deg": 0.2, "steps": 40_000}}),
    "ppo-curriculum": ("ppo-linear-mlp with a curriculum: initial deviations grown from 0 and the band tightened from 1 deg "
                       "to 0.02 deg over the first 8,000 steps of each copy (2 M steps in all)",
                       {"learner": "ppo", "scale": 1.0, "transform": "asinh", "net": [64, 64], "log_std": -3.0,
                        "policy": "linear-mlp",
                        "curriculum": {"tolerance_deg": 1.0, "initial": 0.0, "steps": 8_000}}),
    "ars-moonshot-asinh-notime": ("ars-moonshot-asinh with the policy's weights on the two time entries held at zero "
                                  "(a pure state feedback: no time-varying bias)",
                                  {"learner": "ars", "scale": 1.0, "transform": "asinh", "no_time": True,
                                   "train_kw": {"reference": "none"}, "eval_kw": {"reference": "none"}}),
    "ars-run-on-curriculum": ("ars-run-on with the band tightened from 0.2 deg to 0.02 deg over the first 40,000 steps "
                              "of each copy (5.1 M steps in all)",
                              {"learner": "ars", "scale": 0.1, "transform": "linear",
                               "train_kw": {"terminate_on_settle": False}, "curriculum": {"tolerance_deg": 0.2, "steps": 40_000}}),
    "ppo-linear-mlp-shaped": ("ppo-linear-mlp with potential-based shaping, Phi = -0.1 log1p(norm of the attitude deviation in "
                              "tolerances) (agents.shaping)",
                              {"learner": "ppo", "scale": 1.0, "transform": "asinh", "net": [64, 64], "log_std": -3.0,
                               "policy": "linear-mlp", "shaping": True}),
    "bc-lqr-ppo-warm-shaped": ("bc-lqr-ppo-warm with the potential-based shaping of ppo-linear-mlp-shaped",
                               {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                                "log_std": -3.0, "policy": "linear-mlp", "critic_warmup": 1_000_000, "shaping": True}),
    "bc-lqr-ppo-warm-shaped-none": ("bc-lqr-ppo-warm-shaped flying the whole slew (reference none; the clone is LQR's on it)",
                                    {"learner": "bc-ppo", "teacher": "lqr", "scale": 1.0, "transform": "asinh", "net": [64, 64],
                                     "log_std": -3.0, "policy": "linear-mlp", "critic_warmup": 1_000_000, "shaping": True,
                                     "train_kw": {"reference": "none"}, "eval_kw": {"reference": "none"}}),
    "ppo-gsde-linear": ("PPO, linear policy on the linear observation, 10 % authority, gSDE: the exploration is a "
                        "perturbation of the policy's weights (std 0.02 each, ARS's delta_std), held for each 64-step rollout",
                        {"learner": "ppo", "scale": 0.1, "transform": "linear", "net": [], "log_std": -3.9, "sde": True}),
    "ppo-gsde-linear-actor": ("ppo-gsde-linear with the critic on the env's own (asinh) observation "
                              "(agents.policies.LinearActorPolicy: the actor a linear feedback of the state in tolerances, zero start)",
                              {"learner": "ppo", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9, "sde": True,
                               "policy": "linear-actor"}),
    "sac-gsde-linear-actor": ("SAC, linear actor on the state in tolerances (agents.policies.LinearActorSACPolicy, zero start), "
                              "critics 256x256 on the env's own (asinh) observation, 10 % authority, gSDE (std 0.02 per gain entry), "
                              "fixed entropy coefficient 1e-4",
                              {"learner": "sac", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9, "sde": True,
                               "ent_coef": 1e-4, "policy": "linear-actor", "policy_kwargs": {"scale_all": False}}),
    "sac-gsde-linear-actor-slow": ("sac-gsde-linear-actor with the gSDE noise also in the warm-up steps (no uniform random actions) "
                                   "and the actor's input in 100 tolerances (its Adam steps 100 x smaller in the gain; noise std 0.02 per tolerance)",
                                   {"learner": "sac", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9 + 4.605, "sde": True,
                                    "ent_coef": 1e-4, "policy": "linear-actor", "policy_kwargs": {"linear_scale": 100.0, "scale_all": False},
                                    "warmup_sde": True}),
    "sac-gsde-linear-actor-warm": ("sac-gsde-linear-actor-slow with the critics trained alone for the first 50,000 steps "
                                   "(agents.callbacks.CriticWarmup)",
                                   {"learner": "sac", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9 + 4.605, "sde": True,
                                    "ent_coef": 1e-4, "policy": "linear-actor", "policy_kwargs": {"linear_scale": 100.0, "scale_all": False},
                                    "warmup_sde": True, "critic_warmup": 50_000}),
    "sac-gsde-linear-actor-scaled": ("sac-gsde-linear-actor-warm with every actor parameter in units of 1/100 (the bias and the "
                                     "time entries' weights too: agents.policies.LinearActorSACPolicy; before, only the state's gains)",
                                     _SAC_SCALED),
    "sac-dt025": ("sac-gsde-linear-actor-scaled at a control interval of 0.25 s (212 steps a record), gamma 0.98 (the same "
                  "10 s horizon) and a critic warm-up of 10,000 steps (the same 2,500 s of flight)", _SAC_DT025),
    "sac-dt025-n8": ("sac-dt025 with 8-step returns in the critics' targets (SB3's n_steps: 2 s of the episode's own rewards "
                     "before the bootstrap)", {**_SAC_DT025, "n_steps": 8}),
    "sac-dt05": ("sac-dt025 at a control interval of 0.5 s (106 steps a record), gamma 0.96 (the same 12.5 s horizon) and a "
                 "critic warm-up of 5,000 steps", _SAC_DT05),
    "sac-dt05-s30": ("sac-dt05 with the actor's parameters in units of 1/30 (linear_scale 30: Adam's steps in the gain 3.3 x "
                     "larger; the noise still 0.02 per tolerance)", _sac_scaled(_SAC_DT05, 30.0)),
    "sac-dt05-s10": ("sac-dt05 with the actor's parameters in units of 1/10 (linear_scale 10: Adam's steps in the gain 10 x "
                     "larger; the noise still 0.02 per tolerance)", _sac_scaled(_SAC_DT05, 10.0)),
    "sac-dt05-s30-n4": ("sac-dt05-s30 with 4-step returns in the critics' targets (2 s, as sac-dt025-n8)",
                        {**_sac_scaled(_SAC_DT05, 30.0), "n_steps": 4}),
    "sac-dt05-s30-fixed": ("sac-dt05-s30 with the gSDE noise held at 0.02 per tolerance (learn_log_std=False: in "
                           "sac-dt05-s30's 25-minute run half the noise entries shrank more than e times)",
                           _sac_scaled(_SAC_DT05, 30.0, learn_log_std=False)),
    "sac-dt05-s30-fixed05": ("sac-dt05-s30-fixed with the noise held at 0.05 per tolerance",
                             _sac_scaled(_SAC_DT05, 30.0, noise=0.05, learn_log_std=False)),
    "sac-gsde-linear-actor-scaled-quad": ("sac-gsde-linear-actor-scaled (0.05 s) with critics quadratic in the action "
                                          "(as sac-dt05-s30-quad)",
                                          {**_SAC_SCALED, "policy_kwargs": {"linear_scale": 100.0, "critic_form": "quadratic"}}),
    "sac-dt05-s30-quad": ("sac-dt05-s30 with critics quadratic in the action, Q = V(s) - |L(s)^T (a - m(s))|^2 / 2 "
                          "(agents.policies.QuadraticCritic: the action gradient -P (a - m) points at the critic's own best "
                          "action however small the action's share of Q)",
                          _sac_scaled(_SAC_DT05, 30.0, critic_form="quadratic")),
    "sac-dt05-s30-markov": ("sac-dt05-s30 trained on the reward's Markov terms only (reward_weights time 0 and settle_bonus 0): "
                            "the time term and the settle bonus depend on whether and for how long the episode has been in "
                            "specification, which the observation does not hold, so near the band the critics' targets carry "
                            "rewards they cannot predict from the state (evaluated on the full reward)",
                            {**_sac_scaled(_SAC_DT05, 30.0), "train_kw": _MARKOV_DT05}),
    "sac-dt05-s30-markov-b100k": ("sac-dt05-s30-markov with a replay buffer of 100,000 transitions (about 940 episodes, "
                                  "the last 3 minutes of a 10-minute run, instead of the whole run)",
                                  {**_sac_scaled(_SAC_DT05, 30.0), "buffer": 100_000, "train_kw": _MARKOV_DT05}),
    "sac-dt05-s30-b100k": ("sac-dt05-s30 with a replay buffer of 100,000 transitions (as sac-dt05-s30-markov-b100k, on the "
                           "full reward)", {**_sac_scaled(_SAC_DT05, 30.0), "buffer": 100_000}),
    "sac-dt05-s30-markov-b30k": ("sac-dt05-s30-markov with a replay buffer of 30,000 transitions (about 280 episodes of "
                                 "106 steps, the last minute of training)",
                                 {**_sac_scaled(_SAC_DT05, 30.0), "buffer": 30_000, "train_kw": _MARKOV_DT05}),
    "sac-dt05-s30-b30k": ("sac-dt05-s30 with a replay buffer of 30,000 transitions (as sac-dt05-s30-markov-b30k, on the "
                          "full reward)", {**_sac_scaled(_SAC_DT05, 30.0), "buffer": 30_000}),
    "sac-moonshot": ("sac-dt05-s30-markov-b30k flying the whole slew (reference none) at full authority, in the same "
                     "torque units: the actor's parameters in units of 1/300 and the gSDE noise 0.002 per tolerance (both "
                     "x 10 for 10 x the authority)",
                     _sac_moonshot(_SAC_DT05, _MARKOV_DT05)),
    "sac-moonshot-time": ("sac-moonshot on the full reward (the time term charges every step before the episode settles)",
                          _sac_moonshot(_SAC_DT05, _SAC_DT05["train_kw"])),
    "sac-moonshot-time-dt025": ("sac-moonshot-time at a control interval of 0.25 s (gamma 0.98, the same 12.5 s horizon; "
                                "critic warm-up 10,000 steps): the reflector forces' switching times on a finer grid",
                                _sac_moonshot(_SAC_DT025, _SAC_DT025["train_kw"])),
    "ppo-gsde-linear-actor-mc": ("ppo-gsde-linear-actor on whole episodes: 64 copies, rollouts of 1,060 steps (the record; one "
                                 "gain perturbation per episode, as ARS), gamma 0.999, GAE lambda 0.99",
                                 {"learner": "ppo", "scale": 0.1, "transform": "asinh", "net": [], "log_std": -3.9, "sde": True,
                                  "policy": "linear-actor", "n_envs": 64, "n_steps": 1060, "gamma": 0.999, "gae_lambda": 0.99}),
}
FIELDS = ["row", "what", "learner", "seed", "minutes", "steps", "wall_s", "eval_dynamics", "episodes",
          "settled_fraction", "settling_time_s", "settling_time_s_std", "final_pointing_error_deg",
          "final_pointing_error_deg_max", "return"]


class _Policy:
    """The trained policy as a controller of the single env: transform, policy, and the residual
    rule (:class:`agents.residual.ResidualPipeline`: the authority and the base, built for the
    evaluation env by ``for_env``)."""

    def __init__(self, predict, scale, transform, base=None):
        from agents.wrappers import transform_observation

        self._predict, self.scale, self._t = predict, scale, transform_observation(transform)
        self.base_name, self.pipeline = base, None

    def for_env(self, env):
        from agents.residual import ResidualPipeline, make_base

        base = make_base(self.base_name, env) if self.base_name is not None else None
        self.pipeline = ResidualPipeline(base, self.scale, env.action_space.shape[0])
        return self

    @property
    def base(self):
        return None if self.pipeline is None else self.pipeline.base

    def reset(self):
        if self.pipeline is not None:
            self.pipeline.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = observation if self._t is None else self._t(observation)
        a = np.asarray(self._predict(o), dtype=np.float32)
        if self.pipeline is None:  # (no env given: a pure policy of the action's actuators)
            from agents.residual import ResidualPipeline

            self.pipeline = ResidualPipeline(None, self.scale, a.shape[-1])
        return self.pipeline.apply(observation, a)[1], state


def row_config(name):
    """Row ``name``'s :class:`agents.config.RunConfig` (None for a row that trains nothing): its
    algorithm's :data:`STUDY_SETS` entry on :data:`BASE_KW`, the row's ``train_kw`` (then
    :data:`STUDY_ENV`), settings (:data:`ROW_SETTINGS`), ``policy`` and ``policy_kwargs`` over it,
    validated; a key that is neither a setting nor one of :data:`STUDY_KEYS` is a ``ValueError``."""
    from agents.config import RunConfig
    from scole_gym.validation import check_choice

    cfg = ROWS[name][1]
    algo = LEARNER_ALGOS[check_choice("learner", cfg["learner"], LEARNER_ALGOS, where=f"row {name}")]
    bad = sorted(set(cfg) - set(ROW_SETTINGS) - set(STUDY_KEYS))
    if bad:
        raise ValueError(f"row {name}: unknown key(s) {bad}; allowed: {sorted(ROW_SETTINGS)} and {list(STUDY_KEYS)}")
    if algo is None:
        return None
    settings = {ROW_SETTINGS[k]: v for k, v in cfg.items() if k in ROW_SETTINGS}
    if cfg.get("policy"):
        settings["policy"] = ROW_POLICIES[check_choice("policy", cfg["policy"], ROW_POLICIES, where=f"row {name}")]
    settings.update({f"policy_kwargs.{k}": v for k, v in cfg.get("policy_kwargs", {}).items()})
    if algo == "ppo" and cfg.get("sde"):
        settings["policy_kwargs.full_std"] = True
    base = RunConfig.from_hyperparams({**STUDY_SETS[algo], "env_kwargs": BASE_KW}, algo, source="the study's set")
    return base.with_overrides(env_kwargs={**cfg.get("train_kw", {}), **STUDY_ENV[algo]}, settings=settings, source=f"row {name}")


def _controller(predict, config):
    """A row's trained policy as a controller: the authority, observation transform and base of
    its configuration ``config`` (None, a row that trains nothing: a pure policy's on the env's
    own observation, :class:`agents.config.ResidualConfig`'s and :class:`agents.config.RunConfig`'s defaults)."""
    from agents.config import ResidualConfig
    from agents.wrappers import DEFAULT_OBSERVATION_TRANSFORM

    res = config.residual if config is not None else ResidualConfig()
    transform = config.observation_transform if config is not None else DEFAULT_OBSERVATION_TRANSFORM
    return _Policy(predict, res.scale, transform, res.base)


def _batched_env(env_id, config):
    """The training env of a row: the batched env of its configuration's copies, options,
    residual and observation transform."""
    from agents.batched import BatchedVecEnv

    return BatchedVecEnv(env_id, config.n_envs, config.env_kwargs, residual={"base": config.residual.base, "scale": config.residual.scale},
                         observation_transform=config.observation_transform)


def _train_ars(cfg, config, seed, minutes, progress, curve=None):
    import torch

    from agents.ars import BatchedARS

    venv = _batched_env(cfg.get("env", ENV_ID), config)
    model = BatchedARS(config.agent["policy"], venv, seed=seed, device="cpu", **config.sb3_kwargs())
    if cfg.get("crn") is False:
        model.common_random_numbers = False
    callback = _curriculum(config, model)
    t0, next_eval = time.time(), 0.0
    while time.time() - t0 < 60 * minutes:
        if curve is not None and time.time() - t0 >= next_eval:
            curve(lambda o: model.predict(o, deterministic=True)[0], model.num_timesteps, time.time() - t0)
            next_eval += 30.0
        model.learn(1, reset_num_timesteps=False, callback=callback)
        if cfg.get("no_time"):  # the policy's weights on the two time entries held at zero
            with torch.no_grad():
                model.policy.action_net[0].weight[:, -2:] = 0.0
        progress(model.num_timesteps, time.time() - t0)
    return (lambda o: model.predict(o, deterministic=True)[0]), model.num_timesteps, time.time() - t0


def _curriculum(config, model):
    """The row's ``curriculum`` setting driven from ``model``'s steps
    (:class:`agents.callbacks.CurriculumCallback`, primed), or None."""
    if not config.curriculum:
        return None
    from agents.callbacks import CurriculumCallback

    return CurriculumCallback(config.curriculum, model, randomize=config.env_kwargs.get("randomize"))


def _learn_for(model, minutes, progress, curve, config):
    """Train an SB3 model for ``minutes`` of wall time (its critic alone for the first
    ``config.critic_warmup`` steps, the band of ``config.curriculum`` where it has one), recording
    the curve every 30 s between rollouts; returns the deterministic policy, the steps and the wall time."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from agents.callbacks import CriticWarmup

    t0, next_eval = time.time(), [0.0]
    predict = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731

    class Stop(BaseCallback):
        def _on_rollout_start(self):  # between updates
            if curve is not None and time.time() - t0 >= next_eval[0]:
                curve(predict, self.num_timesteps, time.time() - t0)
                next_eval[0] += 30.0

        def _on_step(self):
            progress(self.num_timesteps, time.time() - t0)
            return time.time() - t0 < 60 * minutes  # minutes 0: stops before the first update

    callbacks = [CriticWarmup(config.critic_warmup), Stop()]
    curriculum = _curriculum(config, model)
    model.learn(config.n_timesteps, callback=CallbackList(callbacks + ([curriculum] if curriculum else [])))
    return predict, model.num_timesteps, time.time() - t0


def _normalized_env(cfg, config, seed):
    """PPO's and SAC's training env: the batched env (seeded), the potential shaping where the
    row asks for it, the return normalization of the configuration."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = _batched_env(ENV_ID, config)
    venv.seed(seed)
    gamma = config.agent["gamma"]
    if cfg.get("shaping"):
        from agents.shaping import PotentialShaping

        venv = PotentialShaping(venv, gamma=gamma)
    return VecNormalize(venv, norm_obs=config.normalize["norm_obs"], norm_reward=config.normalize["norm_reward"], gamma=gamma)


def _train_ppo(cfg, config, seed, minutes, progress, clone_from=None, kw=None, curve=None):
    from stable_baselines3 import PPO

    from agents.factory import policy_class

    venv = _normalized_env(cfg, config, seed)
    model = PPO(policy_class("ppo", config.agent["policy"]), venv, seed=seed, device="cpu", **config.sb3_kwargs())
    if clone_from is not None:
        _behaviour_clone(model, clone_from, kw, config.observation_transform)
    return _learn_for(model, minutes, progress, curve, config)


def _train_sac(cfg, config, seed, minutes, progress, curve=None):
    from stable_baselines3 import SAC

    from agents.factory import policy_class

    venv = _normalized_env(cfg, config, seed)
    model = SAC(policy_class("sac", config.agent["policy"]), venv, seed=seed, device="cpu", **config.sb3_kwargs())
    return _learn_for(model, minutes, progress, curve, config)


def _behaviour_clone(model, teacher_name, kw, transform, epochs=300):
    """Fit the PPO actor's mean to a classical controller's actions on its own rollouts: the
    linear path of a :class:`agents.policies.LinearMlpPolicy` by least squares, an MLP by
    regression."""
    import torch

    from agents.policies import LinearMlpPolicy, clone_controller, controller_rollouts
    from agents.wrappers import transform_observation

    pol = model.policy
    if isinstance(pol, LinearMlpPolicy):
        r2 = clone_controller(pol, teacher_name, ENV_ID, kw)
        print(f"cloned {teacher_name} into the linear path: R^2 per actuator {np.round(r2, 4).tolist()}")
        return
    xs, ys = controller_rollouts(teacher_name, ENV_ID, kw)
    t = transform_observation(transform)
    x = torch.as_tensor(xs if t is None else t(xs))
    y = torch.as_tensor(ys)
    opt = torch.optim.Adam(pol.parameters(), lr=1e-3)
    for _ in range(epochs):
        for idx in torch.randperm(len(x)).split(4096):
            mean = pol.action_net(pol.mlp_extractor.forward_actor(pol.extract_features(x[idx], pol.pi_features_extractor)))
            loss = ((mean - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()


def _curve_writer(path, name, seed, cfg, config):
    """A learning-curve recorder (5 evaluation episodes, seeds 1000-1004) appending to ``path``."""
    if path is None:
        return None
    from scole_gym.evaluation import evaluate

    def record(predict, steps, wall):
        controller = _controller(predict, config)
        s = evaluate(controller, cfg.get("env", ENV_ID), episodes=5, seed=1000, env_kwargs={**BASE_KW, **cfg.get("eval_kw", {})},
                     progress=False).summary
        new = not os.path.exists(path)
        with open(path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["row", "seed", "steps", "wall_s", "settled_fraction", "settling_time_s", "final_pointing_error_deg", "return"])
            w.writerow([name, seed, steps, round(wall, 1), s["settled_fraction"], s["settling_time_s"],
                        s["final_pointing_error_deg"], s["return"]])

    return record


def run_row(name, seed, minutes, eval_dynamics, episodes=20, progress=True, curve_csv=None):
    """Train row ``name`` and evaluate it; returns one dict per evaluation dynamics."""
    from scole_gym.evaluation import evaluate

    what, cfg = ROWS[name]
    config = row_config(name)
    bar, curve = _bar(progress, minutes), _curve_writer(curve_csv, name, seed, cfg, config)
    if cfg["learner"] == "none":
        predict, steps, wall = (lambda o: np.zeros(o.shape[:-1] + (5,), np.float32)), 0, 0.0
    elif cfg["learner"] == "ars":
        predict, steps, wall = _train_ars(cfg, config, seed, minutes, bar, curve=curve)
    elif cfg["learner"] == "sac":
        predict, steps, wall = _train_sac(cfg, config, seed, minutes, bar, curve=curve)
    elif cfg["learner"] == "ppo":
        predict, steps, wall = _train_ppo(cfg, config, seed, minutes, bar, curve=curve)
    else:  # bc-ppo: cloned on the row's own env options (BASE_KW and its train_kw)
        predict, steps, wall = _train_ppo(cfg, config, seed, cfg.get("minutes", minutes), bar, clone_from=cfg.get("teacher", "tracking-lqr"),
                                          kw={**BASE_KW, **cfg.get("train_kw", {})}, curve=curve)
    controller = _controller(predict, config)
    rows = []
    for dyn in eval_dynamics:
        res = evaluate(controller, cfg.get("env", ENV_ID), episodes=episodes, seed=2000,
                       env_kwargs={**BASE_KW, **cfg.get("eval_kw", {}), "dynamics": dyn}, progress=False)
        eps = res.episodes
        settle = np.array([e["settling_time_s"] for e in eps], dtype=float)
        fin = np.array([e["final_pointing_error_deg"] for e in eps], dtype=float)
        ok = np.isfinite(settle)
        rows.append({
            "row": name, "what": what, "learner": cfg["learner"], "seed": seed, "minutes": minutes, "steps": steps,
            "wall_s": round(wall, 1), "eval_dynamics": dyn, "episodes": episodes,
            "settled_fraction": float(ok.mean()),
            "settling_time_s": float(settle[ok].mean()) if ok.any() else math.inf,
            "settling_time_s_std": float(settle[ok].std(ddof=1)) if ok.sum() > 1 else math.nan,
            "final_pointing_error_deg": float(fin.mean()), "final_pointing_error_deg_max": float(fin.max()),
            "return": float(res.summary["return"]),
        })
    return rows


def _bar(progress, minutes):
    if not progress:
        return lambda steps, wall: None
    from tqdm import tqdm

    bar = tqdm(total=int(60 * minutes), unit="s", desc="training (wall s)")

    def update(steps, wall):
        bar.n = min(int(wall), bar.total)
        bar.set_postfix(steps=f"{steps:,}", refresh=False)
        bar.refresh()

    return update


def markdown_table(path):
    """The rows of a study CSV as the Markdown ablation table of docs/results.md."""
    from scole_gym.reporting import format_number as fmt

    lines = ["| row | what changed | seed | steps | wall time (s) | dynamics | settled | mean settling time (s) +- std | "
             "final error (deg), mean / max | return |", "|---|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    with open(path) as f:
        for r in csv.DictReader(f):
            t, sd = float(r["settling_time_s"]), float(r["settling_time_s_std"])
            settle = "inf" if not math.isfinite(t) else (f"{t:.2f}" + (f" +- {sd:.2f}" if math.isfinite(sd) else ""))
            lines.append(
                f"| {r['row']} | {r['what']} | {r['seed']} | {int(float(r['steps'])):,} | {float(r['wall_s']):.0f} | "
                f"{r['eval_dynamics']} | {float(r['settled_fraction']) * int(r['episodes']):.0f}/{r['episodes']} | {settle} | "
                f"{fmt(float(r['final_pointing_error_deg']))} / {fmt(float(r['final_pointing_error_deg_max']))} | {float(r['return']):.2f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/learnability.py", description=__doc__.splitlines()[0])
    ap.add_argument("rows", nargs="*", help="row names (see --list)")
    ap.add_argument("--list", action="store_true", help="list the rows and exit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--minutes", type=float, default=5.0, help="training wall time per row")
    ap.add_argument("--dynamics", default="perturbation,nonlinear", help="evaluation dynamics, comma-separated")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--csv", default="runs/learnability.csv")
    ap.add_argument("--curve-csv", default=None, help="a learning curve (every 30 s of training) appended here")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--table", metavar="CSV", help="print the Markdown table of a study CSV and exit")
    args = ap.parse_args(argv)
    if args.table:
        print(markdown_table(args.table))
        return 0
    if args.list or not args.rows:
        for k, (what, _) in ROWS.items():
            print(f"{k:20s} {what}")
        return 0
    bad = [r for r in args.rows if r not in ROWS]
    if bad:
        ap.error(f"unknown row(s) {bad}; allowed: {list(ROWS)}")
    dyn = [d for d in args.dynamics.split(",") if d]
    import torch

    torch.set_num_threads(1)
    os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
    for name in args.rows:
        for r in run_row(name, args.seed, args.minutes, dyn, args.episodes, progress=not args.no_progress, curve_csv=args.curve_csv):
            new = not os.path.exists(args.csv)
            with open(args.csv, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow(r)
            print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
