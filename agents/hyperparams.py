"""Hyperparameters: YAML files in the rl-zoo3 layout, one per environment id and algorithm.

``agents/hyperparams/<EnvName>_<algo>.yml`` loads in rl-zoo3 as it is and in ``train.py``
(:func:`load_hyperparams`).  It holds two top-level mappings: one keyed by the full environment id
(the stable-baselines3 arguments, ``policy``/``policy_kwargs``, ``n_timesteps``, ``n_envs``,
``normalize``, ``env_kwargs`` and the residual as ``env_wrapper``), which rl-zoo3 reads, and
``train.py`` (:data:`PROJECT_SECTION`: ``vec_env``, ``eval``, ``checkpoint_every``,
``save_replay_buffer``, ``observation_transform``, ``past_actions`` ...), which only this project reads.

In memory (what :func:`load_hyperparams` and :func:`validate_hyperparams` return, and what
``train.py`` and ``sweep.py`` work on) a set is one flat dict: the keys of the env section, with
``env_wrapper`` replaced by ``residual: {base, scale, base_kwargs}``, plus ``eval``,
``checkpoint_every`` and ``save_replay_buffer``; :func:`to_file_document` turns it back into the
file layout.  Every key, ARS's included: ``docs/training.md``.
"""

from __future__ import annotations

import copy
import json
import math
import os
import types

import yaml

from scole_gym.envs import resolve_env_id
from scole_gym.validation import check_int, check_whole, fail
from scole_gym.envs.options import parse_env_kwargs  # noqa: F401  (re-exported: train.py reads it here)

from .wrappers import DEFAULT_OBSERVATION_TRANSFORM, OBSERVATION_TRANSFORMS

__all__ = [
    "AGENT_KEYS",
    "ALGOS",
    "ARS_KEYS",
    "DEFAULT_HYPERPARAMS_DIR",
    "EVAL_DEFAULTS",
    "env_name",
    "from_file_document",
    "hyperparams_path",
    "load_hyperparams",
    "parse_env_kwargs",
    "set_eval",
    "resolve_env_id",
    "PROJECT_KEYS",
    "PROJECT_SECTION",
    "VEC_ENVS",
    "RESIDUAL_WRAPPER",
    "sb3_kwargs",
    "to_file_document",
    "validate_hyperparams",
]

#: the algorithms, the one list of them (``train.py --algo``, a sweep's ``algo``, :func:`agents.factory.algo_class`)
ALGOS = ("ppo", "sac", "ars")
DEFAULT_HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
#: keys of a hyperparameter set that are not constructor arguments of the SB3 algorithm
AGENT_KEYS = ("n_timesteps", "n_envs", "vec_env", "normalize", "env_kwargs", "residual", "eval", "checkpoint_every", "save_replay_buffer",
              "observation_transform", "clone", "critic_warmup", "ars_objective", "past_actions", "student",
              "frame_stack")
#: the training vector envs (``vec_env``)
VEC_ENVS = ("dummy", "batched")
_NORMALIZE_KEYS = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
#: the periodic evaluation (``eval``) where a set does not give it, key by key: its interval in
#: steps, its episodes and its first seed (:func:`set_eval`, a sweep's ``eval``; read-only: the
#: defaults of ``EvalCallback`` and ``report.compare`` are taken from it at import)
EVAL_DEFAULTS = types.MappingProxyType({"every": 50_000, "episodes": 3, "seed": 1000})
#: the top-level mapping of a hyperparameter file that this project reads and rl-zoo3 ignores
PROJECT_SECTION = "train.py"
#: the agent keys that rl-zoo3 reads too (its env section; ``residual`` as ``env_wrapper``)
_ZOO_AGENT_KEYS = ("n_timesteps", "n_envs", "normalize", "env_kwargs", "residual")
#: the keys of :data:`PROJECT_SECTION`: the other agent keys, in their order
PROJECT_KEYS = tuple(k for k in AGENT_KEYS if k not in _ZOO_AGENT_KEYS)
#: the keys of an ARS set besides the agent keys (sb3-contrib ARS constructor arguments)
ARS_KEYS = ("policy", "policy_kwargs", "n_delta", "n_top", "learning_rate", "delta_std", "n_eval_episodes", "zero_policy",
            "alive_bonus_offset")
