"""A sweep's description: the YAML file of ``python sweep.py FILE.yaml``, loaded, validated and
normalized by :func:`load_sweep` (its schema: ``docs/training.md``, "sweep.py")."""

from __future__ import annotations

import copy
import json
import os

from scole_gym.evaluation import SUMMARY_METRICS
from scole_gym.validation import check_choice, check_int, fail, parse_number

from ..config import ALGOS, EVAL_DEFAULTS, setting_names
from ..training_options import FINAL_EPISODES

__all__ = ["DEFAULT_MODES", "SEARCH_TYPES", "SWEEP_KEYS", "SWEEP_METRICS", "load_sweep"]

#: the metrics a sweep can rank by: the evaluator's summary (``EvaluationResult.summary``)
SWEEP_METRICS = SUMMARY_METRICS
#: the default ``mode`` of the metrics that are better large (the others: ``min``)
DEFAULT_MODES = {"return": "max", "settled_fraction": "max"}
#: the keys of a sweep description: (required, meaning)
SWEEP_KEYS = {
    "algo": (True, " | ".join(ALGOS)),
    "env": (True, "an environment id"),
    "env_kwargs": (False, "env keyword arguments over the hyperparameter file's"),
    "hyperparams_file": (False, "the base hyperparameter YAML (default: the shipped one)"),
    "overrides": (False, "fixed hyperparameters over the base set"),
    "seeds": (True, "a list of integer training seeds"),
    "timesteps": (True, "the training budget of every trial"),
    "eval": (False, f"{{{', '.join(EVAL_DEFAULTS)}}} of the evaluations"),
    "search": (False, "the hyperparameter search space"),
    "num_samples": (False, "repeats of the grid (random search)"),
    "metric": (True, "the metric to optimize"),
    "mode": (False, "min | max"),
    "plots": (False, "train.py's plots in every run directory"),
    "final_episodes": (False, f"held-out episodes of each trial's final table, which ranks it (default train.py's: "
                              f"{FINAL_EPISODES}, or eval.episodes if more)"),
    "max_concurrent_trials": (False, "the most trials at once"),
}
#: ``{type: ...}`` search specifications and their keys
SEARCH_TYPES = {
    "grid": ("values",),
    "choice": ("values",),
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "randint": ("low", "high"),
}
#: hyperparameters of a base set that a sweep may not override (it has its own keys for them)
_RESERVED = {"n_timesteps": "the budget is the sweep's 'timesteps'", "eval": "the evaluation is the sweep's 'eval'",
             "seed": "the seeds are the sweep's 'seeds'"}


def _check(cond, source, msg):
    if not cond:
        raise ValueError(f"{source}: {msg}")


def _number(value, source, key, integer=False):
    return parse_number(key, value, integer, where=source)  # YAML reads 1e-4 (no dot) as a string


def _count(value, source, key):
    """A count of the description: an integer >= 1."""
    return check_int(key, _number(value, source, key, integer=True), 1, where=source)


def _hyperparam_names(algo):
    """The keys a sweep may set: :func:`agents.config.setting_names` (the algorithm's arguments,
    the policy and every setting of :class:`agents.config.RunConfig`) but the sweep's own."""
    return [k for k in setting_names(algo) if k not in _RESERVED]


def _check_hyperparam_key(key, allowed, source, where):
    _check(isinstance(key, str) and key, source, f"{where} key {key!r} is not allowed; allowed: a hyperparameter name")
    top = key.split(".", 1)[0]
    if top in _RESERVED:
        raise ValueError(f"{source}: {where} key {key!r} is not allowed: {_RESERVED[top]}")
    if top not in allowed:
        raise ValueError(f"{source}: {where} key {key!r} is not a hyperparameter of this algorithm; allowed: {allowed} "
                         "(a dotted key such as policy_kwargs.log_std_init sets one entry of a mapping)")
    _check(all(key.split(".")), source, f"{where} key {key!r} has an empty part")


