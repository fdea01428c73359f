"""The Ray Tune side of a sweep: the trainable (:func:`trial`: one
:func:`agents.training.train_run` per trial), the search space, Ray's start, the ``Tuner`` and
:func:`run`, which drives a whole sweep from its description to its results."""

from __future__ import annotations

import logging
import math
import os
import shutil
import sys
import time

from scole_gym.validation import UserError

from .description import SWEEP_METRICS, load_sweep
from .results import (
    BEST_DIR, STATE_FILE, TRIAL_FILE, attempts_wall_s, copy_best, fmt, rank_rows, read_json, remove_best, trial_error, trial_row, write_json, write_tables,
)

__all__ = ["RAY_MISSING", "REPO", "init_ray", "param_space", "run", "trial"]

#: the repository (what a Ray cluster's job ships as its working_dir, and a local instance's PYTHONPATH)
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RAY_MISSING = 'Ray is not installed; pip install -e ".[ray]"'


def import_ray():
    """``(ray, tune)``, or a :class:`~scole_gym.validation.UserError` naming the extra when Ray is missing."""
    try:
        import ray
        from ray import tune
    except ImportError:
        raise UserError(RAY_MISSING) from None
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
    _, tune = import_ray()
    job = {
        "algo": spec["algo"], "env_id": spec["env_id"], "hyperparams": spec["hyperparams"], "timesteps": spec["timesteps"],
        "plots": spec["plots"], "final_episodes": spec["final_episodes"],
        "runs_dir": runs_dir, "checkpoint": bool(checkpoint), "repo": REPO, "name": name,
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
    ray, _ = import_ray()
    env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    if address is None:
        path = os.environ.get("PYTHONPATH")
        env_vars["PYTHONPATH"] = REPO + (os.pathsep + path if path else "")
        runtime_env = {"env_vars": env_vars}
        kwargs = {"address": "local", "num_cpus": num_cpus, "include_dashboard": False}
    else:
        runtime_env = {
            "env_vars": env_vars, "working_dir": REPO,
            # (docs/results: the recorded results and shipped models, 34 MB, which no trial reads)
            "excludes": [".git", "runs", "docs/results", "docs/_build", "*.egg-info", ".venv*", "__pycache__", ".pytest_cache",
                         ".ruff_cache", "*.pyc"],
        }
        kwargs = {"address": address}
    ray.init(**kwargs, runtime_env=runtime_env, log_to_driver=verbose >= 2, logging_level=logging.WARNING,
             configure_logging=True)
    return ray


def _trial_dirname(trial):
    """Ray's directory of a trial: ``trial_<id>`` (the run directory is ``runs/<id>``)."""
    return f"trial_{trial.trial_id}"


# ---------------------------------------------------------------------------------------------
# the trainable
# ---------------------------------------------------------------------------------------------
def _trial_dir(job, trial_id):
    if job["runs_dir"]:
        return os.path.join(job["runs_dir"], trial_id)
    import tempfile  # remote storage: a directory of this node (the same one if the trial is resumed here), sent as a checkpoint

    return os.path.join(tempfile.gettempdir(), "scole-gym-sweeps", job["name"], trial_id)


def _train(job, seed, params, out, attempt, callbacks):
    """One :func:`agents.training.train_run` of the trial's seed and hyperparameters in ``out``
    (resumed when it already holds a run: an interrupted trial continues); its result dict."""
    from agents.config import RunConfig
    from agents.rundir import RunDirectory
    from agents.training import TrainOptions, UserError, train_run

    resume = RunDirectory(out).has_run()
    attempt["resumed_train_run"] = bool(resume)  # (set first: a failing attempt records it too)
    try:  # the trial's configuration: the base set with its search values
        config = RunConfig.from_hyperparams(job["hyperparams"], job["algo"]).with_overrides(settings=params)
    except ValueError as exc:  # a mistake in the trial's settings: a plain exception for Ray
        raise RuntimeError(f"train.py: error: --hyperparams: {exc}") from None
    # a trial is ranked on its training dynamics' rows: its final table scores those alone
    trained_on = config.env_kwargs.get("dynamics", "perturbation")
    opts = TrainOptions(algo=job["algo"], env=job["env_id"], hyperparams=config, out=out, seed=seed, timesteps=job["timesteps"],
                        resume=resume, progress=False, baselines=False, plots=bool(job["plots"]), verbose=0,
                        final_episodes=job.get("final_episodes"),
                        final_dynamics=(trained_on,))
    try:
        return train_run(opts, callbacks=list(callbacks))
    except UserError as exc:  # a mistake in the trial's settings: a plain exception for Ray
        raise RuntimeError(f"train.py: error: {exc}") from None


def _metrics(res, before, t0, out, attempt_no):
    summary = res["rows"][0][1].summary
    metrics = {k: float(summary[k]) for k in SWEEP_METRICS}
    sps = res["steps_per_s"]
    metrics.update({
        "timesteps": int(res["num_timesteps"]), "steps_per_s": float(sps) if sps and math.isfinite(sps) else 0.0,
        "wall_s": before + time.perf_counter() - t0, "run_dir": out, "attempt": attempt_no,
    })
    return metrics


def trial(config, train_callbacks=()):
    """The Ray Tune function trainable of one trial: :func:`agents.training.train_run` with the
    trial's seed and hyperparameters in its own run directory (resumed when it already holds a
    checkpoint; ``train_callbacks``: SB3 callbacks added to its training), then ``tune.report``
    of the evaluator's summary metrics of the trained agent.  Every attempt is recorded in
    ``sweep_trial.json``."""
    job, seed, params = config["job"], int(config["seed"]), dict(config.get("params") or {})
    if job["repo"] not in sys.path:
        sys.path.insert(0, job["repo"])
    from ray import tune

    trial_id = tune.get_context().get_trial_id()
    out = _trial_dir(job, trial_id)
    os.makedirs(out, exist_ok=True)
    record_path = os.path.join(out, TRIAL_FILE)
    record = read_json(record_path) or {"trial_id": trial_id, "seed": seed, "params": params, "attempts": []}
    attempt = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "host": os.uname().nodename, "status": "running"}
    record["attempts"].append(attempt)
    write_json(record_path, record)
    t0 = time.perf_counter()
    before = attempts_wall_s(record["attempts"][:-1])  # earlier attempts at this trial
    try:
        res = _train(job, seed, params, out, attempt, train_callbacks)
        metrics = _metrics(res, before, t0, out, len(record["attempts"]))
    except BaseException as exc:
        attempt.update({"status": "error", "error": f"{type(exc).__name__}: {exc}", "wall_s": round(time.perf_counter() - t0, 3)})
        write_json(record_path, record)
        raise
    attempt.update({"status": "ok", "wall_s": round(metrics["wall_s"] - before, 3), "metrics": {k: metrics[k] for k in SWEEP_METRICS},
                    "timesteps": metrics["timesteps"]})
    write_json(record_path, record)
    checkpoint = tune.Checkpoint.from_directory(out) if job["checkpoint"] else None
    tune.report(metrics, checkpoint=checkpoint)


