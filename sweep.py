"""Seed and hyperparameter sweeps of ``train.py`` on Ray Tune, on one machine or a Ray cluster.

    python sweep.py sweeps/orbit_ppo_seeds.yaml                   # a local Ray instance on every core
    python sweep.py sweeps/orbit_ppo_seeds.yaml --num-cpus 2      # ... on two of them
    python sweep.py sweeps/orbit_ppo_seeds.yaml --resume          # continue an interrupted sweep
    python sweep.py sweeps/orbit_ppo_seeds.yaml --address HEAD:6379 --storage /mnt/nfs/sweeps

Every trial is one ``train.run([...])`` in its own run directory, with its own seed, the sweep's
budget and the trial's hyperparameters; the sweep ranks the trials by the evaluator's metric the
description names.  ``sweep.run("sweeps/FILE.yaml", out=...)`` does what ``python sweep.py`` does.
The description's schema, the ranking, the outputs and ``--resume``: ``docs/training.md``; Ray
clusters and shared storage: README, "Scaling out with Ray".
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import math
import os
import shutil
import sys
import time

from scole_gym.evaluation import SUMMARY_METRICS
from scole_gym.reporting import format_number, markdown_table, write_csv

__all__ = [
    "DEFAULT_MODES",
    "SEARCH_TYPES",
    "SWEEP_KEYS",
    "SWEEP_METRICS",
    "build_parser",
    "init_ray",
    "load_sweep",
    "main",
    "param_space",
    "rank_rows",
    "run",
]

REPO = os.path.dirname(os.path.abspath(__file__))
RAY_MISSING = 'Ray is not installed; pip install -e ".[ray]"'

#: the metrics a sweep can rank by: the evaluator's summary (``EvaluationResult.summary``)
SWEEP_METRICS = SUMMARY_METRICS
#: the default ``mode`` of the metrics that are better large (the others: ``min``)
DEFAULT_MODES = {"return": "max", "settled_fraction": "max"}
#: the keys of a sweep description: (required, meaning)
SWEEP_KEYS = {
    "algo": (True, "ppo | sac | ars"),
    "env": (True, "an environment id"),
    "env_kwargs": (False, "env keyword arguments over the hyperparameter file's"),
    "hyperparams_file": (False, "the base hyperparameter YAML (default: the shipped one)"),
    "overrides": (False, "fixed hyperparameters over the base set"),
    "seeds": (True, "a list of integer training seeds"),
    "timesteps": (True, "the training budget of every trial"),
    "eval": (False, "{every, episodes, seed} of the evaluations"),
    "search": (False, "the hyperparameter search space"),
    "num_samples": (False, "repeats of the grid (random search)"),
    "metric": (True, "the metric to optimize"),
    "mode": (False, "min | max"),
    "plots": (False, "train.py's plots in every run directory"),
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
#: hyperparameters of a base set that are not SB3 constructor arguments but may be overridden
_AGENT_KEYS = ("policy", "policy_kwargs", "n_envs", "normalize", "env_kwargs", "residual", "checkpoint_every", "save_replay_buffer")
#: ... and those that may not (the sweep has its own keys for them)
_RESERVED = {"n_timesteps": "the budget is the sweep's 'timesteps'", "eval": "the evaluation is the sweep's 'eval'",
             "seed": "the seeds are the sweep's 'seeds'"}
_NOT_HYPERPARAMS = ("self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model", "kwargs")
TRIAL_FILE = "sweep_trial.json"
TRIAL_HYPERPARAMS = "trial_hyperparams.yml"
STATE_FILE = "sweep.json"


# ---------------------------------------------------------------------------------------------
# the sweep description
# ---------------------------------------------------------------------------------------------
def _check(cond, source, msg):
    if not cond:
        raise ValueError(f"{source}: {msg}")


def _number(value, source, key, integer=False):
    kind = "an integer" if integer else "a number"
    try:
        if isinstance(value, bool):
            raise TypeError
        out = float(value)  # YAML reads 1e-4 (no dot) as a string
        if integer:
            _check(out == int(out), source, f"{key}={value!r} is not allowed; allowed: {kind}")
            return int(out)
        return out
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{source}: {key}={value!r} is not allowed; allowed: {kind}") from None


def _hyperparam_names(algo):
    import inspect

    from agents.factory import algo_class

    names = [p for p in inspect.signature(algo_class(algo).__init__).parameters if p not in _NOT_HYPERPARAMS]
    return sorted(set(names) | set(_AGENT_KEYS))


def _check_hyperparam_key(key, allowed, source, where):
    _check(isinstance(key, str) and key, source, f"{where} key {key!r} is not allowed; allowed: a hyperparameter name")
    top = key.split(".", 1)[0]
    if top in _RESERVED:
        raise ValueError(f"{source}: {where} key {key!r} is not allowed: {_RESERVED[top]}")
    if top not in allowed:
        raise ValueError(f"{source}: {where} key {key!r} is not a hyperparameter of this algorithm; allowed: {allowed} "
                         "(a dotted key such as policy_kwargs.log_std_init sets one entry of a mapping)")
    _check(all(key.split(".")), source, f"{where} key {key!r} has an empty part")


def _set_dotted(hp, key, value):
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


def _search_spec(key, spec, source):
    """The normalized ``{type, ...}`` of one search entry."""
    where = f"search.{key}"
    if isinstance(spec, list):
        spec = {"grid": spec}
    if not isinstance(spec, dict):
        raise ValueError(f"{source}: {where}={spec!r} is not allowed; allowed: a list (a grid) or a mapping "  # noqa: TRY004
                         f"{{type: {'|'.join(SEARCH_TYPES)}, ...}} (a fixed value goes in 'overrides')")
    if "grid" in spec and "type" not in spec:
        _check(set(spec) == {"grid"}, source, f"{where}: a grid is {{grid: [values]}}, got keys {sorted(spec)}")
        spec = {"type": "grid", "values": spec["grid"]}
    kind = spec.get("type")
    if kind not in SEARCH_TYPES:
        raise ValueError(f"{source}: {where}: type={kind!r} is not allowed; allowed: {list(SEARCH_TYPES)} (or a list: a grid)")
    keys = SEARCH_TYPES[kind]
    bad = sorted(set(spec) - {"type", *keys})
    missing = [k for k in keys if k not in spec]
    _check(not bad, source, f"{where}: unknown key(s) {bad} for type {kind}; allowed: {list(keys)}")
    _check(not missing, source, f"{where}: type {kind} needs {list(keys)}, missing {missing}")
    if kind in ("grid", "choice"):
        vals = spec["values"]
        _check(isinstance(vals, list) and vals, source, f"{where}: values={vals!r} is not allowed; allowed: a non-empty list")
        return {"type": kind, "values": copy.deepcopy(vals)}
    integer = kind == "randint"
    low = _number(spec["low"], source, f"{where}.low", integer)
    high = _number(spec["high"], source, f"{where}.high", integer)
    _check(low < high, source, f"{where}: low={low!r} must be below high={high!r}")
    if kind == "loguniform":
        _check(low > 0, source, f"{where}: low={low!r} is not allowed for loguniform; allowed: > 0")
    return {"type": kind, "low": low, "high": high}


def load_sweep(sweep, source=None):
    """The validated, normalized description of a sweep (a new JSON-serializable dict).

    ``sweep``: a YAML file path or a mapping (relative paths in a mapping are relative to the
    current directory).  Raises ``ValueError`` naming the bad key or value and what is allowed
    (``FileNotFoundError`` for a missing file).  The result holds ``algo``, ``env_id``, the
    resolved base ``hyperparams`` (file, ``env_kwargs``, ``overrides``, ``eval`` and the budget
    applied), ``hyperparams_file``, ``search`` (``{key: {type, ...}}``), ``seeds``,
    ``num_samples``, ``timesteps``, ``metric``, ``mode``, ``plots``, ``max_concurrent_trials`` and
    ``n_trials`` (seeds x grid points x ``num_samples``)."""
    import yaml

    from agents.hyperparams import ALGOS, load_hyperparams, validate_hyperparams
    from scole_gym.evaluation import resolve_env_id

    if isinstance(sweep, (str, os.PathLike)):
        path = os.fspath(sweep)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"sweep description not found: {path}")
        source = source or path
        try:
            with open(path) as f:
                doc = yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise ValueError(f"{source}: not valid YAML: {exc}") from None
        base_dir = os.path.dirname(os.path.abspath(path))
    else:
        doc, base_dir, source = sweep, os.getcwd(), source or "sweep"
    _check(isinstance(doc, dict), source, f"expected a mapping of {list(SWEEP_KEYS)}, got {doc!r}")
    bad = sorted(set(doc) - set(SWEEP_KEYS))
    _check(not bad, source, f"unknown key(s) {bad}; allowed: {list(SWEEP_KEYS)}")
    missing = [k for k, (req, _) in SWEEP_KEYS.items() if req and k not in doc]
    _check(not missing, source, f"missing required key(s) {missing} ({'; '.join(f'{k}: {SWEEP_KEYS[k][1]}' for k in missing)})")

    algo = doc["algo"]
    _check(algo in ALGOS, source, f"algo={algo!r} is not allowed; allowed: {list(ALGOS)}")
    try:
        env_id = resolve_env_id(doc["env"])
    except ValueError as exc:
        raise ValueError(f"{source}: env: {exc}") from None
    metric = doc["metric"]
    _check(metric in SWEEP_METRICS, source, f"metric={metric!r} is not allowed; allowed (the evaluator's metrics): {list(SWEEP_METRICS)}")
    mode = doc.get("mode") or DEFAULT_MODES.get(metric, "min")
    _check(mode in ("min", "max"), source, f"mode={mode!r} is not allowed; allowed: ['min', 'max']")

    seeds = doc["seeds"]
    _check(isinstance(seeds, list) and seeds, source, f"seeds={seeds!r} is not allowed; allowed: a non-empty list of integers")
    seeds = [_number(s, source, "seeds[]", integer=True) for s in seeds]
    _check(len(set(seeds)) == len(seeds), source, f"seeds={seeds!r} repeats a seed")
    timesteps = _number(doc["timesteps"], source, "timesteps", integer=True)
    _check(timesteps >= 1, source, f"timesteps={timesteps} is not allowed; allowed: >= 1")
    num_samples = _number(doc.get("num_samples", 1), source, "num_samples", integer=True)
    _check(num_samples >= 1, source, f"num_samples={num_samples} is not allowed; allowed: >= 1")
    mct = doc.get("max_concurrent_trials")
    if mct is not None:
        mct = _number(mct, source, "max_concurrent_trials", integer=True)
        _check(mct >= 1, source, f"max_concurrent_trials={mct} is not allowed; allowed: >= 1")
    plots = doc.get("plots", True)
    _check(isinstance(plots, bool), source, f"plots={plots!r} is not allowed; allowed: true or false")

    hp_file = doc.get("hyperparams_file")
    if hp_file is not None:
        _check(isinstance(hp_file, str), source, f"hyperparams_file={hp_file!r} is not allowed; allowed: a path")
        hp_file = os.path.normpath(os.path.join(base_dir, os.path.expanduser(hp_file)))
    try:
        hp = load_hyperparams(env_id, algo, hp_file)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"{source}: hyperparams_file: {exc}") from None
    from agents.hyperparams import hyperparams_path

    hp_file = hp_file or hyperparams_path(env_id, algo)

    allowed = _hyperparam_names(algo)
    for key, kind in (("env_kwargs", dict), ("overrides", dict), ("eval", dict), ("search", dict)):
        val = doc.get(key)
        _check(val is None or isinstance(val, kind), source, f"{key}={val!r} is not allowed; allowed: a mapping")
    env_kwargs = doc.get("env_kwargs") or {}
    hp["env_kwargs"] = {**hp["env_kwargs"], **env_kwargs}
    for key, value in (doc.get("overrides") or {}).items():
        _check_hyperparam_key(key, allowed, source, "overrides")
        try:
            _set_dotted(hp, key, value)
        except ValueError as exc:
            raise ValueError(f"{source}: overrides.{exc}") from None
    ev = doc.get("eval") or {}
    bad = sorted(set(ev) - {"every", "episodes", "seed"})
    _check(not bad, source, f"eval: unknown key(s) {bad}; allowed: ['every', 'episodes', 'seed']")
    hp["eval"] = {**hp["eval"], **{k: _number(v, source, f"eval.{k}", integer=True) for k, v in ev.items()}}
    if "every" in ev and "checkpoint_every" not in (doc.get("overrides") or {}):
        hp["checkpoint_every"] = hp["eval"]["every"]
    hp["n_timesteps"] = timesteps
    try:
        hp = validate_hyperparams(hp, algo, source=f"{source} (hyperparameters)")
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: {exc}" if isinstance(exc, TypeError) else str(exc)) from None

    search = {}
    for key, spec in (doc.get("search") or {}).items():
        _check_hyperparam_key(key, allowed, source, "search")
        search[key] = _search_spec(key, spec, source)
        for value in search[key].get("values", ()):  # what can be checked before a trial runs
            where = f"{source}: search.{key}={value!r}"
            try:
                validate_hyperparams(_set_dotted(copy.deepcopy(hp), key, value), algo, source=where)
            except (TypeError, ValueError) as exc:
                msg = str(exc)
                raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    n_grid = 1
    for spec in search.values():
        if spec["type"] == "grid":
            n_grid *= len(spec["values"])
    out = {
        "format": 1, "algo": algo, "env_id": env_id, "hyperparams_file": hp_file, "hyperparams": hp, "search": search,
        "seeds": seeds, "num_samples": num_samples, "timesteps": timesteps, "metric": metric, "mode": mode,
        "plots": plots, "max_concurrent_trials": mct, "n_trials": len(seeds) * n_grid * num_samples,
    }
    try:
        return json.loads(json.dumps(out))
    except TypeError as exc:
        raise ValueError(f"{source}: values must be plain YAML scalars, lists and mappings: {exc}") from None


# ---------------------------------------------------------------------------------------------
# Ray
# ---------------------------------------------------------------------------------------------
def _import_ray():
    try:
        import ray
        from ray import tune
    except ImportError:
        raise SystemExit(f"sweep.py: error: {RAY_MISSING}") from None
    return ray, tune


def _domain(tune, spec):
    kind = spec["type"]
    if kind == "grid":
        return tune.grid_search(spec["values"])
    if kind == "choice":
        return tune.choice(spec["values"])
    if kind == "uniform":
        return tune.uniform(spec["low"], spec["high"])
    if kind == "loguniform":
        return tune.loguniform(spec["low"], spec["high"])
    return tune.randint(spec["low"], spec["high"])


def param_space(spec, runs_dir=None, checkpoint=False, name="sweep"):
    """The Ray Tune ``param_space`` of a validated description: ``seed`` (a grid over ``seeds``),
    ``params`` (the search space, keyed by the dotted hyperparameter names) and ``job`` (what
    every trial needs: algorithm, env, base hyperparameters, budget; constants)."""
    _, tune = _import_ray()
    job = {
        "algo": spec["algo"], "env_id": spec["env_id"], "hyperparams": spec["hyperparams"], "timesteps": spec["timesteps"],
        "plots": spec["plots"], "runs_dir": runs_dir, "checkpoint": bool(checkpoint), "repo": REPO, "name": name,
    }
    return {
        "seed": tune.grid_search(list(spec["seeds"])),
        "params": {k: _domain(tune, s) for k, s in spec["search"].items()},
        "job": job,
    }


def init_ray(address=None, num_cpus=None, verbose=1):
    """Start a local Ray instance (``address=None``; ``num_cpus`` default: every core) or attach
    to a running cluster (``address``: ``HOST:PORT`` or ``auto``), set up so that trials find
    this repository's modules: locally through ``PYTHONPATH``, on a cluster by shipping the
    repository as the job's ``working_dir``.  Returns the ``ray`` module."""
    ray, _ = _import_ray()
    env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    if address is None:
        path = os.environ.get("PYTHONPATH")
        env_vars["PYTHONPATH"] = REPO + (os.pathsep + path if path else "")
        runtime_env = {"env_vars": env_vars}
        kwargs = {"address": "local", "num_cpus": num_cpus, "include_dashboard": False}
    else:
        runtime_env = {
            "env_vars": env_vars, "working_dir": REPO,
            "excludes": [".git", "runs", "*.egg-info", ".venv*", "__pycache__", ".pytest_cache", ".ruff_cache", "*.pyc"],
        }
        kwargs = {"address": address}
    ray.init(**kwargs, runtime_env=runtime_env, log_to_driver=verbose >= 2, logging_level=logging.WARNING,
             configure_logging=True)
    return ray


