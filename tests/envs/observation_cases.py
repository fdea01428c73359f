"""The episodes of the observation record (tests/envs/data/observation_record.json): each an env,
how it is built and flown, and the seeded random actions it is flown with.  Shared by the record's
generator (tests/envs/make_observation_record.py, which ran on main's code at e1aff98, when the env
itself observed ``asinh(value / scale) / asinh(1000)``) and its test (tests/envs/test_observation_units.py,
which builds the same envs from the new code: the env observing linear units under the asinh
wrapper).

A case is ``(name, kind, env_id, env_kwargs, n_envs, steps, extra)``: ``kind`` "single" (``gym.make``),
"vector" (the native vector env, ``gym.make_vec(..., vectorization_mode="vector_entry_point")``,
autoreset), "batched" (:class:`agents.batched.BatchedVecEnv` with ``extra["transform"]``) or
"make_env" (:func:`agents.factory.make_env` with ``extra``'s transform and residual); ``steps``:
the most steps flown (a single env's episode ends sooner where it terminates or truncates)."""

import hashlib

import numpy as np

ORBIT, LAB = "scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0"
#: the actions' authority (a fraction of the limits): enough to move the state well off the nominal
AUTHORITY = 0.5

CASES = (
    ("orbit", "single", ORBIT, {"randomize": {"initial": 1.0}}, 1, 2000, {}),
    ("orbit-nonlinear", "single", ORBIT, {"dynamics": "nonlinear", "randomize": {"initial": 1.0}}, 1, 300, {}),
    ("lab", "single", LAB, {"randomize": {"initial": 1.0}}, 1, 2000, {}),
    ("orbit-sensors", "single", ORBIT, {"observation": "sensors"}, 1, 400, {}),
    ("orbit-hard", "single", ORBIT, {"challenge": "hard"}, 1, 200, {}),
    ("orbit-target", "single", ORBIT, {"maneuver": {"axis": "random", "angle_deg": [5.0, 30.0], "n": 2, "seed": 3},
                                       "observe_target": True}, 1, 200, {}),
    ("orbit-none", "single", ORBIT, {"reference": "none"}, 1, 400, {}),
    ("orbit-diverges", "single", ORBIT, {"reference": "none"}, 1, 5000, {"bias": 1.0}),
    ("lab-diverges", "single", LAB, {"reference": "none", "dynamics": "nonlinear"}, 1, 5000, {"bias": 1.0}),
    ("orbit-vector", "vector", ORBIT, {"randomize": {"initial": 1.0}, "max_time_s": 10.0}, 3, 450, {}),
    ("lab-vector-sensors-hard", "vector", LAB, {"observation": "sensors", "challenge": "hard", "max_time_s": 4.0}, 2, 200, {}),
    ("orbit-batched-asinh", "batched", ORBIT, {"randomize": {"initial": 1.0}, "max_time_s": 10.0}, 3, 450, {"transform": "asinh"}),
    ("orbit-batched-linear", "batched", ORBIT, {"randomize": {"initial": 1.0}, "max_time_s": 10.0}, 3, 450, {"transform": "linear"}),
    ("lab-batched-linear-target", "batched", LAB, {"maneuver": {"axis": "random", "angle_deg": [5.0, 30.0], "n": 3, "seed": 1},
                                                   "max_time_s": 4.0}, 2, 200, {"transform": "linear"}),
    ("orbit-make-env-linear", "make_env", ORBIT, {"randomize": {"initial": 1.0}}, 1, 400, {"transform": "linear"}),
    ("orbit-make-env-asinh-stack", "make_env", ORBIT, {"randomize": {"initial": 1.0}}, 1, 400,
     {"transform": "asinh", "frame_stack": 2, "past_actions": 1}),
    ("orbit-make-env-residual-lqr", "make_env", ORBIT, {"randomize": {"initial": 1.0}}, 1, 400,
     {"transform": "linear", "residual": {"base": "lqr", "scale": 0.1}}),
    ("orbit-make-env-residual-lqg", "make_env", ORBIT, {"observation": "sensors", "randomize": {"initial": 1.0}}, 1, 400,
     {"transform": "asinh", "residual": {"base": "lqg", "scale": 0.1}}),
    ("lab-make-env-residual-time-optimal", "make_env", LAB, {"reference": "none", "challenge": "easy"}, 1, 400,
     {"transform": "linear", "residual": {"base": "time-optimal", "scale": 0.02}}),
)


