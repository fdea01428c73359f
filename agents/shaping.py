"""Potential-based reward shaping for SCOLE learners (Ng, Harada and Russell 1999).

:class:`PotentialShaping` is a stable-baselines3 ``VecEnvWrapper`` that adds
``gamma * Phi(s') - Phi(s)`` to every reward; for any potential ``Phi`` this keeps the optimal
policies of the discounted task, and the shaped discounted return of an episode is the
unshaped one plus ``gamma^T Phi(s_T) - Phi(s_0)``.  :func:`attitude_potential` is a potential
of the attitude error in tolerances.  Put it under ``VecNormalize``, with the learner's gamma::

    venv = VecNormalize(PotentialShaping(BatchedVecEnv(...), gamma=0.995), gamma=0.995)
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from .wrappers import linear_observation

__all__ = ["PotentialShaping", "attitude_potential"]


def attitude_potential(obs, weight=0.1):
    """``Phi = -weight * log1p(|attitude error| in tolerances)`` of SCOLE observations (n, n_obs)
    as the policy observes them with the default ``observation_transform`` (the asinh
    observation, :class:`scole_gym.wrappers.AsinhObservation`): the deviation from the reference,
    or the error to the target with ``reference="none"``."""
    att = linear_observation(obs)[..., :3].astype(np.float64)
    return -float(weight) * np.log1p(np.sqrt((att * att).sum(axis=-1)))


class PotentialShaping(VecEnvWrapper):
    """``reward + gamma * Phi(s') - Phi(s)``.  ``Phi(s')`` of a truncated episode is that of its
    ``terminal_observation`` (SB3 bootstraps from it), of a terminated one 0 (the absorbing
    state).  ``potential`` maps an observation batch (n, n_obs) to (n,)."""

    def __init__(self, venv, potential=attitude_potential, gamma=0.99):
        super().__init__(venv)
        from scole_gym.validation import check_number

        self.potential, self.gamma = potential, check_number("gamma", gamma, 0.0, 1.0, lo_open=True, allowed="a number in (0, 1]")
        self._phi = None

    def _phis(self, obs):
        return np.asarray(self.potential(obs), dtype=np.float64)

    def reset(self):
        obs = self.venv.reset()
        self._phi = self._phis(obs)
        return obs

    def step_wait(self):
        obs, rew, done, infos = self.venv.step_wait()
        phi_next = self._phis(obs)
        phi_end = phi_next.copy()
        ended = np.flatnonzero(done)
        if len(ended):  # the terminal observations' potentials in one call (0 where terminated)
            truncated = np.array([infos[i].get("TimeLimit.truncated", False) for i in ended], dtype=bool)
            phi_end[ended] = 0.0
            if truncated.any():
                last = ended[truncated]
                phi_end[last] = self._phis(np.stack([infos[i]["terminal_observation"] for i in last]))
        shaped = rew + (self.gamma * phi_end - self._phi).astype(rew.dtype)
        self._phi = phi_next  # where done, the next episode's first observation
        return obs, shaped, done, infos