def _trial_dirname(trial):
    """Ray's directory of a trial: ``trial_<id>`` (the run directory is ``runs/<id>``)."""
    return f"trial_{trial.trial_id}"


def _write_json(path, doc):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=2, default=str)
        f.write("\n")
    os.replace(tmp, path)


def _read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def sweep_trial(config):
    """The Ray Tune function trainable of one trial: ``train.run`` with the trial's seed and
    hyperparameters in its own run directory (``--resume`` when it already holds a train.py
    checkpoint: an interrupted trial continues), then ``tune.report`` of the evaluator's summary
    metrics of the trained agent.  Every attempt is recorded in ``sweep_trial.json``."""
    job, seed, params = config["job"], int(config["seed"]), dict(config.get("params") or {})
    if job["repo"] not in sys.path:
        sys.path.insert(0, job["repo"])
    import torch

    torch.set_num_threads(1)
    import yaml
    from ray import tune

    import train
    from agents.rundir import RunDirectory

    ctx = tune.get_context()
    trial_id = ctx.get_trial_id()
    if job["runs_dir"]:
        out = os.path.join(job["runs_dir"], trial_id)
    else:  # remote storage: a directory of this node (the same one if the trial is resumed here), sent as a checkpoint
        import tempfile

        out = os.path.join(tempfile.gettempdir(), "scole-gym-sweeps", job["name"], trial_id)
    os.makedirs(out, exist_ok=True)
    record_path = os.path.join(out, TRIAL_FILE)
    record = _read_json(record_path) or {"trial_id": trial_id, "seed": seed, "params": params, "attempts": []}
    attempt = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "host": os.uname().nodename, "status": "running"}
    record["attempts"].append(attempt)
    _write_json(record_path, record)
    t0 = time.perf_counter()
    before = sum(float(a.get("wall_s") or 0.0) for a in record["attempts"][:-1])  # earlier attempts at this trial
    try:
        hp = copy.deepcopy(job["hyperparams"])
        for key, value in params.items():
            _set_dotted(hp, key, value)
        hp_path = os.path.join(out, TRIAL_HYPERPARAMS)
        with open(hp_path, "w") as f:
            yaml.safe_dump({job["env_id"]: hp}, f, sort_keys=False)
        resume = RunDirectory(out).has_run()
        attempt["resumed_train_run"] = bool(resume)
        argv = ["--algo", job["algo"], "--env", job["env_id"], "--hyperparams", hp_path, "--out", out, "--seed", str(seed),
                "--timesteps", str(job["timesteps"]), "--no-progress", "--no-baselines", "--verbose", "0"]
        argv += ["--resume"] if resume else []
        argv += [] if job["plots"] else ["--no-plots"]
        try:
            res = train.run(argv)
        except SystemExit as exc:  # train.py's user errors: a plain exception for Ray
            raise RuntimeError(str(exc)) from None
        summary = res["rows"][0][1].summary
        metrics = {k: float(summary[k]) for k in SWEEP_METRICS}
        steps_per_s = res["steps_per_s"]
        metrics.update({
            "timesteps": int(res["num_timesteps"]),
            "steps_per_s": float(steps_per_s) if steps_per_s and math.isfinite(steps_per_s) else 0.0,
            "wall_s": before + time.perf_counter() - t0, "run_dir": out, "attempt": len(record["attempts"]),
        })
    except BaseException as exc:
        attempt.update({"status": "error", "error": f"{type(exc).__name__}: {exc}", "wall_s": round(time.perf_counter() - t0, 3)})
        _write_json(record_path, record)
        raise
    attempt.update({"status": "ok", "wall_s": round(metrics["wall_s"] - before, 3), "metrics": {k: metrics[k] for k in SWEEP_METRICS}})
    _write_json(record_path, record)
    checkpoint = tune.Checkpoint.from_directory(out) if job["checkpoint"] else None
    tune.report(metrics, checkpoint=checkpoint)


