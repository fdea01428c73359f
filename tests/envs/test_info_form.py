"""The ``info`` of every env is of one form: numbers, numpy arrays (not of object dtype) and dicts
of them, with the same keys in the single env, Gymnasium's ``SyncVectorEnv`` / ``AsyncVectorEnv``
over it, the native vector env and ``agents.batched.BatchedVecEnv``; a vector env's is the single
envs' stacked as Gymnasium stacks them (``VectorEnv._add_info``: an array of one row per copy, and
a bool mask ``_key`` beside each entry, in a nested dict too), so that a reader that turns every
leaf into a tensor (TorchRL's) takes it.
"""

import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import gymnasium as gym

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs.maneuvers import maneuver_key, pair_of_info

ENV_ID = "scole_gym/LabSlew-v0"
#: the single-env and vector-env checks run on both configurations
ENV_IDS = ("scole_gym/OrbitSlew-v0", ENV_ID)
N = 3
#: options that take every path that builds an info: the fast step, the batched step (sensors),
#: a continuous distribution (nonlinear), a library with a band set (``tolerance_deg``: its
#: resets' ``options``, :data:`OPTIONS`)
CASES = {
    "fast step": {"n_modes": 2},
    "batched step": {"n_modes": 2, "observation": "sensors"},
    "continuous": {"n_modes": 2, "dynamics": "nonlinear", "maneuver": {"axis": "random", "angle_deg": [5.0, 10.0],
                                                                        "n": "continuous"}},
    "library, band": {"n_modes": 2, "maneuver": ["roll20", ((0.0, 1.0, 1.0), 8.0)]},
}
#: each case's reset options (the band of its episodes)
OPTIONS = {"library, band": {"tolerance_deg": 2.0}}
NUMBER = (bool, int, float, np.bool_, np.number)


def _check_form(info, path="info"):
    """Assert every value of ``info`` is a number, a numeric array or a dict of them."""
    assert isinstance(info, dict), f"{path} is {type(info).__name__}, not a dict"
    for key, val in info.items():
        where = f"{path}[{key!r}]"
        if isinstance(val, dict):
            _check_form(val, where)
        elif isinstance(val, np.ndarray):
            assert val.dtype.kind in "biuf", f"{where} is an array of dtype {val.dtype}"
        else:
            assert isinstance(val, NUMBER), f"{where} is a {type(val).__name__}: {val!r}"


def _signature(info):
    """``{key: (dtype, shape) or the nested dict's}``, in the info's own key order."""
    return {k: _signature(v) if isinstance(v, dict) else (np.asarray(v).dtype, np.shape(v)) for k, v in info.items()}


def _stacked(sig, n):
    """The signature Gymnasium's vector envs make of ``n`` single envs' info of signature ``sig``."""
    out = {}
    for key, val in sig.items():
        out[key] = _stacked(val, n) if isinstance(val, dict) else (val[0], (n, *val[1]))
        out[f"_{key}"] = (np.dtype(bool), (n,))
    return out


def _leaves(info, path=()):
    for key, val in info.items():
        if isinstance(val, dict):
            yield from _leaves(val, path + (key,))
        else:
            yield path + (key,), val


def _row(info, i):
    """Copy ``i``'s entries of a vector env's info, without the masks."""
    return {k: _row(v, i) if isinstance(v, dict) else v[i] for k, v in info.items() if not k.startswith("_")}


def _close(a, b, what):
    """The same values (the batch's products may round otherwise than the single env's)."""
    assert list(_leaves(a)) and [p for p, _ in _leaves(a)] == [p for p, _ in _leaves(b)], what
    for (path, x), (_, y) in zip(_leaves(a), _leaves(b)):
        x, y = np.asarray(x), np.asarray(y)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12, err_msg=f"{what} {path}")
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"{what} {path}")


def _actions(n_act, steps=2):
    return np.random.default_rng(0).uniform(-0.5, 0.5, (steps, N, n_act)).astype(np.float32)


