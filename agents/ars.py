"""Augmented Random Search with every candidate in one batched environment.

sb3-contrib's ``ARS`` (Mania, Guy and Recht 2018) perturbs the policy weights in ``n_delta``
random directions, scores the ``2 n_delta`` candidates by their episode returns and steps along
the return differences.  It evaluates the candidates one after another; :class:`BatchedARS`
keeps its update rule and evaluates all of them at once on a
:class:`agents.batched.BatchedVecEnv` of ``2 n_delta n_eval_episodes`` copies, copy ``c
n_eval_episodes + e`` flying candidate ``c``: one batched step moves every candidate's
episodes, an order of magnitude faster than the sequential loop.  A candidate and its mirror
image (``+delta`` and ``-delta``) fly the same initial states (common random numbers), so their
return difference measures the direction, not the draw.

The candidates are scored by their episode returns (``objective="return"``, sb3-contrib's rule),
or by the evaluator's settling time (``objective="settling_time"``: minus the mean over the
candidate's episodes of :func:`scole_gym.evaluation.settling_time` of the record flown, the time
of the first sample of the record's final run in the band; an episode that ends out of the band
scores the record's length plus one interval, one that diverges twice that).  The second is
the figure the evaluation judges (the env's own settle test, which ends an episode and stops
its time term, also wants the vibration energy and the rate in specification for a dwell, and
an error that leaves the band after it is not seen); it is meant with
``terminate_on_settle=False`` (else an episode ends at the env's settle, before a later exit),
and a ``max_time_s`` long enough for the last exit.

Only the linear policy (``policy="LinearPolicy"``) is batched; the candidates' actions are
``clip(W_c obs, -1, 1)``.  Needs the ``contrib`` extra (``pip install -e ".[contrib]"``).
"""

from __future__ import annotations

import numpy as np
import torch as th

try:
    from sb3_contrib import ARS
except ImportError as exc:  # pragma: no cover - the optional extra
    raise ImportError('BatchedARS needs sb3-contrib: pip install -e ".[contrib]"') from exc

from .batched import BatchedVecEnv

__all__ = ["BatchedARS"]