def _progress_callback(spec, verbose):
    """A Ray Tune callback printing one line per trial started, finished or failed (and the best
    so far).  Built here, not at import, so that importing sweep.py does not import Ray."""
    from ray import tune

    metric, mode, n_total = spec["metric"], spec["mode"], spec["n_trials"]

    class SweepProgress(tune.Callback):
        def __init__(self):
            self.verbose = verbose

        @staticmethod
        def _label(trial):
            cfg = trial.config
            parts = [f"seed {cfg.get('seed')}"] + [f"{k}={_fmt(v)}" for k, v in (cfg.get("params") or {}).items()]
            return f"trial {trial.trial_id} ({', '.join(parts)})"

        @staticmethod
        def _done(trials, trial):
            return sum(t is trial or t.status in ("TERMINATED", "ERROR") for t in trials)

        def _best(self, trials, trial):
            rows = [{"trial": t.trial_id, "status": "ok", **(t.last_result or {})} for t in trials
                    if (t is trial or t.status == "TERMINATED") and metric in (t.last_result or {})]
            ranked = rank_rows(rows, metric, mode)
            return ranked[0] if ranked else None

        def _print(self, msg):
            if self.verbose:
                print(f"[sweep] {msg}", flush=True)

        def on_trial_start(self, iteration, trials, trial, **info):
            self._print(f"started {self._label(trial)}")

        def on_trial_complete(self, iteration, trials, trial, **info):
            r = trial.last_result or {}
            best = self._best(trials, trial)
            tail = f"; best so far {metric} {_fmt(best[metric])} (trial {best['trial']})" if best else ""
            total = n_total or len(trials)
            ret = "" if metric == "return" else f", return {_fmt(r.get('return'))}"
            self._print(f"{self._done(trials, trial)}/{total} done: {self._label(trial)}: {metric} {_fmt(r.get(metric))}{ret} "
                        f"in {_fmt(r.get('wall_s'))} s{tail}")

        def on_trial_error(self, iteration, trials, trial, **info):
            total = n_total or len(trials)
            self._print(f"{self._done(trials, trial)}/{total} done: {self._label(trial)} FAILED: {_trial_error(trial)}")

    return SweepProgress()