# ---- the checks themselves can fail ----------------------------------------------------------
def test_the_form_check_refuses_a_tuple_and_an_object_array():
    with pytest.raises(AssertionError, match=r"info\['maneuver'\] is a tuple"):
        _check_form({"maneuver": ((1.0, 0.0, 0.0), 20.0)})
    stacked = np.full(2, None, dtype=object)  # (what Gymnasium's vector envs made of the tuple)
    with pytest.raises(AssertionError, match=r"info\['maneuver'\] is an array of dtype object"):
        _check_form({"maneuver": stacked})
    with pytest.raises(AssertionError, match=r"info\['m'\]\['axis'\] is a list"):
        _check_form({"m": {"axis": [1.0, 0.0, 0.0]}})


# ---- the single env --------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("case", list(CASES))
def test_single_env_info_is_numbers_arrays_and_dicts(case, env_id):
    env = gym.make(env_id, **CASES[case])
    _, info = env.reset(seed=1, options=OPTIONS.get(case))
    infos = [info] + [env.step(a[0])[-1] for a in _actions(env.action_space.shape[0])]
    for inf in infos:
        _check_form(inf)
        assert _signature(inf) == _signature(infos[0])  # a step's info has the reset's keys and forms
        man = inf["maneuver"]
        assert list(man) == ["axis", "angle_deg", "index"]
        assert man["axis"].shape == (3,) and man["axis"].dtype == np.float64
        assert type(man["angle_deg"]) is float and type(man["index"]) is int
        np.testing.assert_allclose(np.linalg.norm(man["axis"]), 1.0, rtol=1e-12)
        task = env.unwrapped.task
        assert man["index"] == (-1 if task.continuous else task.m_idx[0])  # (a continuous distribution: no library)
        assert pair_of_info(man) == task.tables.pairs[task.m_idx[0]]
    assert ("tolerance_deg" in info) == (case in OPTIONS)
    assert infos[1]["maneuver"]["axis"] is not infos[2]["maneuver"]["axis"]  # each info its own array


# ---- the vector envs -------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("case", list(CASES))
def test_the_vector_envs_info_is_the_single_envs_stacked(case, env_id):
    """Gymnasium's SyncVectorEnv stacks the single env's info; the native vector env gives the
    same keys, masks, dtypes, shapes and values (copy i seeded s + i in both)."""
    kw = CASES[case]
    single = gym.make(env_id, **kw)
    _, info = single.reset(seed=7, options=OPTIONS.get(case))
    want = _stacked(_signature(info), N)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kw) for _ in range(N)])
    native = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kw)
    _, sinfo = sync.reset(seed=7, options=OPTIONS.get(case))
    _, ninfo = native.reset(seed=7, options=OPTIONS.get(case))
    pairs = [("reset", sinfo, ninfo)]
    for t, a in enumerate(_actions(sync.single_action_space.shape[0])):
        pairs.append((f"step {t}", sync.step(a)[-1], native.step(a)[-1]))
    for what, s, n in pairs:
        _check_form(s, f"sync {what}")
        _check_form(n, f"native {what}")
        assert _signature(s) == want, what
        assert _signature(n) == want, what
        _close(n, s, what)
        for path, val in _leaves(n):
            if path[-1].startswith("_"):
                assert val.all(), (what, path)  # every copy has every entry
    _close(_row(ninfo, 0), info, "copy 0 and the single env reset with its seed")
    task = native.unwrapped.task
    np.testing.assert_array_equal(ninfo["maneuver"]["index"], np.full(N, -1) if task.continuous else task.m_idx)
    sync.close()
    native.close()


def test_async_vector_env_stacks_the_same_info():
    kw = CASES["fast step"]
    native = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    asyn = gym.vector.AsyncVectorEnv([lambda: gym.make(ENV_ID, **kw) for _ in range(2)])
    try:
        _, ainfo = asyn.reset(seed=3)
        _, ninfo = native.reset(seed=3)
        _check_form(ainfo)
        assert _signature(ainfo) == _signature(ninfo)
        _close(ninfo, ainfo, "async reset")
    finally:
        asyn.close()
        native.close()