#: the dotted name of the residual wrapper in ``env_wrapper`` (rl-zoo3 imports it)
RESIDUAL_WRAPPER = "agents.residual.ResidualWrapper"
_WRAPPER_KEYS = ("base_controller", "scale", "base_kwargs")
#: the keys of a set's ``residual`` (those of :data:`_WRAPPER_KEYS`, ``base_controller`` as ``base``)
_RESIDUAL_KEYS = ("base", "scale", "base_kwargs")
#: activation names of ``policy_kwargs`` and the torch class each stands for
_ACTIVATION_CLASSES = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}


def env_name(env_id):
    """``scole_gym/OrbitSlew-v0`` -> ``OrbitSlew-v0`` (file and directory names)."""
    return resolve_env_id(env_id).split("/", 1)[1]


def _check_algo(algo):
    if algo not in ALGOS:
        fail("algo", algo, list(ALGOS))


def hyperparams_path(env_id, algo, directory=None):
    """Path of the shipped YAML file for ``env_id`` and ``algo``: ``<EnvName>_<algo>.yml``, or,
    where the directory has none and its ``pure/`` has one (ARS: a pure policy only),
    ``pure/<EnvName>_<algo>.yml``."""
    _check_algo(algo)
    d = directory or DEFAULT_HYPERPARAMS_DIR
    name = f"{env_name(env_id)}_{algo}.yml"
    path = os.path.join(d, name)
    if not os.path.isfile(path) and os.path.isfile(os.path.join(d, "pure", name)):
        return os.path.join(d, "pure", name)
    return path


def load_hyperparams(env_id, algo, path=None):
    """The validated hyperparameters (a new flat dict, see the module docstring) for ``env_id``
    and ``algo``, from ``path`` (a YAML file in the rl-zoo3 layout) or the shipped file."""
    env_id = resolve_env_id(env_id)
    path = path or hyperparams_path(env_id, algo)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"hyperparameter file not found: {path}")
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ValueError(f"hyperparameter file {path} is not valid YAML: {exc}") from exc
    return from_file_document(doc, env_id, algo, source=path)


