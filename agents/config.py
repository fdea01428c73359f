"""A run's configuration: one frozen :class:`RunConfig`, read and validated in one place.

A run trains one algorithm on one env with one hyperparameter set.  Its configuration is a
:class:`RunConfig`: the algorithm, the constructor arguments of the SB3 / sb3-contrib algorithm
(``agent``: ``policy``, ``policy_kwargs``, ``learning_rate`` ...) and the project's settings, one
field each (the budget, the vector env, the normalization, the env options, the residual
(:class:`ResidualConfig`), the periodic evaluation (:class:`EvalConfig`), the checkpoints, the
observation transform, the clone, the student, the wall-clock budget, the evaluations' own env
options, the behaviour cloning ...).  Each setting's default and its rules are
declared beside it (the :data:`SETTINGS` table: a :class:`Setting` per field), and every way a
run is configured goes through it:

    cfg = RunConfig.load("scole_gym/OrbitSlew-v0", "ars")           # a YAML file (rl-zoo3's layout)
    cfg = RunConfig.from_hyperparams({"n_timesteps": 10_000}, "ppo")  # a flat set (as in memory)
    cfg = cfg.with_overrides(timesteps=20_000, eval_every=5_000)     # train.py's flags, a sweep's keys
    cfg.eval.every, cfg.residual.base, cfg.agent["learning_rate"]
    hp = cfg.hyperparams()                                           # the flat set (a new dict)
    doc = cfg.to_document("scole_gym/OrbitSlew-v0")                  # the file layout (hyperparams.yml)

Every constructor validates (a bad key or value is a ``ValueError`` naming it and what is
allowed; an unknown project key, file section key, ARS argument or override is refused by name;
an unknown PPO or SAC argument, ``gama``, is not checked here: SB3 itself refuses it, a
``TypeError`` naming it, when the model is built), so a :class:`RunConfig` holds checked
settings and its readers check nothing again.  The flat
set (:meth:`RunConfig.hyperparams`) is what :func:`agents.hyperparams.validate_hyperparams` has
always returned, key for key and in the same order; ``train.py`` (:func:`agents.training.train_run`),
``sweep.py`` (:func:`agents.sweeps.description.load_sweep`) and the run directory read and write
a run's configuration through this type.  Every key: ``docs/training.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import types
from dataclasses import dataclass, field

from scole_gym.validation import UserError

from . import config_rules as rules
from .config_rules import ALGOS, ARS_KEYS, ARS_OBJECTIVES, VEC_ENVS, Setting
from .wrappers import DEFAULT_OBSERVATION_TRANSFORM

__all__ = ["AGENT_KEYS", "ALGOS", "ARS_KEYS", "ARS_OBJECTIVES", "EVAL_DEFAULTS", "OVERRIDES", "PROJECT_KEYS", "SETTINGS", "VEC_ENVS",
           "EvalConfig", "FrozenDict", "FrozenList", "ResidualConfig", "RunConfig", "Setting", "setting_names", "thawed", "validate"]


def _refuse_mutation(*args, **kwargs):
    raise TypeError("a RunConfig is frozen: derive a changed one with with_overrides (hyperparams() gives a new plain dict)")


class FrozenDict(dict):
    """A read-only dict (a :class:`RunConfig`'s mappings): every mutation is a ``TypeError``;
    equal to the plain dict of its items, pickled and copied as itself, not hashable."""

    __slots__ = ()

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse_mutation

    def __reduce__(self):
        return (FrozenDict, (dict(self),))


class FrozenList(list):
    """A read-only list (a :class:`RunConfig`'s lists, kept lists so that the flat set's types
    are the file's): every mutation is a ``TypeError``; equal to the plain list of its items."""

    __slots__ = ()

    __setitem__ = __delitem__ = __iadd__ = __imul__ = append = clear = extend = insert = pop = remove = reverse = sort = _refuse_mutation

    def __reduce__(self):
        return (FrozenList, (list(self),))


def _freeze(value):
    """``value`` with each dict and list in it, deeply, a new :class:`FrozenDict` / :class:`FrozenList`
    (tuples stay tuples, their items frozen)."""
    if isinstance(value, dict):
        return FrozenDict({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return FrozenList(_freeze(v) for v in value)
    if type(value) is tuple:
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value):
    """A new plain copy of ``value`` (the inverse of :func:`_freeze`: dicts and lists plain again)."""
    if isinstance(value, dict):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_thaw(v) for v in value]
    if type(value) is tuple:
        return tuple(_thaw(v) for v in value)
    return copy.deepcopy(value)


def thawed(value):
    """A new plain, mutable copy of a :class:`RunConfig`'s value (its dicts and lists plain
    again, deeply): what the flat set holds, for the code that builds envs, policies and files
    from it (an env, a callback or a file writer may keep or change what it is given)."""
    return _thaw(value)


@dataclass(frozen=True)
class ResidualConfig:
    """The residual of a run (its ``residual``; ``env_wrapper`` in a file): the base controller
    ``base`` under the policy (a name of :data:`agents.residual.BASES`, None for a pure policy),
    the policy's authority ``scale`` (a fraction of the actuator limits, a number or one per
    actuator; None: :func:`agents.residual.default_scale` of the base, the one rule of it) and
    the base's keyword arguments ``base_kwargs`` (held read-only: :class:`FrozenDict`, a list
    scale a :class:`FrozenList`; not hashable, as :class:`RunConfig`)."""

    __hash__ = None

    base: str | None = None
    scale: float | list | None = None
    base_kwargs: dict = field(default_factory=dict)

    def __post_init__(self):
        from .residual import base_name, default_scale

        object.__setattr__(self, "base", base_name(self.base))
        scale = default_scale(self.base) if self.scale is None else self.scale
        object.__setattr__(self, "scale", _freeze(scale))
        object.__setattr__(self, "base_kwargs", _freeze(dict(self.base_kwargs or {})))

    def as_dict(self):
        """The flat set's ``residual``: ``{base, scale, base_kwargs}`` (a new plain dict)."""
        return {"base": self.base, "scale": _thaw(self.scale), "base_kwargs": _thaw(self.base_kwargs)}


@dataclass(frozen=True)
class EvalConfig:
    """The periodic evaluation of a run (its ``eval``): every ``every`` steps, ``episodes``
    episodes from seed ``seed`` (these defaults are the only ones: :data:`EVAL_DEFAULTS`)."""

    every: int = 50_000
    episodes: int = 3
    seed: int = 1000

    def as_dict(self):
        """The flat set's ``eval``: ``{every, episodes, seed}`` (a new dict)."""
        return dataclasses.asdict(self)


#: the periodic evaluation where a set does not give it, key by key (read-only; from
#: :class:`EvalConfig`'s fields: ``EvalCallback`` and ``report.compare`` take their defaults from it)
EVAL_DEFAULTS = types.MappingProxyType({f.name: f.default for f in dataclasses.fields(EvalConfig)})


def _setting(step, check, **rule):
    """A :class:`RunConfig` field of a project setting, default None (not given: the check
    fills its default), its :class:`Setting` in the metadata."""
    return field(default=None, metadata={"setting": Setting(step, check, **rule)})


#: policies that read one asinh observation (the default transform, no entries appended)
_OWN_LAYOUT = ("LinearActorPolicy", "LinearMlpPolicy")
_LAYOUT_WHY = "the policy reads one asinh observation, no entries appended, its trailing entries the time's"


@dataclass(frozen=True)
class RunConfig:
    """The configuration of one training run, validated (see the module docstring).

    Build it with :meth:`load` (a YAML file), :meth:`from_document` (a parsed file),
    :meth:`from_hyperparams` (a flat set) or :meth:`with_overrides` (a changed copy); the
    constructor itself (``RunConfig("ppo", n_timesteps=1000, agent={...})``) validates too, None
    standing for "not given" (the setting's default).  ``agent``: the constructor arguments of
    the algorithm (``policy`` filled); each setting a field (:data:`SETTINGS`: its default and
    rules); ``order``: the flat set's key order (not compared: the flat set and
    ``hyperparams.yml`` keep the order of the file they came from).  Its dicts and lists
    (``agent``, ``env_kwargs``, ``normalize``, ``student``, the residual's, deeply) are read-only
    (:class:`FrozenDict`, :class:`FrozenList`: a mutation is a ``TypeError``); derive a new
    configuration with :meth:`with_overrides`.

    Not hashable (``__hash__ = None``): its read-only dicts are still dicts, and a hash of a
    configuration would have to define one for every value a set may hold; compare with ``==``."""

    __hash__ = None

    algo: str
    n_timesteps: int = _setting(1, rules.n_timesteps, zoo=True)
    n_envs: int = _setting(2, rules.n_envs, zoo=True)
    vec_env: str = _setting(3, rules.vec_env, algos=("ars",), algo_ok=lambda v: v == "batched", algo_allowed="['batched']",
                            algo_why="BatchedARS evaluates every candidate in one batched env")
    normalize: dict | bool = _setting(5, rules.normalize, zoo=True, algos=("ars",), algo_ok=lambda v: not v, algo_allowed="false",
                                      algo_shows_given=True,
                                      algo_why="BatchedARS acts on the observation itself; observation_transform: linear gives "
                                               "it linear units")
    env_kwargs: dict = _setting(6, rules.env_kwargs, zoo=True)
    residual: ResidualConfig = _setting(7, rules.residual, zoo=True)
    eval: EvalConfig = _setting(8, rules.evaluation)
    checkpoint_every: int = _setting(9, rules.checkpoint_every)
    save_replay_buffer: bool = _setting(10, rules.save_replay_buffer)
    observation_transform: str = _setting(4, rules.observation_transform, policies=("LinearActorPolicy",),
                                          neutral=DEFAULT_OBSERVATION_TRANSFORM, policy_allowed=f"[{DEFAULT_OBSERVATION_TRANSFORM!r}]",
                                          policy_why="the policy reads the asinh observation and takes the linear units itself")
    clone: str | None = _setting(14, rules.clone, nullable=True)
    critic_warmup: int = _setting(13, rules.critic_warmup, algos=("ars",), algo_ok=lambda v: not v, algo_allowed="0",
                                  algo_why="it is PPO's and SAC's")
    ars_objective: str | None = _setting(15, rules.ars_objective, omit=True, algos=("ppo", "sac"), algo_ok=lambda v: v == "return",
                                         algo_allowed="'return' or none", algo_why="it scores ARS's candidates",
                                         then=rules.objective_needs_run_on)
    past_actions: int | None = _setting(11, rules.past_actions, omit=True, policies=_OWN_LAYOUT, neutral=0,
                                        policy_why=_LAYOUT_WHY)
    student: dict | None = _setting(16, rules.student, nullable=True)
    frame_stack: int | None = _setting(12, rules.frame_stack, omit=True, policies=_OWN_LAYOUT, neutral=1,
                                       policy_why=_LAYOUT_WHY)
    curriculum: dict | None = _setting(17, rules.curriculum, omit=True)
    max_minutes: float | None = _setting(18, rules.max_minutes, omit=True)
    shaping: bool | None = _setting(19, rules.shaping, omit=True, algos=("ars",), algo_ok=lambda v: not v, algo_allowed="false",
                                    algo_why="BatchedARS takes no VecEnv wrapper on its env")
    ars_common_random_numbers: bool | None = _setting(20, rules.ars_common_random_numbers, omit=True, algos=("ppo", "sac"),
                                                      algo_ok=lambda v: v, algo_allowed="true or none",
                                                      algo_why="it pairs ARS's mirror candidates")
    eval_env_kwargs: dict | None = _setting(21, rules.eval_env_kwargs, omit=True)
    behaviour_cloning: dict | None = _setting(22, rules.behaviour_cloning, omit=True)
    ars_zero_time_weights: bool | None = _setting(23, rules.ars_zero_time_weights, omit=True, algos=("ppo", "sac"),
                                                  algo_ok=lambda v: not v, algo_allowed="false or none",
                                                  algo_why="it sets ARS's linear policy's weights")
    agent: dict = field(default_factory=dict)
    order: tuple = field(default=(), compare=False, repr=False)

    def __post_init__(self):
        misplaced = [k for k in self.agent if k in SETTINGS]
        if misplaced:
            raise ValueError(f"RunConfig: {misplaced} in agent are project settings, not the algorithm's arguments: give "
                             f"them as fields (RunConfig({self.algo!r}, {misplaced[0]}=...))")
        flat = validate(self._given(), self.algo)
        for name, value in _fields_of(flat).items():
            object.__setattr__(self, name, _freeze(value))

    # -- the flat set ---------------------------------------------------------------------------
    def _given(self):
        """The flat set of the fields as given (None: not given), in :attr:`order` (a new plain dict)."""
        given = {k: _thaw(v) for k, v in self.agent.items()}
        for name in AGENT_KEYS:
            value = getattr(self, name)
            if isinstance(value, (ResidualConfig, EvalConfig)):
                value = value.as_dict()
            if value is not None or SETTINGS[name].nullable:
                given[name] = _thaw(value)
        first = [k for k in self.order if k in given]
        return {k: given[k] for k in first + [k for k in given if k not in first]}

    def hyperparams(self):
        """The flat set (a new dict): what :func:`agents.hyperparams.validate_hyperparams`
        returns, the agent's arguments and the settings side by side, in the set's key order."""
        return self._given()

    @classmethod
    def from_hyperparams(cls, hp, algo, source="hyperparameters"):
        """The configuration of a flat set ``hp`` (the agent's arguments and the settings in one
        mapping; the residual as ``residual`` or as rl-zoo3's ``env_wrapper``); ``ValueError``
        naming ``source`` and the bad key or value."""
        flat = validate(hp, algo, source)
        return cls(algo, **_fields_of(flat))

    @classmethod
    def from_document(cls, doc, env_id, algo, source="hyperparameters"):
        """The configuration of a parsed hyperparameter file ``doc`` (rl-zoo3's layout: the
        ``env_id`` section and the project's, :func:`agents.hyperparams.from_file_document`)."""
        from .hyperparams import flat_set_of_document

        return cls.from_hyperparams(flat_set_of_document(doc, env_id, source), algo, source)

    @classmethod
    def load(cls, env_id, algo, path=None):
        """The configuration of the YAML file ``path`` (default: the shipped one for ``env_id``
        and ``algo``, :func:`agents.hyperparams.hyperparams_path`)."""
        from .hyperparams import read_document, resolve_env_id

        env_id = resolve_env_id(env_id)
        doc, source = read_document(env_id, algo, path)
        return cls.from_document(doc, env_id, algo, source)

    def to_document(self, env_id):
        """The file layout of the configuration (a dict for ``yaml.safe_dump``): what
        :meth:`load` reads back and rl-zoo3 loads."""
        from .hyperparams import to_file_document

        return to_file_document(env_id, self.hyperparams())

    def sb3_kwargs(self):
        """The SB3 constructor keyword arguments (policy excluded; schedules and activations built)."""
        from .hyperparams import sb3_kwargs

        return sb3_kwargs(self.hyperparams())

    # -- overrides ------------------------------------------------------------------------------
    def with_overrides(self, *, resumed=False, checkpoints_follow=None, source="hyperparameters", **overrides):
        """A new configuration with ``overrides`` applied (names of :data:`OVERRIDES`; None
        leaves a value as it is), validated.  ``env_kwargs`` and ``eval_env_kwargs`` merge over the set's; ``settings``
        (``{dotted key: value}``, a sweep's ``overrides`` and search values) set keys of the flat
        set; ``residual`` a base name ("none": a pure policy, at the pure scale); a new
        ``eval_every`` moves the checkpoints with it unless ``checkpoint_every`` is given or
        ``checkpoints_follow`` is false (default: not ``resumed``).  ``resumed``: the env options
        and the residual may not change (a :class:`UserError`)."""
        bad = sorted(set(overrides) - set(OVERRIDES))
        if bad:
            raise ValueError(f"unknown override(s) {bad}; allowed: {list(OVERRIDES)}")
        hp = self.hyperparams()
        _override_env_kwargs(hp, overrides.get("env_kwargs"), resumed)
        _override_eval_env_kwargs(hp, overrides.get("eval_env_kwargs"), resumed)
        for key, value in (overrides.get("settings") or {}).items():
            rules.set_dotted(hp, key, value)
        _override_residual(hp, overrides.get("residual"), overrides.get("residual_scale"), resumed)
        for name, key in (("timesteps", "n_timesteps"), ("n_envs", "n_envs")):
            if overrides.get(name) is not None:
                hp[key] = int(overrides[name])
        if overrides.get("max_minutes") is not None:  # (a resumed session may have another budget)
            hp["max_minutes"] = overrides["max_minutes"]
        rules.set_eval(hp, every=overrides.get("eval_every"), episodes=overrides.get("eval_episodes"),
                       seed=overrides.get("eval_seed"), checkpoint_every=overrides.get("checkpoint_every"),
                       checkpoints_follow=not resumed if checkpoints_follow is None else checkpoints_follow)
        return RunConfig.from_hyperparams(hp, self.algo, source)


#: the overrides of :meth:`RunConfig.with_overrides`, each with its ``train.py`` flag (None: a
#: sweep's only) and what it sets; ``train.py``'s flags of them and :class:`agents.training.TrainOptions`'
#: fields are these names (tests/agents/test_config.py holds them to it)
OVERRIDES = {
    "env_kwargs": ("--env-kwargs", "env keyword arguments, merged over the YAML's env_kwargs"),
    "residual": ("--residual", "base controller under the policy (none: a pure policy)"),
    "residual_scale": ("--residual-scale", "residual authority, a fraction of the actuator limits"),
    "timesteps": ("--timesteps", "total training budget in env steps (default: the YAML's n_timesteps), rounded up to "
                                 "whole rollouts: PPO collects n_envs x n_steps steps per update, SAC n_envs x train_freq; "
                                 "the start message and the progress bar show the steps that will be trained. ARS trains whole "
                                 "iterations (2 n_delta x n_eval_episodes episodes, of lengths not known in advance) until the "
                                 "model has seen at least the budget"),
    "n_envs": ("--n-envs", "parallel envs (default: the YAML's n_envs; ARS: 2 n_delta n_eval_episodes, derived)"),
    "eval_every": ("--eval-every", "steps between evaluations (default: the YAML's eval.every)"),
    "eval_episodes": ("--eval-episodes", "episodes per periodic evaluation (default: the YAML's eval.episodes)"),
    "eval_seed": (None, "the first seed of the periodic evaluations (a sweep's eval.seed)"),
    "checkpoint_every": ("--checkpoint-every", "steps between checkpoints (default: the eval interval)"),
    "max_minutes": ("--max-minutes", "the training session's wall-clock budget in minutes (the max_minutes setting; default: "
                                     "the YAML's, else none): whichever of it and the step budget comes first ends the training"),
    "eval_env_kwargs": ("--eval-env-kwargs", "the evaluations' own env options (max_time_s, randomize, reward_weights; the "
                                             "eval_env_kwargs setting), merged over the YAML's: the periodic evaluations and the "
                                             "final table fly them over the training's options"),
    "settings": (None, "{dotted key: value} of the flat set (a sweep's overrides and search values)"),
}

#: the project's settings: each :class:`RunConfig` field with its :class:`Setting`, in the
#: order of the fields (the order of :data:`AGENT_KEYS`)
SETTINGS = {f.name: f.metadata["setting"] for f in dataclasses.fields(RunConfig) if "setting" in f.metadata}
#: keys of a flat set that are not constructor arguments of the SB3 algorithm: the settings
AGENT_KEYS = tuple(SETTINGS)
#: the keys of the file's project section (:data:`agents.hyperparams.PROJECT_SECTION`): the
#: settings that rl-zoo3 does not read
PROJECT_KEYS = tuple(k for k, s in SETTINGS.items() if not s.zoo)


def setting_names(algo):
    """The names a flat set of ``algo`` may hold: the constructor arguments of its class
    (:func:`agents.factory.algo_class`, but the env, seed, device and logging ones), ``policy``,
    ``policy_kwargs`` and the settings (:data:`AGENT_KEYS`), sorted (a sweep's keys)."""
    import inspect

    from agents.factory import algo_class

    skip = ("self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model", "kwargs")
    names = [p for p in inspect.signature(algo_class(algo).__init__).parameters if p not in skip]
    return sorted(set(names) | {"policy", "policy_kwargs", *AGENT_KEYS})


def validate(hp, algo, source="hyperparameters"):
    """The validated flat set of ``hp`` (a new dict): the agent's arguments checked
    (:func:`agents.config_rules.check_agent_args`), then each setting of :data:`SETTINGS` in its
    step's order, filled from its default, checked and held to its declared algorithm and
    policy rules (:meth:`Setting.apply`).  ``ValueError`` naming ``source`` and what is allowed."""
    hp = rules.check_agent_args(hp, algo, source, AGENT_KEYS)
    for name, setting in sorted(SETTINGS.items(), key=lambda item: item[1].step):
        if setting.omit and name not in hp:
            continue
        hp[name] = setting.apply(name, hp, algo, source)
    return hp


def _fields_of(flat):
    """The :class:`RunConfig` fields (but ``algo``) of a validated flat set."""
    out = {name: flat.get(name) for name in AGENT_KEYS}
    out["residual"] = ResidualConfig(**flat["residual"])
    out["eval"] = EvalConfig(**flat["eval"])
    out["agent"] = {k: v for k, v in flat.items() if k not in SETTINGS}
    out["order"] = tuple(flat)
    return out


def _override_env_kwargs(hp, env_kwargs, resumed):
    if env_kwargs is None:
        return
    merged = {**hp["env_kwargs"], **env_kwargs}
    if resumed and merged != hp["env_kwargs"]:
        raise UserError(f"--env-kwargs cannot change on --resume (the run was trained on {hp['env_kwargs']})")
    hp["env_kwargs"] = merged


def _override_eval_env_kwargs(hp, eval_env_kwargs, resumed):
    """``--eval-env-kwargs`` merged over the flat set's ``eval_env_kwargs`` (in place; a resumed
    run's may not change: its evaluations, which pick ``best/``, are of one env)."""
    if eval_env_kwargs is None:
        return
    if not isinstance(eval_env_kwargs, dict):
        raise ValueError(f"--eval-env-kwargs must be a mapping of env options, got {eval_env_kwargs!r}")  # noqa: TRY004
    merged = {**(hp.get("eval_env_kwargs") or {}), **eval_env_kwargs}
    if resumed and merged != (hp.get("eval_env_kwargs") or {}):
        raise UserError(f"--eval-env-kwargs cannot change on --resume (the run is evaluated on {hp.get('eval_env_kwargs') or {}})")
    hp["eval_env_kwargs"] = merged


def _override_residual(hp, residual, residual_scale, resumed):
    """``--residual`` and ``--residual-scale`` over the flat set ``hp`` (in place)."""
    from .residual import PURE_SCALE, base_name

    if residual is not None:
        base = base_name(residual)
        if resumed and base != hp["residual"]["base"]:
            raise UserError(f"--residual cannot change on --resume (the run's base is {hp['residual']['base']})")
        if base != hp["residual"]["base"]:
            # a new base keeps the set's scale, not default_scale(base), as train.py did before the
            # configuration type: --residual lqr over a pure set flies the base at the pure scale
            # 1.0 (give --residual-scale for another); "none" is a pure policy at PURE_SCALE
            hp["residual"] = {"base": base, "scale": hp["residual"]["scale"] if base else PURE_SCALE, "base_kwargs": {}}
    if residual_scale is not None:
        if resumed and residual_scale != hp["residual"]["scale"]:
            raise UserError(f"--residual-scale cannot change on --resume (the run's scale is {hp['residual']['scale']!r}, "
                            f"given {residual_scale!r})")
        hp["residual"]["scale"] = float(residual_scale)