def test_batched_vec_env_gives_each_copy_the_single_env_form():
    pytest.importorskip("stable_baselines3")
    from agents.batched import BatchedVecEnv

    kw = CASES["library, band"]
    single = gym.make(ENV_ID, **kw)
    _, info = single.reset(seed=11, options=OPTIONS["library, band"])
    keys = list(info)
    venv = BatchedVecEnv(ENV_ID, N, kw, info_keys=keys, observation_transform="asinh")
    venv.seed(11)
    venv.set_band(**OPTIONS["library, band"])
    venv.reset()
    native = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", **kw)
    native.reset(seed=11, options=OPTIONS["library, band"])
    for a in _actions(venv.action_space.shape[0]):
        _, _, _, infos = venv.step(a)
        ninfo = native.step(a)[-1]
        for i, inf in enumerate(infos):
            _check_form(inf)
            assert _signature(inf) == _signature(info)
            np.testing.assert_array_equal(inf["maneuver"]["axis"], ninfo["maneuver"]["axis"][i])
            assert inf["maneuver"]["index"] == ninfo["maneuver"]["index"][i]
    bad = BatchedVecEnv(ENV_ID, 1, kw, info_keys=("pointing_error", "time_s"))
    bad.seed(0)
    bad.reset()
    with pytest.raises(ValueError, match="info_keys entry 'pointing_error' is not a key of the env's info"):
        bad.step(np.zeros((1, bad.action_space.shape[0]), np.float32))


def test_batched_vec_env_band_key_only_on_the_copies_with_a_band():
    """``info_keys=("tolerance_deg",)`` gives the band's entry to the copies whose episode runs with
    a set band and leaves it out of the others' infos, as each single env's info would (it had raised
    for the copies without a band); a key no info can carry still raises."""
    pytest.importorskip("stable_baselines3")
    from agents.batched import BatchedVecEnv

    kw = CASES["library, band"]
    venv = BatchedVecEnv(ENV_ID, N, kw, info_keys=("tolerance_deg", "time_s"))
    venv.seed(5)
    venv.set_band(tolerance_deg=2.0, indices=[1])
    venv.reset()
    act = np.zeros((N, venv.action_space.shape[0]), np.float32)
    for _ in range(3):
        infos = venv.step(act)[-1]
        assert [("tolerance_deg" in inf) for inf in infos] == [False, True, False]
        assert infos[1]["tolerance_deg"] == 2.0
        assert all("time_s" in inf for inf in infos)
    single = gym.make(ENV_ID, **kw)
    single.reset(seed=5)
    assert "tolerance_deg" not in single.step(act[0])[-1]  # (the single env without a band: no entry)
    bad = BatchedVecEnv(ENV_ID, 1, kw, info_keys=("cost",))  # (no challenge with loads: never in an info)
    bad.seed(0)
    bad.reset()
    with pytest.raises(ValueError, match="info_keys entry 'cost' is not a key of the env's info"):
        bad.step(act[:1])


# ---- a reader that makes tensors of it (TorchRL's, without the dependency) ---------------------
def test_every_leaf_of_every_info_is_a_tensor():
    torch = pytest.importorskip("torch")
    kw = CASES["continuous"]
    _, single = gym.make(ENV_ID, **kw).reset(seed=0)
    _, sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, **kw) for _ in range(N)]).reset(seed=0)
    _, native = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", **kw).reset(seed=0)
    for name, info, batch in (("single", single, ()), ("sync", sync, (N,)), ("native", native, (N,))):
        for path, leaf in _leaves(info):
            arr = np.asarray(leaf)
            assert arr.dtype.kind in "biuf", (name, path, arr.dtype)
            tensor = torch.as_tensor(arr)
            assert tuple(tensor.shape[: len(batch)]) == batch, (name, path, tensor.shape)


def test_tensordict_takes_the_vector_info():
    """The conversion TorchRL's ``GymEnv(id, num_envs=n)`` makes of a vector env's info."""
    tensordict = pytest.importorskip("tensordict")
    _, info = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", n_modes=2).reset(seed=0)
    td = tensordict.TensorDict(info, batch_size=[N])
    assert td["maneuver", "axis"].shape == (N, 3) and td["reward_components", "_time"].all()


# ---- TorchRL itself, where it is installed (optional) -----------------------------------------
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: TorchRL 0.15's failure on any vector env whose info holds a nested dict (its info reader makes
#: one leaf spec of the dict, then primes it without ``expand_specs``)
TORCHRL_NESTED_INFO = "expand_specs wasn't specified in the TensorDictPrimer constructor"