def actions(seed, n_envs, n_act, steps, bias=0.0):
    """The case's actions: ``bias`` plus uniform in [-AUTHORITY, AUTHORITY] (the env clips them to
    [-1, 1]; a bias of 1 drives the attitude off until the episode diverges), (steps, n_envs,
    n_act) float32, from ``np.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return (bias + AUTHORITY * rng.uniform(-1.0, 1.0, (steps, n_envs, n_act))).astype(np.float32)


def digest(obs):
    """The first 16 hex digits of the sha256 of an observation (or batch) as float32 bytes, with
    its shape (a change of either is a different digest)."""
    a = np.ascontiguousarray(obs, dtype=np.float32)
    if a.dtype != np.float32 or np.asarray(obs).dtype != np.float32:
        raise TypeError(f"an observation must be float32, got {np.asarray(obs).dtype}")
    return hashlib.sha256(repr(a.shape).encode() + a.tobytes()).hexdigest()[:16]


#: every so many observations of an episode are kept as numbers (:func:`fly`'s ``samples``)
SAMPLE_EVERY = 25


def arithmetic_probe():
    """The digest of float32 ``arcsinh``, float64 ``sinh`` and ``exp`` and a matrix product on
    fixed inputs: equal on two machines when they do this arithmetic alike (the CPU's vector
    kernels, the BLAS), so that a closed loop flown on both gives the same bits."""
    x = np.linspace(-1e4, 1e4, 4099, dtype=np.float32)
    a = np.sin(np.arange(64 * 28, dtype=np.float64)).reshape(64, 28)
    b = np.cos(np.arange(28 * 36, dtype=np.float64)).reshape(28, 36)
    parts = (np.arcsinh(x), np.sinh(x.astype(np.float64) / 2e3), np.exp(-np.abs(x.astype(np.float64)) / 1e3), a @ b)
    return hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest()[:16]


def fly(make, case, seed=0, samples=None):
    """The digests of every observation of ``case`` flown from ``reset(seed=seed)`` (the vector
    kinds: every step's batch) with :func:`actions` of ``seed``: ``make(case)`` builds the env
    (the caller's code: old or new), which returns observations as its kind does.  ``samples``
    (a list): every :data:`SAMPLE_EVERY`-th observation is appended to it as a nested list of
    floats (the numbers, to compare where the arithmetic is another machine's)."""
    name, kind, env_id, kw, n, steps, extra = case
    env = make(case)
    out = _Digests(samples)
    if kind in ("single", "make_env"):
        obs, _ = env.reset(seed=seed)
        acts = actions(seed, 1, env.action_space.shape[0], steps, extra.get("bias", 0.0))
        out.append(obs)
        for k in range(steps):
            obs, _, terminated, truncated, _ = env.step(acts[k, 0])
            out.append(obs)
            if terminated or truncated:
                break
    elif kind == "vector":
        obs, _ = env.reset(seed=seed)
        acts = actions(seed, n, env.single_action_space.shape[0], steps)
        out.append(obs)
        for k in range(steps):
            obs = env.step(acts[k])[0]
            out.append(obs)
    else:  # batched: SB3's VecEnv
        env.seed(seed)
        obs = env.reset()
        acts = actions(seed, n, env.action_space.shape[0], steps)
        out.append(obs)
        for k in range(steps):
            obs, _, done, infos = env.step(acts[k])
            out.append(obs)
            for i in np.flatnonzero(done):
                out.append(infos[i]["terminal_observation"])
    env.close()
    return list(out)


class _Digests(list):
    """The digests of an episode's observations, every :data:`SAMPLE_EVERY`-th also kept in ``samples``."""

    def __init__(self, samples):
        super().__init__()
        self.samples = samples

    def append(self, obs):
        if self.samples is not None and len(self) % SAMPLE_EVERY == 0:
            self.samples.append(np.asarray(obs, dtype=np.float32).astype(np.float64).tolist())
        super().append(digest(obs))
