"""One residual rule (:class:`agents.residual.ResidualPipeline`) on every path: the single
training env's :class:`~agents.residual.ResidualWrapper`, the batched env
(:class:`~agents.batched.BatchedVecEnv`), a loaded shipped agent
(:meth:`~agents.inference.LoadedAgent.predict`) and the learnability study's policy
(``benchmarks.learnability._Policy``) give the same applied action, bit for bit, on the same
observation and policy action (three shipped runs: a residual over TimeOptimal, one over LQG on
the sensors (a filter: one base per copy of the batch), a pure policy of reduced authority); and
the rule gives hand-computed numbers for a base action, a policy action and a scale (the
saturation and a pure policy's authority, above 1 too) on the pipeline and the single env's wrapper."""

import os

import gymnasium as gym
import numpy as np
import pytest

import agents
from agents.batched import BatchedVecEnv
from agents.factory import make_env
from agents.residual import ResidualPipeline
from benchmarks.learnability import _Policy

RUNS = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs", "results", "learned", "runs")
SEEDS = (5000, 5001)
STEPS = 40


class _Copy:
    """One copy's other paths, fed the observation the path under test saw: the policy's own
    action (a loaded agent's copy), the loaded agent's predict and the study's policy."""

    def __init__(self, agent, kw):
        plain = lambda: gym.make(agent.env_id, disable_env_checker=True, **kw)  # noqa: E731
        self.policy, self.loaded = agent.for_env(plain()), agent.for_env(plain())
        self.action = None
        self.study = _Policy(lambda o: self.action, agent.residual["scale"], "asinh", agent.residual["base"]).for_env(plain())
        for c in (self.policy, self.loaded, self.study):
            c.reset()

    def step(self, obs):
        """The policy's action for ``obs`` and what the other paths apply: (a, loaded, study)."""
        self.action = self.policy.policy_action(obs)
        return self.action, self.loaded.predict(obs)[0], self.study.predict(obs)[0]


@pytest.mark.parametrize("run", ["ars_residual_s0", "ars_sensors_s0", "ars_pure_s0"])
def test_every_path_applies_the_same_action(run):
    agent = agents.load(os.path.join(RUNS, run))
    kw = dict(agent.env_kwargs)
    # the single training env (ResidualWrapper) on each seed
    for seed in SEEDS:
        env = make_env(agent.env_id, kw, agent.residual).env  # (under the policy's observation transform)
        assert isinstance(env, agents.ResidualWrapper)
        other = _Copy(agent, kw)
        obs, _ = env.reset(seed=seed)
        for t in range(STEPS):
            a, loaded, study = other.step(obs)
            obs, _, te, tr, info = env.step(a)
            applied = info["residual"]["applied"]
            assert applied.dtype == np.float32
            for name, got in (("loaded", loaded), ("study", study)):
                assert np.array_equal(applied, got), (run, seed, t, name, applied, got)
            assert not (te or tr)
    # the batched env: each copy's row of what it steps the task with
    venv = BatchedVecEnv(agent.env_id, len(SEEDS), kw, agent.residual)
    if run == "ars_sensors_s0":  # LQG's filter: a base per copy
        assert venv.pipeline.bases is not None and len(venv.pipeline.bases) == len(SEEDS)
        assert venv.pipeline.bases[0] is not venv.pipeline.bases[1]
    else:
        assert venv.pipeline.bases is None
    stepped, task_step = [], venv.task.step
    venv.task.step = lambda action, *args, **kwargs: stepped.append(np.array(action)) or task_step(action, *args, **kwargs)
    venv.set_seeds(list(SEEDS))
    venv.reset()
    others = [_Copy(agent, kw) for _ in SEEDS]
    for t in range(STEPS):
        obs = venv.env_observation  # (the env's own: what the loaded agent and the study are given)
        rows = [o.step(obs[i]) for i, o in enumerate(others)]
        _, _, done, _ = venv.step(np.stack([r[0] for r in rows]))
        assert stepped[-1].dtype == np.float32 and not done.any()
        for i, (_, loaded, study) in enumerate(rows):
            for name, got in (("loaded", loaded), ("study", study)):
                assert np.array_equal(stepped[-1][i], got), (run, "batched", t, i, name)
    if agent.residual["base"] is not None:
        assert np.abs(stepped[-1]).max() > 0