@pytest.fixture(scope="module")
def torchrl_probe():
    """tests/envs/torchrl_probe.py's findings, from a process of its own: ``import torchrl`` sets
    the multiprocessing start method to spawn for the rest of a process (so not
    ``pytest.importorskip("torchrl")`` here, which would import it into the test process)."""
    if importlib.util.find_spec("torchrl") is None:
        pytest.skip("TorchRL is not installed (optional: pip install torchrl)")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-m", "tests.envs.torchrl_probe"], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_torchrl_reads_every_leaf_of_the_vector_info(torchrl_probe):
    """TorchRL's GymWrapper around a SyncVectorEnv of the orbit env (info flattened one level:
    ``maneuver.axis`` ...) reads every leaf of the info, each with the single env's shape behind
    the batch (4 copies, a rollout of 3 steps), and passes its ``check_env_specs``."""
    res = torchrl_probe["flat"]
    assert res["ok"], res.get("trace")
    assert res["batch"] == [4, 3]
    assert {"maneuver.axis", "maneuver.index", "reward_components.time", "time_s"} <= set(res["single"])
    for key, shape in res["single"].items():
        for where in (key, f"next/{key}"):
            assert res["leaves"].get(where) == [4, 3, *shape], where


def test_torchrl_gym_env_with_num_envs(torchrl_probe):
    """``GymEnv("scole_gym:scole_gym/OrbitSlew-v0", num_envs=4)``, reset and a rollout of 3 steps.
    Expected to fail where TorchRL cannot read a nested info dict from a vector env (0.15: a
    minimal env whose info holds one nested dict fails the same way, and that env with a flat
    info passes): then an xfail, any other failure a failure."""
    scole, nested, flat = (torchrl_probe["gym_env"][k] for k in ("scole", "nested", "flat"))
    assert flat["ok"], flat.get("trace")  # TorchRL's vector GymEnv itself works here
    if not scole["ok"] and not nested["ok"] and all(TORCHRL_NESTED_INFO in r["error"] for r in (scole, nested)):
        pytest.xfail("TorchRL's GymEnv(num_envs=n) cannot read a nested info dict (a minimal env's fails alike): "
                     + scole["error"][:120])
    assert scole["ok"], scole.get("trace")
    assert scole["batch"] == [4, 3]
    assert scole["leaves"].get("next/maneuver/axis") == [4, 3, 3]


# ---- the maneuver's key and pair ------------------------------------------------------------
def test_maneuver_key_of_the_info_is_the_tasks():
    for case in ("continuous", "library, band"):
        env = gym.make(ENV_ID, **CASES[case])
        task = env.unwrapped.task
        keys = set()
        for seed in range(4):
            _, info = env.reset(seed=seed)
            key = maneuver_key(info["maneuver"], task.continuous)
            assert key == task.maneuver_key(0)
            keys.add(key)
        assert len(keys) >= 2, case


def test_pair_of_info_names_an_entry_that_is_not_one_envs():
    _, info = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", n_modes=2).reset(seed=0)
    with pytest.raises(ValueError, match="info\\['maneuver'\\] of one env .* got \\{'axis': array"):
        pair_of_info(info["maneuver"])
    with pytest.raises(ValueError, match="got \\(\\(1.0, 0.0, 0.0\\), 20.0\\)"):
        pair_of_info(((1.0, 0.0, 0.0), 20.0))
    row = {"axis": info["maneuver"]["axis"][1], "angle_deg": info["maneuver"]["angle_deg"][1]}
    assert pair_of_info(row) == ((1.0, 0.0, 0.0), 20.0)


def test_residual_wrapper_plans_a_base_for_each_maneuver_of_the_info():
    pytest.importorskip("stable_baselines3")
    from agents.residual import ResidualWrapper

    env = ResidualWrapper(gym.make(ENV_ID, n_modes=2, maneuver=CASES["library, band"]["maneuver"]), "lqr")
    seen = set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        seen.add(info["maneuver"]["index"])
        assert env.base is env._bases[info["maneuver"]["index"]]  # the base planned for the episode's maneuver
    assert seen == set(env._bases) == {0, 1}