class _DropTrialErrorLogs(logging.Filter):
    """Ray Tune logs every failed trial's traceback; the sweep reports them itself."""

    def filter(self, record):
        msg = str(record.msg)
        return not msg.startswith(("Trial task failed", "Trials did not complete"))


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------
def _error_message(err):
    """``Type: message`` of the exception a trial raised (Ray wraps it)."""
    if err is None:
        return ""
    seen = 0
    while getattr(err, "cause", None) is not None and seen < 5:
        err = err.cause
        seen += 1
    text = str(err).strip()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) > 1 and "Traceback" in text:  # a formatted traceback: its last line is the error
        return lines[-1].strip()
    return f"{type(err).__name__}: {lines[0] if lines else text}"


def _trial_error(trial):
    """The error of a failed Ray trial, from the files Ray has just written for it."""
    try:
        import ray.cloudpickle as pickle

        path = trial.pickled_error_file
        if path and os.path.exists(path):
            with open(path, "rb") as f:
                return _error_message(pickle.load(f))
        path = trial.error_file
        if path and os.path.exists(path):
            with open(path) as f:
                lines = [ln.strip() for ln in f if ln.strip()]
            return lines[-1] if lines else ""
    except Exception as exc:  # noqa: BLE001 (a progress line is not worth failing the sweep)
        return f"see Ray's error.txt of the trial ({exc!r})"
    return "see Ray's error.txt of the trial"


