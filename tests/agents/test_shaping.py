"""agents.shaping.PotentialShaping: the shaped discounted return of every episode is the
unshaped one plus gamma^T Phi(s_T) - Phi(s_0) (Phi(s_T) = 0 where the episode terminates),
computed here from the recorded observations, independently of the wrapper."""

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv

from agents.batched import BatchedVecEnv
from agents.shaping import PotentialShaping, attitude_potential

from tests.tiny_config import ENV_ID, SMALL

GAMMA = 0.97


def _episodes(make, potential, n_steps, act):
    """Per finished episode: (unshaped discounted return, shaped one, Phi(s_0), Phi(s_T) or None
    where it terminated, its length), from twin envs stepped with the same actions."""
    plain, shaped = make(), PotentialShaping(make(), potential, gamma=GAMMA)
    obs_p, obs_s = plain.reset(), shaped.reset()
    np.testing.assert_array_equal(obs_p, obs_s)
    n = plain.num_envs
    acc = [[0.0, 0.0, float(potential(obs_p[i : i + 1])[0]), 0] for i in range(n)]
    out = []
    for k in range(n_steps):
        a = act(k, n)
        obs_p, r_p, d_p, info = plain.step(a)
        obs_s, r_s, d_s, _ = shaped.step(a)
        for i in range(n):
            g = GAMMA ** acc[i][3]
            acc[i][0] += g * float(r_p[i])
            acc[i][1] += g * float(r_s[i])
            acc[i][3] += 1
            if d_p[i]:
                trunc = info[i].get("TimeLimit.truncated", False)
                end = float(potential(info[i]["terminal_observation"][None, :])[0]) if trunc else None
                out.append((acc[i][0], acc[i][1], acc[i][2], end, acc[i][3]))
                acc[i] = [0.0, 0.0, float(potential(obs_p[i : i + 1])[0]), 0]
    return out


def test_shaped_return_telescopes_on_truncated_scole_episodes():
    kw = {**SMALL, "max_time_s": 2.0, "randomize": {"initial": 1.0}, "terminate_on_settle": False}

    def make():
        venv = BatchedVecEnv(ENV_ID, 3, kw)
        venv.seed(4)
        return venv

    rng = np.random.default_rng(0)
    acts = [rng.uniform(-0.02, 0.02, (3, 5)).astype(np.float32) for _ in range(90)]
    eps = _episodes(make, attitude_potential, 90, lambda k, n: acts[k])
    assert len(eps) == 6 and all(e[3] is not None for e in eps)  # 40-step records, truncated twice each
    for plain, shaped, phi0, phiT, T in eps:
        assert phi0 < 0 and phiT < 0
        assert shaped == pytest.approx(plain + GAMMA**T * phiT - phi0, rel=1e-5, abs=1e-6)


def test_a_terminated_episode_ends_at_potential_zero():
    def make():
        venv = DummyVecEnv([lambda: gym.make("CartPole-v1") for _ in range(2)])
        venv.seed(1)
        return venv

    potential = lambda obs: -np.abs(np.asarray(obs, np.float64)).sum(axis=-1)  # noqa: E731
    eps = _episodes(make, potential, 120, lambda k, n: np.array([k % 2] * n))
    assert eps and all(e[3] is None for e in eps)  # CartPole falls: terminated, not truncated
    for plain, shaped, phi0, _, T in eps:
        assert shaped == pytest.approx(plain - phi0, rel=1e-5, abs=1e-6)


def test_gamma_is_checked():
    with pytest.raises(ValueError, match="gamma=1.5 is not allowed"):
        PotentialShaping(BatchedVecEnv(ENV_ID, 1, SMALL), gamma=1.5)