def from_file_document(doc, env_id, algo, source="hyperparameters"):
    """The validated flat set of a parsed hyperparameter file ``doc``: its ``env_id`` section
    with the :data:`PROJECT_SECTION` keys added."""
    if not isinstance(doc, dict) or env_id not in doc:
        keys = list(doc) if isinstance(doc, dict) else doc
        raise ValueError(f"hyperparameter file {source} has no entry for {env_id!r} (found {keys!r})")
    hp = doc[env_id]
    if not isinstance(hp, dict):
        raise ValueError(f"{source}: the {env_id!r} entry must be a mapping, got {hp!r}")
    hp = dict(hp)
    project = doc.get(PROJECT_SECTION) or {}
    if not isinstance(project, dict):
        raise ValueError(f"{source}: the {PROJECT_SECTION!r} section must be a mapping, got {project!r}")
    bad = sorted(set(project) - set(PROJECT_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown key(s) {bad} in the {PROJECT_SECTION!r} section; allowed: {list(PROJECT_KEYS)}")
    both = sorted(set(project) & set(hp))
    if both:
        raise ValueError(f"{source}: {both} given both in the {env_id!r} entry and in the {PROJECT_SECTION!r} section; keep one")
    hp.update(project)
    return validate_hyperparams(hp, algo, source=source)


def to_file_document(env_id, hp):
    """The file layout (a dict for ``yaml.safe_dump``) of the flat set ``hp``: what
    :func:`load_hyperparams` reads back and rl-zoo3 loads (``policy_kwargs`` as rl-zoo3's
    string, the residual as ``env_wrapper``, the project's keys in :data:`PROJECT_SECTION`)."""
    section = {k: copy.deepcopy(v) for k, v in hp.items() if k not in PROJECT_KEYS and k != "residual"}
    if section.get("policy_kwargs"):
        section["policy_kwargs"] = _policy_kwargs_text(section["policy_kwargs"])
    from .residual import PURE_SCALE

    res = hp.get("residual") or {"base": None}
    scale = res.get("scale", PURE_SCALE)
    if res.get("base") is not None or not _all_one(scale):  # else the file's default, PURE_SCALE
        kwargs = {"base_controller": res.get("base"), "scale": scale}
        if res.get("base_kwargs"):
            kwargs["base_kwargs"] = dict(res["base_kwargs"])
        section["env_wrapper"] = [{RESIDUAL_WRAPPER: kwargs}]
    return {env_id: section, PROJECT_SECTION: {k: copy.deepcopy(hp[k]) for k in PROJECT_KEYS if k in hp}}


def _all_one(scale):
    from .residual import PURE_SCALE

    return all(float(v) == PURE_SCALE for v in (scale if isinstance(scale, (list, tuple)) else [scale]))


def _policy_kwargs_text(pk):
    """rl-zoo3's string form of a ``policy_kwargs`` mapping (activation names -> ``nn.Class``)."""
    if isinstance(pk, str):
        return pk
    items = []
    for key, val in pk.items():
        if key == "activation_fn":
            items.append(f"activation_fn=nn.{_ACTIVATION_CLASSES[val]}")
        else:
            items.append(f"{key}={val!r}")
    return "dict(" + ", ".join(items) + ")"


def _parse_policy_kwargs(pk, source):
    """``policy_kwargs`` as a mapping with activation names: a mapping is checked, rl-zoo3's
    string (``"dict(net_arch=[64], activation_fn=nn.Tanh)"``) is evaluated with ``dict`` and the
    activations of :data:`_ACTIVATION_CLASSES` as ``nn.<Class>`` and nothing else in scope."""
    if pk is None:
        return {}
    if isinstance(pk, str):
        import types

        nn = types.SimpleNamespace(**{cls: name for name, cls in _ACTIVATION_CLASSES.items()})
        try:
            pk = eval(pk, {"__builtins__": {}}, {"dict": dict, "nn": nn})  # noqa: S307 (rl-zoo3's notation)
        except Exception as exc:
            allowed = [f"nn.{c}" for c in _ACTIVATION_CLASSES.values()]
            raise ValueError(f"{source}: policy_kwargs={pk!r} cannot be read ({exc}); write it as "
                             f"\"dict(net_arch=..., activation_fn=nn.Tanh)\" with activation_fn one of {allowed}") from None
    if not isinstance(pk, dict):
        raise ValueError(f"{source}: policy_kwargs must be a mapping or rl-zoo3's \"dict(...)\" string, got {pk!r}")
    act = pk.get("activation_fn")
    if act is not None and act not in _ACTIVATION_CLASSES:
        fail("policy_kwargs.activation_fn", act,
             f"{list(_ACTIVATION_CLASSES)} (nn.{', nn.'.join(_ACTIVATION_CLASSES.values())} in the string form)", where=source)
    return dict(pk)


def _residual_from_wrapper(wrapper, source):
    """The ``residual`` mapping of an ``env_wrapper`` entry naming :data:`RESIDUAL_WRAPPER`."""
    entries = wrapper if isinstance(wrapper, list) else [wrapper]
    if len(entries) != 1:
        raise ValueError(f"{source}: env_wrapper must name one wrapper, {RESIDUAL_WRAPPER}, got {wrapper!r}")
    entry = entries[0]
    name, kwargs = (next(iter(entry.items())) if isinstance(entry, dict) and len(entry) == 1 else (entry, {}))
    if name != RESIDUAL_WRAPPER:
        raise ValueError(f"{source}: env_wrapper={wrapper!r} is not allowed; train.py applies only {RESIDUAL_WRAPPER} "
                         "(with base_controller, scale, base_kwargs)")
    kwargs = kwargs or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{source}: the arguments of {RESIDUAL_WRAPPER} must be a mapping, got {kwargs!r}")
    bad = sorted(set(kwargs) - set(_WRAPPER_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown {RESIDUAL_WRAPPER} argument(s) {bad}; allowed: {list(_WRAPPER_KEYS)}")
    res = {"base": kwargs.get("base_controller"), "base_kwargs": kwargs.get("base_kwargs") or {}}
    if "scale" in kwargs:
        res["scale"] = kwargs["scale"]
    return res


def validate_hyperparams(hp, algo, source="hyperparameters"):
    """Fill the defaults of the agent keys and check them; returns a new dict."""
    _check_algo(algo)
    if not isinstance(hp, dict):
        raise ValueError(f"{source}: expected a mapping, got {hp!r}")
    hp = copy.deepcopy(hp)
    if "env_wrapper" in hp:
        if "residual" in hp:
            raise ValueError(f"{source}: give the residual either as env_wrapper or as residual, not both")
        hp["residual"] = _residual_from_wrapper(hp.pop("env_wrapper"), source)
    hp.setdefault("policy", "LinearPolicy" if algo == "ars" else "MlpPolicy")
    if algo == "ars":
        _check_ars(hp, source)
    elif "n_delta" in hp:  # (the factory would build ARS's batched env for it)
        raise ValueError(f"{source}: n_delta={hp['n_delta']!r} is ARS's hyperparameter, not {algo.upper()}'s: pass --algo ars "
                         "(train.py takes the algorithm from a file's name, OrbitSlew-v0_ars.yml, else PPO)")
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = _parse_policy_kwargs(hp["policy_kwargs"], source)
    for key, check in _AGENT_KEY_CHECKS:
        hp[key] = check(hp, algo, source)
    if "past_actions" in hp:  # (left out where the set does not give it: none)
        hp["past_actions"] = _past_actions(hp, algo, source)
    if "frame_stack" in hp:  # (left out where the set does not give it: 1, the observation alone)
        hp["frame_stack"] = _frame_stack(hp, algo, source)
    _check_clone(hp, algo, source)
    _check_ars_objective(hp, algo, source)
    from .student import check_student

    check_student(hp, algo, source)
    return hp


#: what scores an ARS candidate (``ars_objective``, :class:`agents.ars.BatchedARS`'s
#: ``objective``): its episode returns (the default) or the evaluator's settling time
ARS_OBJECTIVES = ("return", "settling_time")


def _check_ars_objective(hp, algo, source):
    """``ars_objective`` (ARS only; left out where the set does not give it: the return)."""
    if "ars_objective" not in hp:
        return
    value = hp["ars_objective"]
    if value not in ARS_OBJECTIVES:
        fail("ars_objective", value, list(ARS_OBJECTIVES), where=source)
    if algo != "ars" and value != "return":
        raise ValueError(f"{source}: ars_objective={value!r} is not allowed for {algo.upper()}; allowed: 'return' or none "
                         "(it scores ARS's candidates)")
    if value == "settling_time" and (hp.get("env_kwargs") or {}).get("terminate_on_settle", True) is not False:
        # an episode that ends at the env's settle test would hide a later exit from the band
        raise ValueError(f"{source}: ars_objective='settling_time' needs env_kwargs.terminate_on_settle: false (the episodes "
                         f"fly on past the env's settle test, so that a later exit from the band is scored); got "
                         f"terminate_on_settle={(hp.get('env_kwargs') or {}).get('terminate_on_settle', True)!r}")


def _n_timesteps(hp, algo, source):
    if "n_timesteps" not in hp:
        raise ValueError(f"{source}: n_timesteps (the training budget) is required")
    # a student may train no step: n_timesteps 0 is the clone alone
    lo = 0 if hp.get("student") is not None else 1
    return check_int("n_timesteps", int(float(hp["n_timesteps"])), lo, where=source,
                     allowed="an integer >= 1 (0 only with a student: the clone alone)" if lo else None)


def _n_envs(hp, algo, source):
    if algo == "ars":
        need = 2 * hp["n_delta"] * hp["n_eval_episodes"]
        if "n_envs" in hp and int(hp["n_envs"]) != need:
            raise ValueError(f"{source}: n_envs={hp['n_envs']!r} is not allowed for ARS: it is 2 * n_delta * n_eval_episodes = "
                             f"{need} (one copy per candidate and episode; leave n_envs out and it is derived)")
        hp["n_envs"] = need
    return check_int("n_envs", int(hp.get("n_envs", 1)), 1, where=source)


def _vec_env(hp, algo, source):
    vec_env = hp.get("vec_env", "batched" if algo == "ars" else "dummy")
    if vec_env not in VEC_ENVS:
        fail("vec_env", vec_env, list(VEC_ENVS), where=source)
    if algo == "ars" and vec_env != "batched":
        raise ValueError(f"{source}: vec_env={vec_env!r} is not allowed for ARS; allowed: ['batched'] "
                         "(BatchedARS evaluates every candidate in one batched env)")
    return vec_env


def _observation_transform(hp, algo, source):
    transform = hp.get("observation_transform", DEFAULT_OBSERVATION_TRANSFORM)
    if transform not in OBSERVATION_TRANSFORMS:
        fail("observation_transform", transform, list(OBSERVATION_TRANSFORMS), where=source)
    if hp.get("policy") == "LinearActorPolicy" and transform != DEFAULT_OBSERVATION_TRANSFORM:
        raise ValueError(f"{source}: observation_transform={transform!r} is not allowed with policy {hp['policy']}; allowed: "
                         f"[{DEFAULT_OBSERVATION_TRANSFORM!r}] (the policy reads the env's own observation and takes the linear "
                         "units itself)")
    return transform


def _past_actions(hp, algo, source):
    """``past_actions`` (default 0): the policy's last k actions appended to its observation
    (:class:`agents.wrappers.PastActions`; the batched env's ``past_actions``)."""
    from .wrappers import check_past_actions

    k = check_past_actions(hp.get("past_actions", 0), where=source)
    if k and hp.get("policy") in ("LinearActorPolicy", "LinearMlpPolicy"):
        raise ValueError(f"{source}: past_actions={k} is not allowed with policy {hp['policy']}; allowed: 0 (the policy reads "
                         "the env's own observation layout, its trailing entries the time's)")
    return k


def _frame_stack(hp, algo, source):
    """``frame_stack`` (default 1): the policy observes its last k (transformed) observations
    side by side (:func:`agents.wrappers.stack_frames`; the batched env's ``frame_stack``)."""
    from .wrappers import check_frame_stack

    k = check_frame_stack(hp.get("frame_stack", 1), where=source)
    if k > 1 and hp.get("policy") in ("LinearActorPolicy", "LinearMlpPolicy"):
        raise ValueError(f"{source}: frame_stack={k} is not allowed with policy {hp['policy']}; allowed: 1 (the policy reads "
                         "the env's own observation layout, its trailing entries the time's)")
    return k


def _normalize(hp, algo, source):
    norm = hp.get("normalize", False)
    if norm is True:
        norm = dict(_NORMALIZE_KEYS)
    elif norm in (False, None):
        norm = False
    elif isinstance(norm, dict):
        bad = sorted(set(norm) - set(_NORMALIZE_KEYS))
        if bad:
            raise ValueError(f"{source}: unknown normalize key(s) {bad}; allowed: {list(_NORMALIZE_KEYS)}")
        norm = {**_NORMALIZE_KEYS, **norm}
        if not (norm["norm_obs"] or norm["norm_reward"]):
            norm = False
    else:
        raise ValueError(f"{source}: normalize must be true, false or a mapping, got {norm!r}")
    if algo == "ars" and norm:
        raise ValueError(f"{source}: normalize={hp['normalize']!r} is not allowed for ARS; allowed: false "
                         "(BatchedARS acts on the observation itself; observation_transform: linear gives it linear units)")
    return norm


def _env_kwargs(hp, algo, source):
    env_kwargs = hp.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{source}: env_kwargs must be a mapping, got {env_kwargs!r}")
    try:
        json.dumps(env_kwargs)
    except TypeError as exc:
        raise ValueError(f"{source}: env_kwargs must be JSON-serializable (they are saved with the model): {exc}") from exc
    return env_kwargs


def _residual(hp, algo, source):
    res = hp.get("residual")
    if res is None:
        res = {"base": None}
    if not isinstance(res, dict):
        raise ValueError(f"{source}: residual must be a mapping {{base, scale}}, got {res!r}")
    bad = sorted(set(res) - set(_RESIDUAL_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown residual key(s) {bad}; allowed: {list(_RESIDUAL_KEYS)}")
    from .residual import base_name, default_scale

    try:
        base = base_name(res.get("base"))
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return {"base": base, "scale": res.get("scale", default_scale(base)), "base_kwargs": dict(res.get("base_kwargs") or {})}


def _eval(hp, algo, source):
    ev = {**EVAL_DEFAULTS, **(hp.get("eval") or {})}
    bad = sorted(set(ev) - set(EVAL_DEFAULTS))
    if bad:
        raise ValueError(f"{source}: unknown eval key(s) {bad}; allowed: {list(EVAL_DEFAULTS)}")
    return {k: int(float(v)) for k, v in ev.items()}


def _checkpoint_every(hp, algo, source):
    # the one rule of the checkpoints' interval: eval.every where it is not given (set_eval
    # clears it when it moves eval.every and the checkpoints follow)
    return int(float(hp.get("checkpoint_every") or hp["eval"]["every"]))


def _save_replay_buffer(hp, algo, source):
    return bool(hp.get("save_replay_buffer", True))


#: the agent keys that :func:`validate_hyperparams` fills and checks, in order, each with its
#: check ``(hp, algo, source) -> value`` (a check may read the keys before it, already checked)
_AGENT_KEY_CHECKS = (
    ("n_timesteps", _n_timesteps),
    ("n_envs", _n_envs),
    ("vec_env", _vec_env),
    ("observation_transform", _observation_transform),
    ("normalize", _normalize),
    ("env_kwargs", _env_kwargs),
    ("residual", _residual),
    ("eval", _eval),
    ("checkpoint_every", _checkpoint_every),
    ("save_replay_buffer", _save_replay_buffer),
)


def set_eval(hp, every=None, episodes=None, seed=None, checkpoint_every=None, checkpoints_follow=True):
    """Set the periodic evaluation of the set ``hp`` (in place; None leaves a key as it is):
    ``eval.every``, ``eval.episodes``, ``eval.seed`` and ``checkpoint_every``.  A new
    ``every`` moves the checkpoints with it unless ``checkpoint_every`` is given or
    ``checkpoints_follow`` is false: it clears ``checkpoint_every``, whose default
    (:func:`validate_hyperparams`, which the set goes through next) is the evaluation interval.
    Returns ``hp``."""
    ev = hp.setdefault("eval", {})
    for key, value in (("every", every), ("episodes", episodes), ("seed", seed)):
        if value is not None:
            ev[key] = int(value)
    if checkpoint_every is not None:
        hp["checkpoint_every"] = int(checkpoint_every)
    elif every is not None and checkpoints_follow:
        hp.pop("checkpoint_every", None)
    return hp




def _check_clone(hp, algo, source):
    """``clone`` (a classical controller whose gain starts the policy's linear path) and
    ``critic_warmup`` (steps of critic-only training first, PPO or SAC), in place: a clone
    needs PPO with ``policy: LinearMlpPolicy`` on the env's own observation, a pure policy at
    full authority."""
    _positive_int(hp, "critic_warmup", 0, source, minimum=0)
    clone, warm = hp.get("clone"), hp["critic_warmup"]
    if warm and algo not in ("ppo", "sac"):
        raise ValueError(f"{source}: critic_warmup={warm!r} is not allowed for {algo.upper()}; allowed: 0 (it is PPO's and SAC's)")
    if clone is None:
        hp["clone"] = None
        return
    from baselines import BASELINES

    if clone not in BASELINES:
        fail("clone", clone, f"{sorted(BASELINES)} or null", where=source)
    if algo != "ppo" or hp.get("policy") != "LinearMlpPolicy":
        raise ValueError(f"{source}: clone={clone!r} needs algo ppo with policy: LinearMlpPolicy (it sets the linear path); "
                         f"got {algo} with policy {hp.get('policy')!r}")
    if hp["residual"]["base"] is not None or float(hp["residual"]["scale"]) != 1.0:
        raise ValueError(f"{source}: clone={clone!r} needs a pure policy at full authority (residual base null, scale 1); "
                         f"got base {hp['residual']['base']!r}, scale {hp['residual']['scale']!r}")
    if hp["observation_transform"] != DEFAULT_OBSERVATION_TRANSFORM:
        raise ValueError(f"{source}: clone={clone!r} needs observation_transform: {DEFAULT_OBSERVATION_TRANSFORM} (LinearMlpPolicy "
                         f"reads the env's own observation); got {hp['observation_transform']!r}")


def _positive_int(hp, key, default, source, minimum=1):
    hp[key] = check_whole(key, hp.get(key, default), minimum, where=source)


def _check_ars(hp, source):
    """The ARS keys of a set (in place): known keys only, whole numbers, ``n_top <= n_delta``,
    the linear policy."""
    bad = sorted(set(hp) - set(ARS_KEYS) - set(AGENT_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown key(s) {bad} for ARS; allowed: {list(ARS_KEYS)} and {list(AGENT_KEYS)}")
    if hp["policy"] != "LinearPolicy":
        raise ValueError(f"{source}: policy={hp['policy']!r} is not allowed for ARS; allowed: ['LinearPolicy'] "
                         "(BatchedARS batches the linear policy only)")
    _positive_int(hp, "n_delta", 8, source)
    _positive_int(hp, "n_eval_episodes", 1, source)
    if hp.get("n_top") is not None:
        _positive_int(hp, "n_top", None, source)
        if hp["n_top"] > hp["n_delta"]:
            raise ValueError(f"{source}: n_top={hp['n_top']} is not allowed with n_delta={hp['n_delta']}; allowed: 1 .. n_delta "
                             "(the best directions kept out of the n_delta tried)")
    for key in ("learning_rate", "delta_std"):
        if key in hp:
            val = hp[key]
            try:
                num = float(val[4:] if isinstance(val, str) and val.startswith("lin_") else val)
                ok = num > 0 and math.isfinite(num) and not isinstance(val, bool)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                fail(key, val, 'a number > 0 or "lin_<number>"', where=source)
            if not isinstance(val, str):
                hp[key] = float(val)


def _schedule(value):
    if isinstance(value, str):
        if value.startswith("lin_"):
            start = float(value[4:])
            return lambda progress_remaining: progress_remaining * start
        return float(value)
    return value


def sb3_kwargs(hp):
    """The SB3 constructor keyword arguments of a hyperparameter set (policy excluded)."""
    kw = {k: v for k, v in hp.items() if k not in AGENT_KEYS and k != "policy"}
    for key in ("learning_rate", "clip_range", "delta_std"):
        if key in kw:
            kw[key] = _schedule(kw[key])
    for key in ("buffer_size", "learning_starts", "n_steps", "batch_size", "n_epochs", "gradient_steps"):
        if key in kw and isinstance(kw[key], (float, str)):
            kw[key] = int(float(kw[key]))
    if "train_freq" in kw and isinstance(kw["train_freq"], list):
        kw["train_freq"] = tuple(kw["train_freq"])
    pk = _parse_policy_kwargs(kw.get("policy_kwargs"), "hyperparameters")
    if isinstance(pk.get("activation_fn"), str):
        from torch import nn

        pk["activation_fn"] = getattr(nn, _ACTIVATION_CLASSES[pk["activation_fn"]])
    if pk:
        kw["policy_kwargs"] = pk
    return kw
