"""Every baseline built by ``from_env`` after a reset of a maneuver distribution env flies the
episode's maneuver as it flies that maneuver fixed, on a record of the same length.

A distribution env (``maneuver=[...]``) observes the target (``observe_target``, three entries
after the two time entries) and runs the library's record (``max_time_s`` of its longest slew).
A baseline reads its step index from the observation's ``t / max_time_s`` entry, whose place is
the problem's layout (``SlewProblem.time_index``).  The reference flight is the same maneuver as a
fixed maneuver with the distribution's ``max_time_s`` (no target entries): the same design, the
same plant, the same record.  Judged: the settling time of :func:`scole_gym.evaluation.evaluate`
within one control step (the resolution of a settling time: a flight that is the same up to
rounding crosses the band at the same sample, or one sample off where the error grazes it), the
record's length exactly, and for the noise-free controllers (``observation="state"``) the final
pointing error within 1e-3 relative (what the replays of the shipped models allow for rounding,
``tests/sensitivity.py``); LQG reads noisy sensors, and a distribution's reset draws the maneuver
first, so its noise stream is shifted by one draw and only its settling time is compared.

Every baseline of ``baselines.BASELINES`` with the options the comparisons fly it with
(``ENV_OPTIONS``), and the open-loop bang-bang on ``reference="none"`` (its command table is
indexed by the step), on both configurations and both dynamics; then the gymnasium vector env and
the SB3 batched env (one copy each: a baseline plans one maneuver) on the perturbation dynamics.
The library is two small slews (orbit and laboratory: 6 and 8 deg, 4 modes), the drawn one not the
longest, so that the record is the library's, longer than the maneuver's own default.  TimeOptimal's
plans (its LP and, on the nonlinear dynamics, its convexification) take a few seconds at these
angles (about 4 s for the orbit's nonlinear one, the costliest) and the fixed flight's plan of the
same maneuver and horizon is served from the session's caches, so every case flies it.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from baselines import BASELINES, ENV_OPTIONS, make_baseline
from scole_gym.envs.problem import problem_of
from scole_gym.evaluation import evaluate, settling_time

CONFIGS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
DYNAMICS = ("perturbation", "nonlinear")
#: the library: the episode flies the first (an axis with every component but x, not the longest slew)
LIBRARY = [((0.0, 0.6, 0.8), 6.0), ((1.0, 0.0, 0.0), 8.0)]
DRAWN = 0
#: (label, name, env options): every baseline as the comparisons fly it, and the open-loop table
CASES = [(name, name, dict(ENV_OPTIONS.get(name, {}))) for name in BASELINES] + [
    ("bang-bang-open-loop", "bang-bang", {"reference": "none"})
]
#: the final pointing error's relative tolerance for the noise-free controllers (module docstring)
FINAL_RTOL = 1e-3


def _kwargs(options, dynamics):
    return {**options, "dynamics": dynamics, "n_modes": 4}


def _seed_drawing(env_id, kwargs, which=DRAWN):
    """The first reset seed whose episode flies the library's maneuver ``which``."""
    env = gym.make(env_id, maneuver=LIBRARY, **kwargs)
    for seed in range(1000):
        env.reset(seed=seed)
        if int(env.unwrapped.task.m_idx[0]) == which:
            return seed, env.unwrapped.task.max_time_s
    raise AssertionError(f"no seed in 0..999 draws maneuver {which}")


def _same_flight(dist, fixed, dt, noisy, what):
    """The judgement of the module docstring, on two flights' (settling time, record steps, final error)."""
    (ts_d, n_d, e_d), (ts_f, n_f, e_f) = dist, fixed
    msg = f"{what}: distribution {ts_d} s ({n_d} steps, final {e_d:.4g} deg), fixed {ts_f} s ({n_f} steps, final {e_f:.4g} deg)"
    assert n_d == n_f, msg
    if math.isinf(ts_f):
        assert math.isinf(ts_d), msg
    else:
        assert abs(ts_d - ts_f) <= dt * (1 + 1e-9), msg
    if not noisy:
        assert e_d == pytest.approx(e_f, rel=FINAL_RTOL, abs=1e-12), msg


def _episode(ep):
    return ep["settling_time_s"], ep["n_steps"], ep["final_pointing_error_deg"]


@pytest.mark.slow
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("config", list(CONFIGS))
@pytest.mark.parametrize("label, name, options", CASES, ids=[c[0] for c in CASES])
def test_baseline_flies_a_drawn_maneuver_as_the_fixed_one(label, name, options, config, dynamics):
    kw = _kwargs(options, dynamics)
    seed, max_time_s = _seed_drawing(CONFIGS[config], kw)
    build = lambda env: make_baseline(name, env)  # noqa: E731  (after every reset: the episode's maneuver)
    dist = evaluate(build, config, seed=seed, env_kwargs={**kw, "maneuver": LIBRARY}, progress=False).episodes[0]
    fixed = evaluate(build, config, seed=seed, env_kwargs={**kw, "maneuver": LIBRARY[DRAWN], "max_time_s": max_time_s},
                     progress=False).episodes[0]
    assert np.allclose(dist["maneuver"][0], np.asarray(LIBRARY[DRAWN][0]) / np.linalg.norm(LIBRARY[DRAWN][0]))
    assert dist["maneuver"][1] == LIBRARY[DRAWN][1] and dist["record_length_s"] == fixed["record_length_s"]
    if label not in ("bang-bang", "bang-bang-open-loop"):  # (the open-loop slews settle nowhere: their final errors are compared)
        assert math.isfinite(fixed["settling_time_s"]), f"{label} does not settle the fixed maneuver: {_episode(fixed)}"
    dt = gym.make(CONFIGS[config], maneuver=LIBRARY[DRAWN], **kw).unwrapped.task.dt
    _same_flight(_episode(dist), _episode(fixed), dt, kw.get("observation") == "sensors", f"{label} {config} {dynamics}")