def _search_spec(key, spec, source):
    """The normalized ``{type, ...}`` of one search entry."""
    where = f"search.{key}"
    if isinstance(spec, list):
        spec = {"grid": spec}
    if not isinstance(spec, dict):
        fail(where, spec, f"a list (a grid) or a mapping {{type: {'|'.join(SEARCH_TYPES)}, ...}} (a fixed value goes in 'overrides')",
             where=source)
    if "grid" in spec and "type" not in spec:
        _check(set(spec) == {"grid"}, source, f"{where}: a grid is {{grid: [values]}}, got keys {sorted(spec)}")
        spec = {"type": "grid", "values": spec["grid"]}
    kind = spec.get("type")
    if kind not in SEARCH_TYPES:
        fail("type", kind, f"{list(SEARCH_TYPES)} (or a list: a grid)", where=f"{source}: {where}")
    keys = SEARCH_TYPES[kind]
    bad = sorted(set(spec) - {"type", *keys})
    missing = [k for k in keys if k not in spec]
    _check(not bad, source, f"{where}: unknown key(s) {bad} for type {kind}; allowed: {list(keys)}")
    _check(not missing, source, f"{where}: type {kind} needs {list(keys)}, missing {missing}")
    if kind in ("grid", "choice"):
        vals = spec["values"]
        if not (isinstance(vals, list) and vals):
            fail("values", vals, "a non-empty list", where=f"{source}: {where}")
        return {"type": kind, "values": copy.deepcopy(vals)}
    integer = kind == "randint"
    low = _number(spec["low"], source, f"{where}.low", integer)
    high = _number(spec["high"], source, f"{where}.high", integer)
    _check(low < high, source, f"{where}: low={low!r} must be below high={high!r}")
    if kind == "loguniform":
        _check(low > 0, source, f"{where}: low={low!r} is not allowed for loguniform; allowed: > 0")
    return {"type": kind, "low": low, "high": high}


def _read_document(sweep, source):
    """``(doc, base_dir, source)`` of a YAML path or a mapping."""
    import yaml

    if not isinstance(sweep, (str, os.PathLike)):
        return sweep, os.getcwd(), source or "sweep"
    path = os.fspath(sweep)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"sweep description not found: {path}")
    source = source or path
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ValueError(f"{source}: not valid YAML: {exc}") from None
    return doc, os.path.dirname(os.path.abspath(path)), source


def _check_keys(doc, source):
    _check(isinstance(doc, dict), source, f"expected a mapping of {list(SWEEP_KEYS)}, got {doc!r}")
    bad = sorted(set(doc) - set(SWEEP_KEYS))
    _check(not bad, source, f"unknown key(s) {bad}; allowed: {list(SWEEP_KEYS)}")
    missing = [k for k, (req, _) in SWEEP_KEYS.items() if req and k not in doc]
    _check(not missing, source, f"missing required key(s) {missing} ({'; '.join(f'{k}: {SWEEP_KEYS[k][1]}' for k in missing)})")
    for key in ("env_kwargs", "overrides", "eval", "search"):
        val = doc.get(key)
        if not (val is None or isinstance(val, dict)):
            fail(key, val, "a mapping", where=source)


def _settings(doc, source):
    """The description's own settings: algorithm, env, metric and mode, seeds, budget, samples,
    concurrency, plots."""
    from scole_gym.envs import resolve_env_id

    algo = doc["algo"]
    check_choice("algo", algo, ALGOS, where=source)
    env_id = resolve_env_id(doc["env"], where=f"{source}: env")
    metric = doc["metric"]
    _check(metric in SWEEP_METRICS, source, f"metric={metric!r} is not allowed; allowed (the evaluator's metrics): {list(SWEEP_METRICS)}")
    mode = doc.get("mode") or DEFAULT_MODES.get(metric, "min")
    check_choice("mode", mode, ("min", "max"), where=source)
    seeds = doc["seeds"]
    if not (isinstance(seeds, list) and seeds):
        fail("seeds", seeds, "a non-empty list of integers", where=source)
    seeds = [_number(s, source, "seeds[]", integer=True) for s in seeds]
    _check(len(set(seeds)) == len(seeds), source, f"seeds={seeds!r} repeats a seed")
    timesteps = _count(doc["timesteps"], source, "timesteps")
    num_samples = _count(doc.get("num_samples", 1), source, "num_samples")
    mct = doc.get("max_concurrent_trials")
    if mct is not None:
        mct = _count(mct, source, "max_concurrent_trials")
    plots = doc.get("plots", True)
    if not isinstance(plots, bool):
        fail("plots", plots, "true or false", where=source)
    final_episodes = doc.get("final_episodes")  # (None: train.py's rule, FINAL_EPISODES or eval.episodes if more)
    if final_episodes is not None:
        final_episodes = _count(final_episodes, source, "final_episodes")
    return {"algo": algo, "env_id": env_id, "metric": metric, "mode": mode, "seeds": seeds, "timesteps": timesteps,
            "num_samples": num_samples, "max_concurrent_trials": mct, "plots": plots, "final_episodes": final_episodes}