def test_the_pipeline_resets_its_copies_and_checks_its_scale():
    class Count:
        def __init__(self):
            self.resets = 0

        def reset(self):
            self.resets += 1

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full(np.shape(obs)[-1:], 0.5, np.float32), state

    base = Count()
    pipe = ResidualPipeline(base, 0.5, 1, copies=3)
    assert [b.resets for b in pipe.bases] == [1, 1, 1] and all(b is not base for b in pipe.bases)
    pipe.reset([0, 2])
    assert [b.resets for b in pipe.bases] == [2, 1, 2]
    b, applied = pipe.apply(np.zeros((3, 1)), np.array([[1.0], [3.0], [-3.0]], np.float32))
    np.testing.assert_array_equal(b, np.full((3, 1), 0.5, np.float32))
    np.testing.assert_array_equal(applied, np.array([[1.0], [1.0], [0.0]], np.float32))
    single = ResidualPipeline(None, [0.5, 2.0], 2)
    assert single.apply(np.zeros(4), np.array([1.0, -0.25]))[0] is None
    np.testing.assert_array_equal(single.apply(np.zeros(4), np.array([1.0, -0.25]))[1], np.array([0.5, -0.5], np.float32))
    for bad in (2.5, -0.1, [0.1, 0.2, 0.3], np.nan):
        with pytest.raises(ValueError, match="residual scale="):
            ResidualPipeline(None, bad, 2)


class _Constant:
    """A base that commands ``action`` whatever it observes."""

    def __init__(self, action):
        self.action = np.asarray(action, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.action, state

    def reset(self):
        pass


#: (base action or None, policy action, scale, applied): numbers by hand
BY_HAND = [
    # base + 0.2 a: 0.5 + 0.1, -0.25 + 0.1, 0 + 0.2 (a clipped to -1: -0.2), 0.9 + 0.2 saturates at 1, -0.9 - 0.2 at -1
    ([0.5, -0.25, 0.0, 0.9, -0.9], [0.5, 0.5, -3.0, 1.0, -1.0], 0.2, [0.6, -0.15, -0.2, 1.0, -1.0]),
    # per actuator: 0.5 + 0.5 * 1, 0 + 0 * 1, -1 + 2 * 0.25, 0.25 + 1 * -0.5, 1 + 0.1 * 1 saturates
    ([0.5, 0.0, -1.0, 0.25, 1.0], [1.0, 1.0, 0.25, -0.5, 1.0], [0.5, 0.0, 2.0, 1.0, 0.1], [1.0, 0.0, -0.5, -0.25, 1.0]),
    # a pure policy of authority 0.5: half the clipped action
    (None, [0.5, -2.0, 1.0, 0.0, 0.25], 0.5, [0.25, -0.5, 0.5, 0.0, 0.125]),
    # a pure policy of authority 2: twice the clipped action, saturated at the limits
    (None, [0.75, -0.75, 0.25, 1.5, -2.0], 2.0, [1.0, -1.0, 0.5, 1.0, -1.0]),
]


@pytest.mark.parametrize("base, action, scale, want", BY_HAND)
def test_the_rule_gives_the_hand_computed_action(base, action, scale, want):
    want = np.asarray(want, np.float32)
    pipe = ResidualPipeline(None if base is None else _Constant(base), scale, 5)
    got = pipe.apply(np.zeros(10), np.asarray(action, np.float32))[1]
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=2e-7, atol=0)  # (float32: 0.6 is 0.5f + 0.2f * 0.5f)
    assert np.array_equal(got[np.abs(want) == 1.0], want[np.abs(want) == 1.0])  # the saturation exactly
    # the single env's wrapper (None: its ZeroController) applies the same
    env = agents.ResidualWrapper(gym.make("scole_gym/OrbitSlew-v0", maneuver="roll20", n_modes=3),
                                 None if base is None else _Constant(base), scale)
    env.reset(seed=0)
    applied = env.step(np.asarray(action, np.float32))[4]["residual"]["applied"]
    np.testing.assert_allclose(applied, want, rtol=2e-7, atol=0)


@pytest.mark.parametrize("transform", ["asinh", "linear"])
@pytest.mark.parametrize("base", ["lqr", None])
def test_a_residual_over_a_transformed_env_is_refused(transform, base):
    # the base reads the env's own observation (linear units); over a transform wrapper it would
    # read the asinh numbers (or their round trip) as linear units, silently
    env = make_env("scole_gym/OrbitSlew-v0", {"maneuver": "roll20", "n_modes": 3}, observation_transform=transform)
    with pytest.raises(ValueError, match=r"Asinh(Observation|RoundTrip).*make_env\(\.\.\., residual=\.\.\.\)"):
        agents.ResidualWrapper(env, base, 0.1)
    # under the wrapper's own wrappers too, and inside: the transform over the residual is the order
    with pytest.raises(ValueError, match="transform"):
        agents.ResidualWrapper(gym.wrappers.ClipReward(env, -1.0, 1.0), base, 0.1)
    ok = make_env("scole_gym/OrbitSlew-v0", {"maneuver": "roll20", "n_modes": 3}, {"base": base, "scale": 0.1},
                  observation_transform=transform)
    ok.reset(seed=0)