# ---------------------------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------------------------
def _progress_callback(spec, verbose):
    """A Ray Tune callback printing one line per trial started, finished or failed (and the best
    so far).  Built here, not at import, so that importing the package does not import Ray."""
    from ray import tune

    metric, mode, n_total = spec["metric"], spec["mode"], spec["n_trials"]

    class SweepProgress(tune.Callback):
        @staticmethod
        def _label(trial):
            cfg = trial.config
            parts = [f"seed {cfg.get('seed')}"] + [f"{k}={fmt(v)}" for k, v in (cfg.get("params") or {}).items()]
            return f"trial {trial.trial_id} ({', '.join(parts)})"

        @staticmethod
        def _done(trials, trial):
            return sum(t is trial or t.status in ("TERMINATED", "ERROR") for t in trials)

        @staticmethod
        def _best(trials, trial):
            rows = [{"trial": t.trial_id, "status": "ok", **(t.last_result or {})} for t in trials
                    if (t is trial or t.status == "TERMINATED") and metric in (t.last_result or {})]
            ranked = rank_rows(rows, metric, mode)
            return ranked[0] if ranked else None

        @staticmethod
        def _print(msg):
            if verbose:
                print(f"[sweep] {msg}", flush=True)

        def on_trial_start(self, iteration, trials, trial, **info):
            self._print(f"started {self._label(trial)}")

        def on_trial_complete(self, iteration, trials, trial, **info):
            r = trial.last_result or {}
            best = self._best(trials, trial)
            tail = f"; best so far {metric} {fmt(best[metric])} (trial {best['trial']})" if best else ""
            ret = "" if metric == "return" else f", return {fmt(r.get('return'))}"
            self._print(f"{self._done(trials, trial)}/{n_total or len(trials)} done: {self._label(trial)}: {metric} "
                        f"{fmt(r.get(metric))}{ret} in {fmt(r.get('wall_s'))} s{tail}")

        def on_trial_error(self, iteration, trials, trial, **info):
            self._print(f"{self._done(trials, trial)}/{n_total or len(trials)} done: {self._label(trial)} FAILED: {trial_error(trial)}")

    return SweepProgress()