class BatchedARS(ARS):
    """sb3-contrib ``ARS`` whose candidates are evaluated together (see the module docstring).

    ``env`` must be a :class:`~agents.batched.BatchedVecEnv` with exactly ``2 * n_delta *
    n_eval_episodes`` copies (:meth:`n_envs_for` computes it) and ``terminate_on_settle`` as
    the task wants it; every other argument is ARS's own.

    ``num_timesteps`` counts the steps of the copies still in their episode of the iteration;
    every copy steps with the batch, though (one that ended begins another episode, which no
    candidate's score counts), so each copy's own steps across its episodes are the batch's
    step calls, ``copy_steps``: what a curriculum's schedule reads
    (:class:`agents.callbacks.CurriculumCallback`), as the env-side curriculum counted them.
    ``copy_steps`` is saved with the model; a model saved before it was kept (None) starts
    from ``num_timesteps / n_envs``, the progress a resume gave the env then.
    """

    #: the steps each copy of the batch has taken, over every iteration (None: not counted yet)
    copy_steps = None

    #: set by a callback (:class:`agents.callbacks.WallClockStop`) to end ``learn`` before its next
    #: iteration; cleared when ``learn`` starts
    stop_requested = False

    #: a candidate and its mirror fly the same initial states (False: independent draws)
    common_random_numbers = True
    #: what scores a candidate (the module docstring)
    OBJECTIVES = ("return", "settling_time")
    #: after every update, the weights on the observation's last two entries (the time's) set
    #: to zero, ARS's own ``weights`` (the search's centre) and the policy's: the flown,
    #: evaluated and saved policy is a state feedback without the time's terms; the next
    #: iteration's candidates perturb them again (the ``ars_zero_time_weights`` setting; the
    #: learnability study's ars-moonshot-asinh-notime)
    zero_time_weights = False

    def __init__(self, *args, objective="return", **kwargs):
        if objective not in self.OBJECTIVES:
            raise ValueError(f"objective={objective!r} is not allowed; allowed: {list(self.OBJECTIVES)}")
        self.objective = objective
        super().__init__(*args, **kwargs)

    @staticmethod
    def n_envs_for(n_delta, n_eval_episodes=1):
        """The number of env copies a :class:`BatchedARS` with these settings needs."""
        return 2 * int(n_delta) * int(n_eval_episodes)

    def _setup_model(self):
        super()._setup_model()  # calls set_random_seed(self.seed): the generator of the initial states
        if self.env is None:  # BatchedARS.load(path) without an env: a policy to predict with
            self._check_policy()
            return
        env = self.env.unwrapped if hasattr(self.env, "unwrapped") else self.env
        if not isinstance(env, BatchedVecEnv):
            raise ValueError(f"BatchedARS needs an agents.batched.BatchedVecEnv, got {type(env).__name__}")
        if self.env is not env:
            raise ValueError("BatchedARS: no VecEnv wrapper (VecNormalize ...) is supported on its env")
        need = self.n_envs_for(self.n_delta, self.n_eval_episodes)
        if env.num_envs != need:
            raise ValueError(f"BatchedARS needs 2 * n_delta * n_eval_episodes = {need} env copies, got {env.num_envs}")
        self._check_policy()

    def _check_policy(self):
        layers = [m for m in self.policy.action_net.modules() if isinstance(m, th.nn.Linear)]
        if len(layers) != 1 or layers[0].bias is not None or self.policy.squash_output:
            raise ValueError('BatchedARS batches the linear policy only: policy="LinearPolicy" (no bias, no squashing)')
        self._n_act, self._n_obs = layers[0].weight.shape

    def set_random_seed(self, seed=None):
        """SB3's seeding, and the generator of the candidates' initial states from the same seed
        (``train.py --resume`` reseeds with ``seed + num_timesteps``: a new stream of states)."""
        super().set_random_seed(seed)
        self._episode_rng = np.random.default_rng(seed)

    def _setup_learn(self, total_timesteps, callback=None, reset_num_timesteps=True, *args, **kwargs):
        out = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, *args, **kwargs)
        if reset_num_timesteps or self.copy_steps is None:  # (num_timesteps is 0 after a reset)
            self.copy_steps = self.num_timesteps / self.n_envs if self.num_timesteps else 0
        return out

    def _update_current_progress_remaining(self, num_timesteps, total_timesteps):
        # ARS.learn passes the steps of this call, not the target step count that _setup_learn
        # made of them: on a continued run (reset_num_timesteps=False) the progress went
        # negative and a "lin_" schedule gave a negative learning rate
        super()._update_current_progress_remaining(num_timesteps, self._total_timesteps)

    def learn(self, total_timesteps, callback=None, log_interval=1, tb_log_name="ARS", reset_num_timesteps=True, async_eval=None,
              progress_bar=False):
        """sb3-contrib's ``ARS.learn`` (the same loop, the same arguments), ended also before the next
        iteration once a callback sets :attr:`stop_requested` (a wall-clock budget: ARS's
        ``on_step`` returning False would cut an iteration's episodes and still make its update)."""
        self.stop_requested = False
        total_steps, callback = self._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        callback.on_training_start(locals(), globals())
        while self.num_timesteps < total_steps and not self.stop_requested:
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            self._do_one_update(callback, async_eval)
            if log_interval is not None and self._n_updates % log_interval == 0:
                self.dump_logs()
        if async_eval is not None:
            async_eval.close()
        callback.on_training_end()
        return self

    def _do_one_update(self, callback, async_eval):
        super()._do_one_update(callback, async_eval)
        if self.zero_time_weights:
            # (the policy's weight is a view of ``weights`` after load_from_vector, as it was when
            # the study zeroed the policy's alone: both are set, and the policy loaded again)
            with th.no_grad():
                self.weights.view(self._n_act, self._n_obs)[:, -2:] = 0.0
            self.policy.load_from_vector(self.weights.cpu())

    def evaluate_candidates(self, candidate_weights, callback, async_eval):
        env = self.env
        n_cand, n_ep = self.pop_size, self.n_eval_episodes
        W = candidate_weights.detach().cpu().numpy().astype(np.float64).reshape(n_cand, self._n_act, self._n_obs)
        # copy c * n_ep + e flies candidate c; +delta (c < n_delta) and -delta share initial states
        seeds = self._episode_rng.integers(0, 2**31 - 1, size=(self.n_delta, n_ep))
        mirror = seeds if self.common_random_numbers else self._episode_rng.integers(0, 2**31 - 1, size=seeds.shape)
        env.set_seeds(np.concatenate([seeds, mirror]).ravel().tolist())
        obs = env.reset().astype(np.float64)
        owner = np.repeat(np.arange(n_cand), n_ep)
        Wc = W[owner]
        returns = np.zeros(env.num_envs)
        lengths = np.zeros(env.num_envs, dtype=np.int64)
        alive = np.ones(env.num_envs, dtype=bool)
        by_settling = self.objective == "settling_time"
        if by_settling:
            from scole_gym.evaluation import TOLERANCE_DEG

            tol = TOLERANCE_DEG  # the evaluation's band (not a curriculum's tolerance_deg)
            # the last sample out of the band: 0 the reset's, -1 none (settling_time: times[0])
            last_out = np.where(env.last_pointing_error_deg <= tol, -1, 0).astype(np.int64)
            diverged = np.zeros(env.num_envs, dtype=bool)
        self.ep_info_buffer = []
        callback.on_rollout_start()
        while alive.any():
            act = np.clip(np.einsum("nij,nj->ni", Wc, obs), -1.0, 1.0).astype(np.float32)
            obs, reward, done, _ = env.step(act)
            obs = obs.astype(np.float64)
            returns += np.where(alive, reward, 0.0)
            lengths += alive
            if by_settling:
                out = alive & ~(env.last_pointing_error_deg <= tol)  # (a NaN error is out of the band, as settling_time counts it)
                last_out = np.where(out, lengths, last_out)
                diverged |= alive & env.last_diverged  # the env's own flag (the evaluation's: an infinite settling time)
            self.num_timesteps += int(alive.sum())
            self.copy_steps = (self.copy_steps or 0) + 1  # (every copy stepped; None: called outside learn)
            alive &= ~done
            if callback.on_step() is False:
                break
        self._mimic_monitor_wrapper(returns, lengths)
        callback.on_rollout_end()
        if by_settling:
            dt = float(env.task.dt)
            settle = (last_out + 1) * dt  # settling_time: the first sample of the final run in the band
            worst = (env.task.max_steps + 1) * dt
            settle = np.where(diverged, 2.0 * worst, settle)
            return th.as_tensor(-settle.reshape(n_cand, n_ep).mean(axis=1), dtype=th.float32, device=self.device)
        per_cand = returns.reshape(n_cand, n_ep).sum(axis=1) + self.alive_bonus_offset * lengths.reshape(n_cand, n_ep).sum(axis=1)
        return th.as_tensor(per_cand, dtype=th.float32, device=self.device)
