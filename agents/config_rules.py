"""The rules of a run's configuration (:class:`agents.config.RunConfig`): the :class:`Setting`
of each project setting (its check and its declared algorithm and policy rules), the checks
themselves, and the rules of the agent's own arguments (ARS's, ``policy_kwargs``, rl-zoo3's
``env_wrapper``).  Every error is a ``ValueError`` ``"<source>: <key>=<value> is not allowed;
allowed: ..."`` or ``"<source>: unknown <what>(s) [...]; allowed: [...]"`` naming the bad key or
value and what is allowed.  Used through :func:`agents.config.validate`.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from typing import Any, Callable

from scole_gym.validation import check_int, check_number, check_whole, fail

from .wrappers import DEFAULT_OBSERVATION_TRANSFORM, OBSERVATION_TRANSFORMS, TRANSFORM_WRAPPERS

__all__ = ["ACTIVATION_CLASSES", "ALGOS", "ARS_KEYS", "ARS_OBJECTIVES", "NORMALIZE_DEFAULTS", "PROJECT_SECTION", "RESIDUAL_WRAPPER", "VEC_ENVS", "Setting",
           "check_agent_args", "default_policy", "parse_policy_kwargs", "refuse_unknown", "set_dotted", "set_eval"]

#: the top-level mapping of a hyperparameter file that this project reads and rl-zoo3 ignores
#: (:data:`agents.hyperparams.PROJECT_SECTION`)
PROJECT_SECTION = "train.py"
#: the algorithms, the one list of them (``train.py --algo``, a sweep's ``algo``, :func:`agents.factory.algo_class`)
ALGOS = ("ppo", "sac", "ars")
#: the training vector envs (``vec_env``)
VEC_ENVS = ("dummy", "batched")
#: the ``normalize`` mapping's keys and their values where ``normalize: true`` or a mapping leaves them out
NORMALIZE_DEFAULTS = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
#: the keys of an ARS set besides the settings (sb3-contrib ARS constructor arguments)
ARS_KEYS = ("policy", "policy_kwargs", "n_delta", "n_top", "learning_rate", "delta_std", "n_eval_episodes", "zero_policy",
            "alive_bonus_offset")
#: what scores an ARS candidate (``ars_objective``, :class:`agents.ars.BatchedARS`'s
#: ``objective``): its episode returns (the default) or the evaluator's settling time
ARS_OBJECTIVES = ("return", "settling_time")
#: the dotted name of the residual wrapper in ``env_wrapper`` (rl-zoo3 imports it)
RESIDUAL_WRAPPER = "agents.residual.ResidualWrapper"
#: its arguments (``base_controller`` is the flat set's ``residual.base``)
WRAPPER_KEYS = ("base_controller", "scale", "base_kwargs")
#: the keys of a set's ``residual``
RESIDUAL_KEYS = ("base", "scale", "base_kwargs")
#: activation names of ``policy_kwargs`` and the torch class each stands for
ACTIVATION_CLASSES = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}


@dataclass(frozen=True)
class Setting:
    """One project setting of :class:`agents.config.RunConfig` (the metadata of its field).

    ``step``: when :func:`agents.config.validate` fills it (a check may read the settings of
    earlier steps, already checked); ``check(hp, algo, source)``: its value, from its default
    where ``hp`` lacks it; ``zoo``: rl-zoo3 reads it too (the file's env section), else it is in
    the project section; ``omit``: left out of the flat set where not given.  The declared
    rules, applied after the check: for the algorithms ``algos`` the value must pass
    ``algo_ok`` (``algo_allowed``, ``algo_why`` say what is allowed and why; the refusal names
    the checked value, ``critic_warmup=3`` for 3.0, or with ``algo_shows_given`` the value as
    given, ``normalize=True``, as the code before the type did); with a policy of
    ``policies`` it must be ``neutral`` (``policy_allowed``, default its repr, and ``policy_why``);
    then ``then(value, hp, algo, source)``, a rule across settings."""

    step: int
    check: Callable
    zoo: bool = False
    omit: bool = False
    nullable: bool = False
    algos: tuple = ()
    algo_ok: Callable | None = None
    algo_allowed: str = ""
    algo_why: str = ""
    algo_shows_given: bool = False
    policies: tuple = ()
    neutral: Any = None
    policy_allowed: str | None = None
    policy_why: str = ""
    then: Callable | None = None

    def apply(self, name, hp, algo, source):
        """The checked value of setting ``name`` in the set ``hp`` (not yet stored), held to the rules."""
        value = self.check(hp, algo, source)
        if algo in self.algos and not self.algo_ok(value):
            shown = hp.get(name, value) if self.algo_shows_given else value
            raise ValueError(f"{source}: {name}={shown!r} is not allowed for {algo.upper()}; allowed: "
                             f"{self.algo_allowed} ({self.algo_why})")
        if hp.get("policy") in self.policies and value != self.neutral:
            allowed = self.policy_allowed or repr(self.neutral)
            raise ValueError(f"{source}: {name}={value!r} is not allowed with policy {hp['policy']}; allowed: {allowed} "
                             f"({self.policy_why})")
        if self.then is not None:
            self.then(value, hp, algo, source)
        return value


def refuse_unknown(what, given, allowed, source, allowed_text=None):
    """``ValueError`` ``"<source>: unknown <what>(s) [...]; allowed: [...]"`` where ``given``
    (keys) holds any not in ``allowed``."""
    bad = sorted(set(given) - set(allowed))
    if bad:
        raise ValueError(f"{source}: unknown {what}(s) {bad}{allowed_text or f'; allowed: {list(allowed)}'}")


def _mapping(key, value, source, what):
    if not isinstance(value, dict):
        raise ValueError(f"{source}: {key} must be {what}, got {value!r}")  # noqa: TRY004 (a configuration error)
    return value


# -- the agent's own arguments ------------------------------------------------------------------
def default_policy(algo):
    """The ``policy`` of a set of ``algo`` that gives none (the one rule of it): ARS's
    ``LinearPolicy``, PPO's and SAC's ``MlpPolicy``."""
    return "LinearPolicy" if algo == "ars" else "MlpPolicy"


def check_agent_args(hp, algo, source, agent_keys):
    """A new copy of the set ``hp`` with the agent's own arguments checked: the algorithm, the
    residual of rl-zoo3's ``env_wrapper`` as ``residual``, the default ``policy``, ARS's keys
    (or none of them for PPO and SAC) and ``policy_kwargs``."""
    if algo not in ALGOS:
        fail("algo", algo, list(ALGOS))
    if not isinstance(hp, dict):
        raise ValueError(f"{source}: expected a mapping, got {hp!r}")  # noqa: TRY004 (a configuration error)
    hp = copy.deepcopy(hp)
    if "env_wrapper" in hp:
        wrapper, transform = split_transform_wrapper(hp.pop("env_wrapper"), hp.get("observation_transform"), source)
        if wrapper is not None:
            if "residual" in hp:
                raise ValueError(f"{source}: give the residual either as env_wrapper or as residual, not both")
            hp["residual"] = residual_from_wrapper(wrapper, source)
    hp.setdefault("policy", default_policy(algo))
    if algo == "ars":
        _check_ars(hp, source, agent_keys)
    elif "n_delta" in hp:  # (the factory would build ARS's batched env for it)
        raise ValueError(f"{source}: n_delta={hp['n_delta']!r} is ARS's hyperparameter, not {algo.upper()}'s: pass --algo ars "
                         "(train.py takes the algorithm from a file's name, OrbitSlew-v0_ars.yml, else PPO)")
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = parse_policy_kwargs(hp["policy_kwargs"], source)
    return hp


def _positive_number(key, val, source):
    """ARS's ``learning_rate`` / ``delta_std``: a number > 0 (as a float) or ``"lin_<number>"``."""
    try:
        num = float(val[4:] if isinstance(val, str) and val.startswith("lin_") else val)
        ok = num > 0 and math.isfinite(num) and not isinstance(val, bool)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        fail(key, val, 'a number > 0 or "lin_<number>"', where=source)
    return val if isinstance(val, str) else float(val)


def _check_ars(hp, source, agent_keys):
    """The ARS keys of a set (in place): known keys only, whole numbers, ``n_top <= n_delta``,
    the linear policy."""
    refuse_unknown("key", hp, set(ARS_KEYS) | set(agent_keys), source,
                   allowed_text=f" for ARS; allowed: {list(ARS_KEYS)} and {list(agent_keys)}")
    if hp["policy"] != "LinearPolicy":
        raise ValueError(f"{source}: policy={hp['policy']!r} is not allowed for ARS; allowed: ['LinearPolicy'] "
                         "(BatchedARS batches the linear policy only)")
    for key, default in (("n_delta", 8), ("n_eval_episodes", 1)):
        hp[key] = check_whole(key, hp.get(key, default), 1, where=source)
    if hp.get("n_top") is not None:
        hp["n_top"] = check_whole("n_top", hp["n_top"], 1, where=source)
        if hp["n_top"] > hp["n_delta"]:
            raise ValueError(f"{source}: n_top={hp['n_top']} is not allowed with n_delta={hp['n_delta']}; allowed: 1 .. n_delta "
                             "(the best directions kept out of the n_delta tried)")
    for key in ("learning_rate", "delta_std"):
        if key in hp:
            hp[key] = _positive_number(key, hp[key], source)


def parse_policy_kwargs(pk, source):
    """``policy_kwargs`` as a mapping with activation names: a mapping is checked, rl-zoo3's
    string (``"dict(net_arch=[64], activation_fn=nn.Tanh)"``) is evaluated with ``dict`` and the
    activations of :data:`ACTIVATION_CLASSES` as ``nn.<Class>`` and nothing else in scope."""
    if pk is None:
        return {}
    if isinstance(pk, str):
        import types

        nn = types.SimpleNamespace(**{cls: name for name, cls in ACTIVATION_CLASSES.items()})
        try:
            pk = eval(pk, {"__builtins__": {}}, {"dict": dict, "nn": nn})  # noqa: S307 (rl-zoo3's notation)
        except Exception as exc:
            allowed = [f"nn.{c}" for c in ACTIVATION_CLASSES.values()]
            raise ValueError(f"{source}: policy_kwargs={pk!r} cannot be read ({exc}); write it as "
                             f"\"dict(net_arch=..., activation_fn=nn.Tanh)\" with activation_fn one of {allowed}") from None
    _mapping("policy_kwargs", pk, source, "a mapping or rl-zoo3's \"dict(...)\" string")
    act = pk.get("activation_fn")
    if act is not None and act not in ACTIVATION_CLASSES:
        fail("policy_kwargs.activation_fn", act,
             f"{list(ACTIVATION_CLASSES)} (nn.{', nn.'.join(ACTIVATION_CLASSES.values())} in the string form)", where=source)
    return dict(pk)


def split_transform_wrapper(wrapper, observation_transform, source):
    """``(the residual's env_wrapper entries or None, the transform)`` of an ``env_wrapper``: a
    last entry naming an observation transform's wrapper (:data:`agents.wrappers.TRANSFORM_WRAPPERS`,
    what rl-zoo3 applies over the residual so that it trains on what train.py's policy observes)
    is taken off and must be the set's ``observation_transform`` (default
    :data:`DEFAULT_OBSERVATION_TRANSFORM`); a ``ValueError`` naming both otherwise."""
    entries = list(wrapper) if isinstance(wrapper, list) else [wrapper]
    by_name = {v: k for k, v in TRANSFORM_WRAPPERS.items()}
    if not entries or not isinstance(entries[-1], str) or entries[-1] not in by_name:
        return wrapper, None
    transform = by_name[entries.pop()]
    given = DEFAULT_OBSERVATION_TRANSFORM if observation_transform is None else observation_transform
    if given != transform:
        raise ValueError(f"{source}: env_wrapper's {TRANSFORM_WRAPPERS[transform]} is observation_transform: {transform}, not the "
                         f"set's {given!r}; allowed: {TRANSFORM_WRAPPERS.get(given, 'none')} (the train.py section's "
                         "observation_transform), last in env_wrapper")
    return (entries if entries else None), transform


def residual_from_wrapper(wrapper, source):
    """The ``residual`` mapping of an ``env_wrapper`` entry naming :data:`RESIDUAL_WRAPPER`."""
    entries = wrapper if isinstance(wrapper, list) else [wrapper]
    misplaced = [e for e in entries if isinstance(e, str) and e in TRANSFORM_WRAPPERS.values()]
    if misplaced:  # (split_transform_wrapper took a last one off: this one is elsewhere, or a second)
        raise ValueError(f"{source}: env_wrapper's {misplaced[0]} goes last, after {RESIDUAL_WRAPPER} (rl-zoo3 applies the "
                         f"list in order, and the residual's base reads the env's own observation), once; got {wrapper!r}")
    if len(entries) != 1:
        raise ValueError(f"{source}: env_wrapper must name one wrapper, {RESIDUAL_WRAPPER}, got {wrapper!r}")
    entry = entries[0]
    name, kwargs = (next(iter(entry.items())) if isinstance(entry, dict) and len(entry) == 1 else (entry, {}))
    if name != RESIDUAL_WRAPPER:
        raise ValueError(f"{source}: env_wrapper={wrapper!r} is not allowed; train.py applies only {RESIDUAL_WRAPPER} "
                         "(with base_controller, scale, base_kwargs)")
    kwargs = _mapping(f"the arguments of {RESIDUAL_WRAPPER}", kwargs or {}, source, "a mapping")
    refuse_unknown(f"{RESIDUAL_WRAPPER} argument", kwargs, WRAPPER_KEYS, source)
    res = {"base": kwargs.get("base_controller"), "base_kwargs": kwargs.get("base_kwargs") or {}}
    if "scale" in kwargs:
        res["scale"] = kwargs["scale"]
    return res


# -- the settings' checks: (hp, algo, source) -> value -------------------------------------------
def n_timesteps(hp, algo, source):
    """The budget, required: an integer >= 1, or 0 (nothing trained: the model as built is saved
    and evaluated) with a student (the clone alone) or for ARS starting from its zero policy
    (``zero_policy``, its default: the zero policy flown untrained, a "do nothing" run)."""
    if "n_timesteps" not in hp:
        raise ValueError(f"{source}: n_timesteps (the training budget) is required")
    zero_ars = algo == "ars" and hp.get("zero_policy", True) is True
    lo = 0 if hp.get("student") is not None or zero_ars else 1
    return check_int("n_timesteps", int(float(hp["n_timesteps"])), lo, where=source,
                     allowed="an integer >= 1 (0 only with a student: the clone alone, or for ARS with zero_policy: the "
                             "zero policy untrained)" if lo else None)


def n_envs(hp, algo, source):
    """The copies (default 1); ARS's is derived, ``2 n_delta n_eval_episodes``."""
    if algo == "ars":
        need = 2 * hp["n_delta"] * hp["n_eval_episodes"]
        if "n_envs" in hp and int(hp["n_envs"]) != need:
            raise ValueError(f"{source}: n_envs={hp['n_envs']!r} is not allowed for ARS: it is 2 * n_delta * n_eval_episodes = "
                             f"{need} (one copy per candidate and episode; leave n_envs out and it is derived)")
        hp["n_envs"] = need
    return check_int("n_envs", int(hp.get("n_envs", 1)), 1, where=source)


def vec_env(hp, algo, source):
    """One of :data:`VEC_ENVS` (default ``batched`` for ARS, else ``dummy``)."""
    value = hp.get("vec_env", "batched" if algo == "ars" else "dummy")
    if value not in VEC_ENVS:
        fail("vec_env", value, list(VEC_ENVS), where=source)
    return value


def observation_transform(hp, algo, source):
    """One of :data:`agents.wrappers.OBSERVATION_TRANSFORMS` (default :data:`agents.wrappers.DEFAULT_OBSERVATION_TRANSFORM`)."""
    value = hp.get("observation_transform", DEFAULT_OBSERVATION_TRANSFORM)
    if value not in OBSERVATION_TRANSFORMS:
        fail("observation_transform", value, list(OBSERVATION_TRANSFORMS), where=source)
    return value


def normalize(hp, algo, source):
    """False, or the ``VecNormalize`` options (:data:`NORMALIZE_DEFAULTS` filled); ``true``: all defaults."""
    norm = hp.get("normalize", False)
    if norm is True:
        return dict(NORMALIZE_DEFAULTS)
    if norm in (False, None):
        return False
    _mapping("normalize", norm, source, "true, false or a mapping")
    refuse_unknown("normalize key", norm, NORMALIZE_DEFAULTS, source)
    norm = {**NORMALIZE_DEFAULTS, **norm}
    return norm if norm["norm_obs"] or norm["norm_reward"] else False


def env_kwargs(hp, algo, source):
    """The env options: a JSON-serializable mapping (saved with the model), default none; no
    ``curriculum`` (a training device: the :func:`curriculum` setting)."""
    value = _mapping("env_kwargs", hp.get("env_kwargs") or {}, source, "a mapping")
    if "curriculum" in value:  # (an env option no more: the schedule is the training's)
        raise ValueError(f"{source}: env_kwargs.curriculum={value['curriculum']!r} is not allowed (nor --env-kwargs with it); "
                         f"allowed: curriculum as a key of a hyperparameter file's {PROJECT_SECTION!r} section, given with "
                         f"train.py --hyperparams FILE (a file whose {PROJECT_SECTION}: section has curriculum; a flat set's own "
                         "'curriculum'), where the training's callback reads it (agents.callbacks.CurriculumCallback); "
                         "the env holds no curriculum")
    try:
        json.dumps(value)
    except TypeError as exc:
        raise ValueError(f"{source}: env_kwargs must be JSON-serializable (they are saved with the model): {exc}") from exc
    return value


def residual(hp, algo, source):
    """``{base, scale, base_kwargs}``: the base a name of :data:`agents.residual.BASES` or None
    (default), the scale :func:`agents.residual.default_scale` of it where not given."""
    res = hp.get("residual")
    res = _mapping("residual", {"base": None} if res is None else res, source, "a mapping {base, scale}")
    refuse_unknown("residual key", res, RESIDUAL_KEYS, source)
    from .residual import base_name, default_scale

    try:
        base = base_name(res.get("base"))
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return {"base": base, "scale": res.get("scale", default_scale(base)), "base_kwargs": dict(res.get("base_kwargs") or {})}


def evaluation(hp, algo, source):
    """``eval``: :data:`agents.config.EVAL_DEFAULTS` with the set's keys over them, whole numbers."""
    from .config import EVAL_DEFAULTS

    ev = {**EVAL_DEFAULTS, **(hp.get("eval") or {})}
    refuse_unknown("eval key", ev, EVAL_DEFAULTS, source)
    return {k: int(float(v)) for k, v in ev.items()}


def checkpoint_every(hp, algo, source):
    """The checkpoints' interval: ``eval.every`` where not given (:func:`set_eval` clears it
    when it moves ``eval.every`` and the checkpoints follow)."""
    return int(float(hp.get("checkpoint_every") or hp["eval"]["every"]))


def save_replay_buffer(hp, algo, source):
    """Whether SAC's checkpoints hold the replay buffer (default true)."""
    return bool(hp.get("save_replay_buffer", True))


def past_actions(hp, algo, source):
    """The policy's last k actions appended to its observation (:class:`agents.wrappers.PastActions`)."""
    from .wrappers import check_past_actions

    return check_past_actions(hp.get("past_actions", 0), where=source)


def frame_stack(hp, algo, source):
    """The last k (transformed) observations side by side (:func:`agents.wrappers.stack_frames`)."""
    from .wrappers import check_frame_stack

    return check_frame_stack(hp.get("frame_stack", 1), where=source)


def curriculum(hp, algo, source):
    """The training's schedule of the band and initial deviation (:func:`agents.curriculum.check_curriculum`,
    its ``initial`` held to the env options' ``randomize``), or None (default: none)."""
    from .curriculum import check_curriculum

    return check_curriculum(hp.get("curriculum"), hp["env_kwargs"].get("randomize"), where=source)


def max_minutes(hp, algo, source):
    """The training session's wall-clock budget in minutes (:class:`agents.callbacks.WallClockStop`):
    a finite number >= 0 (0: PPO and SAC stop at their first step, ARS before its first
    iteration), or None (left out: no limit but the step budget)."""
    value = hp.get("max_minutes")
    if value is None:
        return None
    return check_number("max_minutes", value, 0, where=source,
                        allowed="a finite number of minutes >= 0 (the training's wall-clock budget), or null for none")


def _flag(name, hp, source, default):
    value = hp.get(name, default)
    if not isinstance(value, bool):
        fail(name, value, "true or false", where=source)
    return value


def shaping(hp, algo, source):
    """Potential-based shaping of the training reward (:class:`agents.shaping.PotentialShaping`
    with :func:`agents.shaping.attitude_potential`, under the normalization): true or false
    (default).  Its potential reads the asinh observation (the default transform's): no
    ``observation_transform`` but the default, no ``past_actions`` or ``frame_stack``."""
    value = _flag("shaping", hp, source, False)
    if value:
        layout = {"observation_transform": DEFAULT_OBSERVATION_TRANSFORM, "past_actions": 0, "frame_stack": 1}
        for key, neutral in layout.items():
            if hp.get(key, neutral) != neutral:
                raise ValueError(f"{source}: shaping=True is not allowed with {key}={hp[key]!r}; allowed: {key} {neutral!r} "
                                 "(the potential reads one asinh observation, no entries appended)")
    return value


def ars_common_random_numbers(hp, algo, source):
    """ARS: a candidate and its mirror fly the same initial states (true, the default) or
    independent draws (false; :attr:`agents.ars.BatchedARS.common_random_numbers`)."""
    return _flag("ars_common_random_numbers", hp, source, True)


def critic_warmup(hp, algo, source):
    """Steps of critic-only training first (PPO or SAC): a whole number >= 0, default 0."""
    return check_whole("critic_warmup", hp.get("critic_warmup", 0), 0, where=source)


def clone(hp, algo, source):
    """A classical controller whose gain starts the policy's linear path, or None: it needs PPO
    with ``policy: LinearMlpPolicy`` on the asinh observation, a pure policy at full authority."""
    name = hp.get("clone")
    if name is None:
        return None
    from baselines import BASELINES

    if name not in BASELINES:
        fail("clone", name, f"{sorted(BASELINES)} or null", where=source)
    if algo != "ppo" or hp.get("policy") != "LinearMlpPolicy":
        raise ValueError(f"{source}: clone={name!r} needs algo ppo with policy: LinearMlpPolicy (it sets the linear path); "
                         f"got {algo} with policy {hp.get('policy')!r}")
    from .residual import PURE_SCALE

    if hp["residual"]["base"] is not None or float(hp["residual"]["scale"]) != PURE_SCALE:
        raise ValueError(f"{source}: clone={name!r} needs a pure policy at full authority (residual base null, scale 1); "
                         f"got base {hp['residual']['base']!r}, scale {hp['residual']['scale']!r}")
    if hp["observation_transform"] != DEFAULT_OBSERVATION_TRANSFORM:
        raise ValueError(f"{source}: clone={name!r} needs observation_transform: {DEFAULT_OBSERVATION_TRANSFORM} (LinearMlpPolicy "
                         f"reads the asinh observation); got {hp['observation_transform']!r}")
    return name


#: the env options an evaluation may set otherwise than the training (``eval_env_kwargs``):
#: conditions of the episodes and the record length, none that changes the observation's layout
#: or the action (n_modes, actuators, maneuver ...); ``max_time_s`` rescales the observation's
#: first time entry (``t / max_time_s``) and becomes part of the saved agent's interface
EVAL_ENV_OPTIONS = ("max_time_s", "randomize", "reward_weights")


def eval_env_kwargs(hp, algo, source):
    """The env options of the run's evaluations (the periodic ones and the final table) that
    differ from the training env's (``env_kwargs``), merged over them key by key (shallow: a
    ``randomize`` here replaces the training's whole ``randomize``): a mapping of keys of
    :data:`EVAL_ENV_OPTIONS` (``max_time_s: null``: the maneuver's full record), default none
    (``{}``: the evaluations fly the training's options).  A ``max_time_s`` rescales the
    observation's first time entry (``t / max_time_s``: trained on 30 s, evaluated on 53 s, the
    policy observes ``t / 53``) and is then the saved agent's record length
    (``agents.LoadedAgent.env_options``).  The values are the env's to check
    (``agents.training.build`` makes the evaluation env once, before anything is trained)."""
    value = hp.get("eval_env_kwargs", {})
    if value is None:
        return {}
    _mapping("eval_env_kwargs", value, source, "a mapping of env options")
    refuse_unknown("eval_env_kwargs key", value, EVAL_ENV_OPTIONS, source,
                   allowed_text=f"; allowed: {list(EVAL_ENV_OPTIONS)} (an evaluation flies the training's observation and action)")
    if value.get("max_time_s") is not None:
        check_number("eval_env_kwargs.max_time_s", value["max_time_s"], 0, lo_open=True, where=source,
                     allowed="a record length in seconds > 0, or null for the maneuver's full record")
    return copy.deepcopy(value)


#: ``behaviour_cloning``'s keys and their defaults (the learnability study's fit of its bc rows)
BEHAVIOUR_CLONING_DEFAULTS = {"teacher": None, "episodes": 64, "epochs": 300, "batch_size": 4096, "learning_rate": 1e-3}


def behaviour_cloning(hp, algo, source):
    """PPO's actor pretrained by regression on a classical controller's actions before any
    update (:func:`agents.policies.behaviour_clone`): None (default), or a mapping of
    :data:`BEHAVIOUR_CLONING_DEFAULTS`' keys: ``teacher`` (a ``baselines`` name, required), the
    teacher's ``episodes`` (its own whole records from seed 10,000 + the run's seed, on the
    training env's options), the fit's ``epochs``, ``batch_size`` and Adam ``learning_rate``.
    The actor's mean is fitted to the actions: a pure policy at full authority (its action the
    env's), on observations that are the transform's alone (no ``norm_obs``, ``past_actions``
    or ``frame_stack``); not with ``clone`` (the linear path's least squares) or a ``student``."""
    value = hp.get("behaviour_cloning")
    if value is None:
        return None
    _mapping("behaviour_cloning", value, source, f"a mapping of {list(BEHAVIOUR_CLONING_DEFAULTS)}")
    refuse_unknown("behaviour_cloning key", value, BEHAVIOUR_CLONING_DEFAULTS, source)
    out = {**BEHAVIOUR_CLONING_DEFAULTS, **value}
    from baselines import BASELINES

    if out["teacher"] not in BASELINES:
        fail("behaviour_cloning.teacher", out["teacher"], f"one of {sorted(BASELINES)}", where=source)
    for key in ("episodes", "epochs", "batch_size"):
        out[key] = check_whole(f"behaviour_cloning.{key}", out[key], 1, where=source)
    out["learning_rate"] = check_number("behaviour_cloning.learning_rate", out["learning_rate"], 0, lo_open=True, where=source)
    name = f"behaviour_cloning.teacher={out['teacher']!r}"
    if algo != "ppo" or hp.get("policy") == "LinearMlpPolicy":
        raise ValueError(f"{source}: {name} needs algo ppo with a policy other than LinearMlpPolicy (whose linear path the clone "
                         f"setting fits); got {algo} with policy {hp.get('policy')!r}")
    from .residual import PURE_SCALE

    if hp["residual"]["base"] is not None or float(hp["residual"]["scale"]) != PURE_SCALE:
        raise ValueError(f"{source}: {name} needs a pure policy at full authority (residual base null, scale 1: the teacher's "
                         f"action is the policy's); got base {hp['residual']['base']!r}, scale {hp['residual']['scale']!r}")
    if isinstance(hp["normalize"], dict) and hp["normalize"].get("norm_obs"):
        raise ValueError(f"{source}: {name} needs normalize.norm_obs false (the fit reads the transform's observation, "
                         "which the policy would observe normalized)")
    for key, neutral in (("past_actions", 0), ("frame_stack", 1), ("clone", None), ("student", None)):
        if hp.get(key) is not None and hp[key] != neutral:
            raise ValueError(f"{source}: {name} is not allowed with {key}={hp[key]!r}; allowed: {key} {neutral!r} (the fit "
                             "reads the transform's observation alone and is the policy's only start)")
    return out


def ars_zero_time_weights(hp, algo, source):
    """ARS: the weights on the observation's two time entries (its last two) set to zero after
    every update (true), ARS's own (the search's centre) and the policy's, or not (false, the
    default): the flown, evaluated and saved policy is a state feedback without the time's
    terms, while each iteration's candidates perturb them (:attr:`agents.ars.BatchedARS.zero_time_weights`).
    Not with ``past_actions`` or ``frame_stack`` (the time entries are then not the last two)."""
    value = _flag("ars_zero_time_weights", hp, source, False)
    if value:
        for key, neutral in (("past_actions", 0), ("frame_stack", 1)):
            if hp.get(key) is not None and hp[key] != neutral:
                raise ValueError(f"{source}: ars_zero_time_weights=True is not allowed with {key}={hp[key]!r}; allowed: {key} "
                                 f"{neutral!r} (the time entries must be the observation's last two)")
    return value


def ars_objective(hp, algo, source):
    """What scores ARS's candidates: one of :data:`ARS_OBJECTIVES` (left out: the return)."""
    value = hp["ars_objective"]
    if value not in ARS_OBJECTIVES:
        fail("ars_objective", value, list(ARS_OBJECTIVES), where=source)
    return value


def objective_needs_run_on(value, hp, algo, source):
    """``ars_objective: settling_time`` needs episodes that fly on past the env's settle test."""
    run_on = (hp.get("env_kwargs") or {}).get("terminate_on_settle", True)
    if value == "settling_time" and run_on is not False:
        # an episode that ends at the env's settle test would hide a later exit from the band
        raise ValueError(f"{source}: ars_objective='settling_time' needs env_kwargs.terminate_on_settle: false (the episodes "
                         f"fly on past the env's settle test, so that a later exit from the band is scored); got "
                         f"terminate_on_settle={run_on!r}")


def student(hp, algo, source):
    """The student (:func:`agents.student.check_student`: None, or its mapping filled and checked)."""
    from .student import check_student

    return check_student(dict(hp), algo, source)


# -- editing a flat set -------------------------------------------------------------------------
def set_dotted(hp, key, value):
    """``hp[a][b] = value`` for ``key = "a.b"`` (mappings created where missing); in place."""
    parts = key.split(".")
    node = hp
    for i, part in enumerate(parts[:-1]):
        if node.get(part) is None:
            node[part] = {}
        if not isinstance(node[part], dict):
            raise ValueError(f"{key}: {'.'.join(parts[:i + 1])} is {node[part]!r}, not a mapping")  # noqa: TRY004 (a description error)
        node = node[part]
    node[parts[-1]] = copy.deepcopy(value)
    return hp


def set_eval(hp, every=None, episodes=None, seed=None, checkpoint_every=None, checkpoints_follow=True):
    """Set the periodic evaluation of the flat set ``hp`` (in place; None leaves a key as it
    is): ``eval.every``, ``eval.episodes``, ``eval.seed`` and ``checkpoint_every``.  A new
    ``every`` moves the checkpoints with it unless ``checkpoint_every`` is given or
    ``checkpoints_follow`` is false: it clears ``checkpoint_every``, whose default (the
    evaluation interval) the validation fills.  Returns ``hp``."""
    ev = hp.setdefault("eval", {})
    for key, value in (("every", every), ("episodes", episodes), ("seed", seed)):
        if value is not None:
            ev[key] = int(value)
    if checkpoint_every is not None:
        hp["checkpoint_every"] = int(checkpoint_every)
    elif every is not None and checkpoints_follow:
        hp.pop("checkpoint_every", None)
    return hp