def _fmt(v):
    return format_number(v, missing="")


def rank_rows(rows, metric, mode):
    """The rows with ``status == "ok"`` and a value of ``metric``, best first: by ``metric`` in
    ``mode`` (``inf`` after every finite value for ``min``; NaN last), ties to the higher
    ``return``, then to the earlier row."""
    def key(item):
        i, row = item
        v = float(row[metric])
        ret = row.get("return")
        ret = float(ret) if ret not in (None, "") and not math.isnan(float(ret)) else -math.inf
        return (math.isnan(v), v if mode == "min" else -v, -ret, i)

    ok = [(i, r) for i, r in enumerate(rows) if r.get("status") == "ok" and r.get(metric) not in (None, "")]
    return [r for _, r in sorted(ok, key=key)]


def _row(result, spec, runs_dir):
    cfg = result.config or {}
    m = dict(result.metrics or {})
    path = str(result.path or "")
    base = os.path.basename(path.rstrip("/"))
    trial_id = m.get("trial_id") or base.removeprefix("trial_")
    row = {"trial": trial_id, "seed": cfg.get("seed")}
    params = cfg.get("params") or {}
    for key in spec["search"]:
        row[key] = params.get(key)
    run_dir = m.get("run_dir") or (os.path.join(runs_dir, trial_id) if runs_dir else None)
    record = (_read_json(os.path.join(run_dir, TRIAL_FILE)) if run_dir else None) or {}
    last = (record.get("attempts") or [{}])[-1]
    if result.error is not None:
        row.update({"status": "error", "error": _error_message(result.error), "wall_s": last.get("wall_s")})
    elif m.get("done") and spec["metric"] in m:
        row.update({"status": "ok", "error": ""})
        row.update({k: m.get(k) for k in SWEEP_METRICS})
        row.update({"timesteps": m.get("timesteps"), "wall_s": m.get("wall_s")})
    else:
        row.update({"status": "unfinished", "error": ""})
    row["attempts"] = len(record.get("attempts") or []) or None
    row["run_dir"] = run_dir or ""
    return row