def _fly_vector(venv, name, reset, step):
    """(settling time, steps, final error) of copy 0 of the one-copy vector env ``venv`` under the
    baseline ``name`` built by ``from_env`` after ``reset()`` (which returns the first observation
    and pointing error); ``step(ctrl, obs)`` returns (obs, time, pointing error, done)."""
    obs, pe0 = reset()
    ctrl = make_baseline(name, venv)
    ctrl.reset()
    times, errors = [0.0], [pe0]
    while True:
        obs, t, pe, done = step(ctrl, obs)
        times.append(t)
        errors.append(pe)
        if done:
            return settling_time(np.array(times), np.array(errors)), len(times) - 1, errors[-1]


def _gym_vector(env_id, kwargs, seed, name):
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", terminate_on_settle=False, **kwargs)

    def reset():
        obs, info = venv.reset(seed=seed)
        return obs, float(info["pointing_error_deg"][0])

    def step(ctrl, obs):
        obs, _, terminated, truncated, info = venv.step(ctrl.predict(obs)[0])
        return obs, float(info["time_s"][0]), float(info["pointing_error_deg"][0]), bool(terminated[0] or truncated[0])

    return _fly_vector(venv, name, reset, step)


def _batched(env_id, kwargs, seed, name):
    pytest.importorskip("stable_baselines3")
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv(env_id, 1, {**kwargs, "terminate_on_settle": False}, info_keys=("time_s", "pointing_error_deg"))
    venv.seed(seed)

    def reset():  # (the controller flies the env's own observation: env_observation, not the policy's transformed one)
        venv.reset()
        return venv.env_observation, float(venv.task.measure(np.zeros((1, 5)), update=False)["pointing_error_deg"][0])

    def step(ctrl, obs):
        _, _, done, infos = venv.step(ctrl.predict(obs)[0])
        return venv.env_observation, float(infos[0]["time_s"]), float(infos[0]["pointing_error_deg"]), bool(done[0])

    return _fly_vector(venv, name, reset, step)


@pytest.mark.slow
@pytest.mark.parametrize("vector", ["gymnasium", "batched"])
@pytest.mark.parametrize("config", list(CONFIGS))
@pytest.mark.parametrize("label, name, options", CASES, ids=[c[0] for c in CASES])
def test_baseline_flies_a_drawn_maneuver_in_a_vector_env(label, name, options, config, vector):
    kw = _kwargs(options, "perturbation")
    env_id = CONFIGS[config]
    seed, max_time_s = _seed_drawing(env_id, kw)
    fly = _gym_vector if vector == "gymnasium" else _batched
    dist = fly(env_id, {**kw, "maneuver": LIBRARY}, seed, name)
    fixed = fly(env_id, {**kw, "maneuver": LIBRARY[DRAWN], "max_time_s": max_time_s}, seed, name)
    # and the single env's evaluation of the fixed maneuver: the same flight
    single = evaluate(lambda env: make_baseline(name, env), config, seed=seed,
                      env_kwargs={**kw, "maneuver": LIBRARY[DRAWN], "max_time_s": max_time_s}, progress=False).episodes[0]
    dt = gym.make(env_id, maneuver=LIBRARY[DRAWN], **kw).unwrapped.task.dt
    noisy = kw.get("observation") == "sensors"
    _same_flight(dist, fixed, dt, noisy, f"{label} {config} {vector}")
    _same_flight(fixed, _episode(single), dt, noisy, f"{label} {config} {vector} against the single env")


@pytest.mark.parametrize("observation", ["state", "sensors"])
@pytest.mark.parametrize("maneuver", [LIBRARY, LIBRARY[DRAWN]], ids=["library", "fixed"])
def test_the_problem_states_the_observation_layout(maneuver, observation):
    """``SlewProblem.time_index`` and ``obs_dim`` are where the env writes ``t / max_time_s`` and
    how many entries it writes, with and without the target's three."""
    env = gym.make("scole_gym/OrbitSlew-v0", maneuver=maneuver, n_modes=4, observation=observation)
    obs, _ = env.reset(seed=1)
    for _ in range(7):
        obs, *_, info = env.step(np.zeros(env.action_space.shape, np.float32))
    problem = problem_of(env)
    assert obs.shape == (problem.obs_dim,) == env.observation_space.shape
    assert problem.observe_target == isinstance(maneuver, list) and problem.n_target == 3 * problem.observe_target
    assert obs[problem.time_index] == pytest.approx(info["time_s"] / problem.max_time_s, rel=1e-6)
    ctrl = make_baseline("lqg" if observation == "sensors" else "tracking-lqr", env)
    assert ctrl.step_index(obs) == 7


def test_an_observation_of_another_layout_is_a_value_error():
    """A baseline built for a distribution env refuses a fixed env's observation (no target
    entries): its time entry would be read from the wrong place."""
    dist = gym.make("scole_gym/OrbitSlew-v0", maneuver=LIBRARY, n_modes=4)
    dist.reset(seed=0)
    fixed = gym.make("scole_gym/OrbitSlew-v0", maneuver=LIBRARY[DRAWN], n_modes=4)
    obs, _ = fixed.reset(seed=0)
    ctrl = make_baseline("tracking-lqr", dist)
    n = problem_of(dist).obs_dim
    with pytest.raises(ValueError, match=rf"observation has shape \({n - 3},\); allowed: {n} entries per row"):
        ctrl.predict(obs)
    with pytest.raises(ValueError, match=rf"observation has shape \(2, {n - 3}\); allowed: {n} entries per row"):
        ctrl.predict(np.stack([obs, obs]))