def _base_config(doc, source, base_dir, algo, env_id, timesteps, allowed):
    """``(config, file)``: the :class:`agents.config.RunConfig` of every trial, the file's with
    the description's ``env_kwargs``, ``overrides``, ``eval`` and budget applied
    (:meth:`~agents.config.RunConfig.with_overrides`)."""
    from agents.config import RunConfig
    from agents.hyperparams import hyperparams_path

    hp_file = doc.get("hyperparams_file")
    if hp_file is not None:
        if not isinstance(hp_file, str):
            fail("hyperparams_file", hp_file, "a path", where=source)
        hp_file = os.path.normpath(os.path.join(base_dir, os.path.expanduser(hp_file)))
    try:
        config = RunConfig.load(env_id, algo, hp_file)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"{source}: hyperparams_file: {exc}") from None
    overrides = doc.get("overrides") or {}
    for key in overrides:
        _check_hyperparam_key(key, allowed, source, "overrides")
    ev = doc.get("eval") or {}
    bad = sorted(set(ev) - set(EVAL_DEFAULTS))
    _check(not bad, source, f"eval: unknown key(s) {bad}; allowed: {list(EVAL_DEFAULTS)}")
    ev = {f"eval_{k}": _number(v, source, f"eval.{k}", integer=True) for k, v in ev.items()}
    try:
        config = config.with_overrides(env_kwargs=doc.get("env_kwargs") or {}, settings=overrides, timesteps=timesteps,
                                       checkpoints_follow="checkpoint_every" not in overrides, source=f"{source} (hyperparameters)", **ev)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(source) else f"{source}: overrides.{msg}" if msg.split(":")[0] in overrides
                         else f"{source}: {msg}") from None
    return config, hp_file or hyperparams_path(env_id, algo)


def _search(doc, source, config, allowed):
    """The normalized search space, each grid value checked on the base configuration."""
    search = {}
    for key, spec in (doc.get("search") or {}).items():
        _check_hyperparam_key(key, allowed, source, "search")
        search[key] = _search_spec(key, spec, source)
        for value in search[key].get("values", ()):  # what can be checked before a trial runs
            where = f"{source}: search.{key}={value!r}"
            try:
                config.with_overrides(settings={key: value}, source=where)
            except (TypeError, ValueError) as exc:
                msg = str(exc)
                raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    return search


def load_sweep(sweep, source=None):
    """The validated, normalized description of a sweep (a new JSON-serializable dict).

    ``sweep``: a YAML file path or a mapping (relative paths in a mapping are relative to the
    current directory).  Raises ``ValueError`` naming the bad key or value and what is allowed
    (``FileNotFoundError`` for a missing file).  The result holds ``algo``, ``env_id``, the
    resolved base ``hyperparams`` (file, ``env_kwargs``, ``overrides``, ``eval`` and the budget
    applied), ``hyperparams_file``, ``search`` (``{key: {type, ...}}``), ``seeds``,
    ``num_samples``, ``timesteps``, ``metric``, ``mode``, ``plots``, ``final_episodes``,
    ``max_concurrent_trials`` and ``n_trials`` (seeds x grid points x ``num_samples``)."""
    doc, base_dir, source = _read_document(sweep, source)
    _check_keys(doc, source)
    settings = _settings(doc, source)
    algo = settings["algo"]
    allowed = _hyperparam_names(algo)
    config, hp_file = _base_config(doc, source, base_dir, algo, settings["env_id"], settings["timesteps"], allowed)
    search = _search(doc, source, config, allowed)
    n_grid = 1
    for spec in search.values():
        if spec["type"] == "grid":
            n_grid *= len(spec["values"])
    out = {"format": 1, "algo": algo, "env_id": settings["env_id"], "hyperparams_file": hp_file, "hyperparams": config.hyperparams(),
           "search": search, **{k: settings[k] for k in ("seeds", "num_samples", "timesteps", "metric", "mode", "plots",
                                                        "final_episodes", "max_concurrent_trials")},
           "n_trials": len(settings["seeds"]) * n_grid * settings["num_samples"]}
    try:
        return json.loads(json.dumps(out))
    except TypeError as exc:
        raise ValueError(f"{source}: values must be plain YAML scalars, lists and mappings: {exc}") from None