def _columns(spec):
    return (["trial", "status", "rank", "seed"] + list(spec["search"]) + list(SWEEP_METRICS)
            + ["timesteps", "wall_s", "attempts", "error"])


def _write_tables(rows, spec, out, title):
    cols = _columns(spec)
    write_csv(os.path.join(out, "results.csv"), cols, [["" if r.get(c) is None else r.get(c) for c in cols] for r in rows])
    cells = []
    for r in rows:
        row = []
        for c in cols:
            v = r.get(c)
            if c == "error" and v:
                v = str(v).replace("|", "/")[:160]
            row.append(_fmt(v) if c not in ("trial", "status", "error") else str(v or ""))
        cells.append(row)
    table = markdown_table(cols, cells, title) + "\n"
    with open(os.path.join(out, "results.md"), "w") as f:
        f.write(table)
    return table


def _copy_best(best, result, spec, out):
    dest = os.path.join(out, "best")
    shutil.rmtree(dest, ignore_errors=True)
    src = best.get("run_dir")
    if src and os.path.isdir(src):
        shutil.copytree(src, dest)
    elif result is not None and result.checkpoint is not None:
        result.checkpoint.to_directory(dest)
    else:
        print(f"sweep.py: warning: the best trial's run directory {src} is not on this machine; with a cluster of "
              "several machines --storage must be shared by all of them (README, 'Scaling out with Ray')", file=sys.stderr)
        return None
    settings = {k: best.get(k) for k in spec["search"]}
    hp_file = os.path.join(dest, TRIAL_HYPERPARAMS)
    cmd = (f"python train.py --algo {spec['algo']} --env {spec['env_id']} --hyperparams {hp_file} --seed {best['seed']} "
           f"--timesteps {spec['timesteps']} --out runs/{best['trial']}")
    _write_json(os.path.join(dest, "best.json"), {
        "trial": best["trial"], "metric": spec["metric"], "mode": spec["mode"], "value": best[spec["metric"]],
        "seed": best["seed"], "settings": settings, "metrics": {k: best.get(k) for k in SWEEP_METRICS},
        "timesteps": best.get("timesteps"), "run_dir": src, "hyperparams": "hyperparams.yml", "train_command": cmd,
    })
    return dest


# ---------------------------------------------------------------------------------------------
# the sweep
# ---------------------------------------------------------------------------------------------
def _is_uri(path):
    return "://" in str(path)