class _DropTrialErrorLogs(logging.Filter):
    """Ray Tune logs every failed trial's traceback; the sweep reports them itself."""

    def filter(self, record):
        msg = str(record.msg)
        return not msg.startswith(("Trial task failed", "Trials did not complete"))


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


def _sweep_state(out, resume, overwrite):
    """The sweep already in ``out`` (its ``sweep.json``; None for a new sweep), after the checks
    of ``--resume`` / ``--overwrite``; ``--overwrite`` deletes it and its experiment."""
    if resume and overwrite:
        raise UserError("--resume and --overwrite exclude each other")
    state = read_json(os.path.join(out, STATE_FILE))
    if state is not None and state.get("experiment"):
        if overwrite:
            _delete_experiment(state["experiment"])
            shutil.rmtree(out, ignore_errors=True)
            return None
        if not resume:
            raise UserError(f"{out} already holds a sweep; pass --resume to continue it, --overwrite to start over, or another --out")
        return state
    if os.path.isdir(out) and os.listdir(out):
        raise UserError(f"{out} exists and does not hold a sweep ({STATE_FILE} missing): pass another --out")
    if resume:
        raise UserError(f"nothing to resume: {out} holds no sweep")
    return None


def _experiment(out, name, storage, state, spec):
    """``(experiment, storage_path)``: where Ray keeps the sweep (a resumed sweep's own)."""
    if storage is not None and not _is_uri(storage):
        storage = os.path.abspath(os.path.expanduser(storage))
    storage_path = storage if storage is not None else os.path.dirname(out)
    experiment = f"{storage_path.rstrip('/')}/{name}" if _is_uri(storage_path) else os.path.join(storage_path, name)
    if state is None:
        return experiment, storage_path
    if storage is not None and state["experiment"] != experiment:
        raise UserError(f"--storage {storage}: the sweep in {out} is stored in {state['experiment']}")
    # (a sweep started before its description had final_episodes ran train.py's rule, None)
    state["spec"].setdefault("final_episodes", None)
    if state["spec"] != spec:
        changed = sorted(k for k in set(spec) | set(state["spec"]) if spec.get(k) != state["spec"].get(k))
        raise UserError(f"the sweep description changed since the sweep in {out} started ({', '.join(changed)}); "
                        "a resume runs the same sweep: restore the file, or start over with --overwrite or another --out")
    return state["experiment"], state["storage_path"]


def _tuner(tune, spec, experiment, storage_path, name, restore, retry_errored, verbose, train_callbacks):
    from ray.tune.logger import CSVLoggerCallback, JsonLoggerCallback

    # the SB3 callbacks travel with the trainable, not in the experiment's state: a resumed sweep
    # trains with those it is given
    trainable = tune.with_resources(tune.with_parameters(trial, train_callbacks=tuple(train_callbacks)), {"cpu": 1})
    if restore:
        if verbose:
            print(f"[sweep] resuming {experiment}", flush=True)
        return tune.Tuner.restore(experiment, trainable, resume_unfinished=True, restart_errored=bool(retry_errored))
    remote = _is_uri(storage_path)
    return tune.Tuner(
        trainable,
        param_space=param_space(spec, None if remote else os.path.join(experiment, "runs"), checkpoint=remote, name=name),
        tune_config=tune.TuneConfig(num_samples=spec["num_samples"], max_concurrent_trials=spec["max_concurrent_trials"],
                                    trial_dirname_creator=_trial_dirname),
        run_config=tune.RunConfig(
            name=name, storage_path=storage_path, verbose=1 if verbose >= 2 else 0,
            failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
            callbacks=[_progress_callback(spec, verbose), CSVLoggerCallback(), JsonLoggerCallback()],
        ),
    )


def _fit(spec, out, state, experiment, storage_path, address, num_cpus, retry_errored, verbose, train_callbacks):
    """Start (or attach to) Ray, build or restore the Tuner and fit it; Ray's ``ResultGrid``."""
    ray, tune = import_ray()
    os.makedirs(out, exist_ok=True)
    started_ray = not ray.is_initialized()
    if started_ray:
        try:
            init_ray(address, num_cpus, verbose)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"cannot start or reach {f'the Ray cluster at {address}' if address else 'a local Ray instance'}: {exc}")
    restore = state is not None and tune.Tuner.can_restore(experiment)
    if not restore:
        write_json(os.path.join(out, STATE_FILE), {"format": 1, "spec": spec, "experiment": experiment, "storage_path": storage_path,
                                                   "created": time.strftime("%Y-%m-%dT%H:%M:%S")})
    filt = _DropTrialErrorLogs()
    loggers = [logging.getLogger(n) for n in ("ray.tune.execution.tune_controller", "ray.tune.tune")]
    old_env = os.environ.get("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS")
    os.environ["TUNE_DISABLE_AUTO_CALLBACK_LOGGERS"] = "1"  # no TensorBoard logger: it warns on inf metrics
    for lg in loggers if verbose < 2 else ():
        lg.addFilter(filt)
    try:
        name = os.path.basename(out.rstrip("/"))
        return _tuner(tune, spec, experiment, storage_path, name, restore, retry_errored, verbose, train_callbacks).fit()
    finally:
        for lg in loggers:
            lg.removeFilter(filt)
        if old_env is None:
            os.environ.pop("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", None)
        else:
            os.environ["TUNE_DISABLE_AUTO_CALLBACK_LOGGERS"] = old_env
        if started_ray:
            ray.shutdown()