def _delete_experiment(path):
    if _is_uri(path):
        import pyarrow.fs

        fs, p = pyarrow.fs.FileSystem.from_uri(path)
        if fs.get_file_info(p).type != pyarrow.fs.FileType.NotFound:
            fs.delete_dir(p)
    else:
        shutil.rmtree(path, ignore_errors=True)


def _fail(msg):
    raise SystemExit(f"sweep.py: error: {msg}")


def run(sweep, out=None, resume=False, overwrite=False, retry_errored=False, address=None, num_cpus=None,
        storage=None, verbose=1):
    """Everything ``python sweep.py`` does (see the module docstring); returns a dict: ``rows``
    (one per trial, in trial order), ``best`` (the best row, or None), ``out``, ``table`` (the
    markdown), ``complete`` (no trial left unfinished) and ``experiment`` (Ray's path).  Uses the
    Ray instance already initialized in this process if there is one (see :func:`init_ray`)."""
    try:
        spec = load_sweep(sweep)
    except (ValueError, FileNotFoundError) as exc:
        _fail(str(exc))
    stem = os.path.splitext(os.path.basename(sweep))[0] if isinstance(sweep, (str, os.PathLike)) else "sweep"
    out = os.path.abspath(out or os.path.join("runs", "sweeps", stem))
    name = os.path.basename(out.rstrip("/"))
    if resume and overwrite:
        _fail("--resume and --overwrite exclude each other")
    if storage is not None and not _is_uri(storage):
        storage = os.path.abspath(os.path.expanduser(storage))
    state_path = os.path.join(out, STATE_FILE)
    state = _read_json(state_path)
    if state is not None and state.get("experiment"):
        if overwrite:
            _delete_experiment(state["experiment"])
            shutil.rmtree(out, ignore_errors=True)
            state = None
        elif not resume:
            _fail(f"{out} already holds a sweep; pass --resume to continue it, --overwrite to start over, or another --out")
    elif os.path.isdir(out) and os.listdir(out):
        _fail(f"{out} exists and does not hold a sweep ({STATE_FILE} missing): pass another --out")
    elif resume:
        _fail(f"nothing to resume: {out} holds no sweep")

    storage_path = storage if storage is not None else os.path.dirname(out)
    experiment = f"{storage_path.rstrip('/')}/{name}" if _is_uri(storage_path) else os.path.join(storage_path, name)
    if state is not None:
        if storage is not None and state["experiment"] != experiment:
            _fail(f"--storage {storage}: the sweep in {out} is stored in {state['experiment']}")
        experiment = state["experiment"]
        storage_path = state["storage_path"]
        if state["spec"] != spec:
            changed = sorted(k for k in set(spec) | set(state["spec"]) if spec.get(k) != state["spec"].get(k))
            _fail(f"the sweep description changed since the sweep in {out} started ({', '.join(changed)}); "
                  "a resume runs the same sweep: restore the file, or start over with --overwrite or another --out")
    remote = _is_uri(storage_path)
    runs_dir = None if remote else os.path.join(experiment, "runs")

    ray, tune = _import_ray()
    from ray.tune.logger import CSVLoggerCallback, JsonLoggerCallback

    os.makedirs(out, exist_ok=True)
    started_ray = not ray.is_initialized()
    if started_ray:
        try:
            init_ray(address, num_cpus, verbose)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            _fail(f"cannot start or reach {where}: {exc}")
    trainable = tune.with_resources(sweep_trial_fn(), {"cpu": 1})
    restore = state is not None and tune.Tuner.can_restore(experiment)
    if state is None or not restore:
        _write_json(state_path, {"format": 1, "spec": spec, "experiment": experiment, "storage_path": storage_path,
                                 "created": time.strftime("%Y-%m-%dT%H:%M:%S")})
    filt = _DropTrialErrorLogs()
    loggers = [logging.getLogger(n) for n in ("ray.tune.execution.tune_controller", "ray.tune.tune")]
    old_env = os.environ.get("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS")
    os.environ["TUNE_DISABLE_AUTO_CALLBACK_LOGGERS"] = "1"  # no TensorBoard logger: it warns on inf metrics
    if verbose < 2:
        for lg in loggers:
            lg.addFilter(filt)
    try:
        if restore:
            if verbose:
                print(f"[sweep] resuming {experiment}", flush=True)
            tuner = tune.Tuner.restore(experiment, trainable, resume_unfinished=True, restart_errored=bool(retry_errored))
        else:
            tuner = tune.Tuner(
                trainable,
                param_space=param_space(spec, runs_dir, checkpoint=remote, name=name),
                tune_config=tune.TuneConfig(num_samples=spec["num_samples"], max_concurrent_trials=spec["max_concurrent_trials"],
                                            trial_dirname_creator=_trial_dirname),
                run_config=tune.RunConfig(
                    name=name, storage_path=storage_path, verbose=1 if verbose >= 2 else 0,
                    failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
                    callbacks=[_progress_callback(spec, verbose), CSVLoggerCallback(), JsonLoggerCallback()],
                ),
            )
        results = tuner.fit()
    finally:
        for lg in loggers:
            lg.removeFilter(filt)
        if old_env is None:
            os.environ.pop("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", None)
        else:
            os.environ["TUNE_DISABLE_AUTO_CALLBACK_LOGGERS"] = old_env
        if started_ray:
            ray.shutdown()

    pairs = sorted(((_row(r, spec, runs_dir), r) for r in results), key=lambda p: str(p[0]["trial"]))
    rows = [p[0] for p in pairs]
    ranked = rank_rows(rows, spec["metric"], spec["mode"])
    for i, r in enumerate(ranked):
        r["rank"] = i + 1
    best = ranked[0] if ranked else None
    n_ok = sum(r["status"] == "ok" for r in rows)
    n_err = sum(r["status"] == "error" for r in rows)
    n_unf = sum(r["status"] == "unfinished" for r in rows)
    title = (f"Sweep {name}: {spec['algo'].upper()} on {spec['env_id']} {spec['hyperparams']['env_kwargs']}, {spec['timesteps']} "
             f"steps per trial, evaluated on {spec['hyperparams']['eval']['episodes']} episode(s) from seed "
             f"{spec['hyperparams']['eval']['seed']}; {len(rows)} trials: {n_ok} ok, {n_err} failed"
             + (f", {n_unf} unfinished" if n_unf else "") + f"; ranked by {spec['metric']} ({spec['mode']})"
             + (f", best: trial {best['trial']}" if best else ""))
    table = _write_tables(rows, spec, out, title)
    if best is not None:
        _copy_best(best, next(res for row, res in pairs if row is best), spec, out)
    else:
        shutil.rmtree(os.path.join(out, "best"), ignore_errors=True)
    if verbose:
        print(table)
        if best is not None:
            print(f"best: trial {best['trial']} ({spec['metric']} {_fmt(best[spec['metric']])}); model and settings in "
                  f"{os.path.join(out, 'best')}")
        if n_unf:
            print(f"{n_unf} trial(s) unfinished; continue with: python sweep.py {sweep if isinstance(sweep, str) else 'FILE'} "
                  f"--resume --out {out}", file=sys.stderr)
    return {"rows": rows, "best": best, "out": out, "table": table, "complete": n_unf == 0, "experiment": experiment,
            "spec": spec}