def _title(name, spec, rows, best):
    n_ok, n_err, n_unf = (sum(r["status"] == s for r in rows) for s in ("ok", "error", "unfinished"))
    # the description's flat set (load_sweep's "hyperparams": JSON, as it travels to the trials, which
    # make it a RunConfig once, _train): read here for the title only
    hp = spec["hyperparams"]
    return (f"Sweep {name}: {spec['algo'].upper()} on {spec['env_id']} {hp['env_kwargs']}, {spec['timesteps']} "
            f"steps per trial, evaluated on {hp['eval']['episodes']} episode(s) from seed {hp['eval']['seed']}; "
            f"{len(rows)} trials: {n_ok} ok, {n_err} failed" + (f", {n_unf} unfinished" if n_unf else "")
            + f"; ranked by {spec['metric']} ({spec['mode']})" + (f", best: trial {best['trial']}" if best else ""))


def _report(results, spec, out, runs_dir):
    """The rows (in trial order, ranked), the best row, the tables and ``best/`` of Ray's results."""
    pairs = sorted(((trial_row(r, spec, runs_dir), r) for r in results), key=lambda p: str(p[0]["trial"]))
    rows = [p[0] for p in pairs]
    ranked = rank_rows(rows, spec["metric"], spec["mode"])
    for i, r in enumerate(ranked):
        r["rank"] = i + 1
    best = ranked[0] if ranked else None
    table = write_tables(rows, spec, out, _title(os.path.basename(out.rstrip("/")), spec, rows, best))
    if best is not None:
        copy_best(best, next(res for row, res in pairs if row is best), spec, out)
    else:
        remove_best(out)
    return rows, best, table


def run(sweep, out=None, resume=False, overwrite=False, retry_errored=False, address=None, num_cpus=None,
        storage=None, verbose=1, train_callbacks=()):
    """Everything ``python sweep.py`` does (see its docstring); returns a dict: ``rows`` (one per
    trial, in trial order), ``best`` (the best row, or None), ``out``, ``table`` (the markdown),
    ``complete`` (no trial left unfinished), ``experiment`` (Ray's path), ``spec`` and
    ``results`` (Ray Tune's ``ResultGrid``).  Uses the Ray instance already initialized in this
    process if there is one (see :func:`init_ray`).  ``train_callbacks``: SB3 callbacks added to
    every trial's training (as ``train.run``'s ``callbacks``; picklable: each trial gets a copy).
    A sweep that cannot run raises :class:`scole_gym.validation.UserError`."""
    try:
        spec = load_sweep(sweep)
    except (ValueError, FileNotFoundError) as exc:
        raise UserError(str(exc))
    stem = os.path.splitext(os.path.basename(sweep))[0] if isinstance(sweep, (str, os.PathLike)) else "sweep"
    out = os.path.abspath(out or os.path.join("runs", "sweeps", stem))
    state = _sweep_state(out, resume, overwrite)
    experiment, storage_path = _experiment(out, os.path.basename(out.rstrip("/")), storage, state, spec)
    runs_dir = None if _is_uri(storage_path) else os.path.join(experiment, "runs")
    results = _fit(spec, out, state, experiment, storage_path, address, num_cpus, retry_errored, verbose, train_callbacks)
    rows, best, table = _report(results, spec, out, runs_dir)
    n_unf = sum(r["status"] == "unfinished" for r in rows)
    if verbose:
        print(table)
        if best is not None:
            print(f"best: trial {best['trial']} ({spec['metric']} {fmt(best[spec['metric']])}); model and settings in "
                  f"{os.path.join(out, BEST_DIR)}")
        if n_unf:
            print(f"{n_unf} trial(s) unfinished; continue with: python sweep.py {sweep if isinstance(sweep, str) else 'FILE'} "
                  f"--resume --out {out}", file=sys.stderr)
    return {"rows": rows, "best": best, "out": out, "table": table, "complete": n_unf == 0, "experiment": experiment,
            "spec": spec, "results": results}