def sweep_trial_fn():
    """The trainable, taken from the importable ``sweep`` module (so that Ray's workers import it by
    name rather than receive a copy of ``__main__``'s)."""
    import importlib

    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    return importlib.import_module("sweep").sweep_trial


def build_parser():
    ap = argparse.ArgumentParser(prog="python sweep.py", description=__doc__.splitlines()[0],
                                 epilog="The description's schema, outputs and resume: docs/training.md.")
    ap.add_argument("sweep", metavar="FILE.yaml", help="the sweep description (e.g. sweeps/orbit_ppo_seeds.yaml)")
    ap.add_argument("--out", default=None, help="sweep directory (default runs/sweeps/<file name>)")
    ap.add_argument("--resume", action="store_true", help="continue the sweep in --out: finished trials are not run again")
    ap.add_argument("--overwrite", action="store_true", help="delete the sweep in --out and start over")
    ap.add_argument("--retry-errored", action="store_true", help="with --resume: run the failed trials again, from scratch")
    ap.add_argument("--address", default=None, help="attach to a running Ray cluster (HOST:PORT, or auto) instead of a local instance")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: every core)")
    ap.add_argument("--storage", default=None,
                    help="Ray storage shared by every node: a path or a URI like s3://bucket/dir (default: the --out directory)")
    ap.add_argument("--verbose", type=int, default=1, choices=(0, 1, 2),
                    help="0: quiet, 1: a line per trial and the table (default), 2: also Ray's tables and the trials' output")
    return ap


def main(argv=None):
    """``python sweep.py``: exit status 0 when every trial ran (failed ones are in the table),
    1 if none succeeded, 130 when the sweep was interrupted (continue it with ``--resume``)."""
    args = build_parser().parse_args(argv)
    if args.retry_errored and not args.resume:
        _fail("--retry-errored needs --resume")
    if args.num_cpus is not None and args.address is not None:
        _fail("--num-cpus is for a local Ray instance; a cluster has its own CPUs (drop --address or --num-cpus)")
    try:
        res = run(args.sweep, out=args.out, resume=args.resume, overwrite=args.overwrite, retry_errored=args.retry_errored,
                  address=args.address, num_cpus=args.num_cpus, storage=args.storage, verbose=args.verbose)
    except KeyboardInterrupt:
        return 130
    if not res["complete"]:
        return 130
    return 0 if res["best"] is not None else 1


if __name__ == "__main__":
    sys.exit(main())
