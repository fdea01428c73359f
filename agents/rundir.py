"""The run directory of a training run (``train.py --out DIR``): :class:`RunDirectory` owns its
file names, its ``config.json`` and ``hyperparams.yml``, the model, the checkpoints, ``best/``
and the logs.

A run directory holds ``model.zip``, ``vecnormalize.pkl`` (``VecNormalize.save``),
``config.json`` (what the model needs to act), ``hyperparams.yml`` and ``checkpoints/`` (with
``latest.json`` naming the last complete checkpoint), ``best/`` (a run directory of its own),
``eval_log.csv``, ``train_log.csv``, ``tb/`` and the final evaluation (``evaluation.md``,
``evaluation.csv``, the plots).  Every file is written atomically
(:func:`agents.persistence.atomic_write`), and a checkpoint becomes the latest only once all its
files are in place, so an interrupted run always leaves the last good checkpoint.  Each file's
contents: ``docs/training.md``.

``eval_log.csv`` and ``train_log.csv`` are written by :func:`append_csv`, not by SB3's logger
(``stable_baselines3.common.logger.CSVOutputFormat``), because that one opens its file with
``"w+"``, so a resumed run would lose the rows of its earlier sessions (``train_log.csv`` holds
one a session, and tests/agents/test_train.py reads two after a resume), orders new columns by a
set difference of key names instead of :data:`agents.training.TRAIN_FIELDS` and
:data:`agents.callbacks.EVAL_FIELDS`, rewrites an older file's header where this keeps it, and
writes every key recorded through the logger (``train/*``, ``rollout/*``) at every dump.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import warnings

from .persistence import (
    CorruptFileError, MissingFileError, atomic_save, atomic_write, deferred_interrupts, load_model, load_vecnormalize, write_text,
)
from .config_rules import PROJECT_SECTION

__all__ = ["RunDirectory", "append_csv", "evaluation_env_kwargs", "run_config"]

CONFIG_FILE = "config.json"
HYPERPARAMS_FILE = "hyperparams.yml"
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
CHECKPOINT_DIR = "checkpoints"
LATEST_FILE = "latest.json"
BEST_DIR = "best"
BEST_FILE = "best.json"
EVAL_LOG = "eval_log.csv"
TRAIN_LOG = "train_log.csv"
TENSORBOARD_DIR = "tb"
EVALUATION_MD = "evaluation.md"
EVALUATION_CSV = "evaluation.csv"
POINTING_PLOT = "pointing_error.png"
#: the final table's pointing plot on one dynamics (``pointing_error_perturbation.png``, ...)
POINTING_PLOT_OF = "pointing_error_{dynamics}.png"
LEARNING_CURVE_PLOT = "learning_curve.png"
#: what a new run removes of a previous one (``--overwrite``, or a run that never reached a checkpoint)
_RUN_DIRS = (CHECKPOINT_DIR, BEST_DIR, TENSORBOARD_DIR)
_RUN_FILES = (EVAL_LOG, TRAIN_LOG, MODEL_FILE, VECNORM_FILE, EVALUATION_MD, EVALUATION_CSV, POINTING_PLOT, LEARNING_CURVE_PLOT,
              POINTING_PLOT_OF.format(dynamics="perturbation"), POINTING_PLOT_OF.format(dynamics="nonlinear"))


def append_csv(path, fields, row):
    """Append ``row`` (a dict) to the CSV ``path``, writing the header if the file is new; a file
    that has a header keeps its columns (one written before a column was added)."""
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    if not new:
        with open(path, newline="") as f:
            header = next(csv.reader(f), None)
        if header:
            fields = header
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(fields), extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)
        f.flush()


def evaluation_env_kwargs(cfg):
    """The env options a run's evaluations fly (the periodic ones, the final table, an
    ``agents.load`` agent's interface): its ``config.json`` ``cfg``'s ``env_kwargs`` with its
    ``eval_env_kwargs`` (the ``eval_env_kwargs`` setting; none: the training's) over them (a new dict)."""
    return {**dict(cfg.get("env_kwargs") or {}), **dict(cfg.get("eval_env_kwargs") or {})}


def run_config(algo, env_id, seed, config):
    """The ``config.json`` of a run: what :func:`agents.load` needs to act (algorithm, env id and
    options, residual, normalization, policy, observation transform), the seed and the training's
    wall-clock budget where it has one (``max_minutes``), the evaluations' own env options where
    it has them (``eval_env_kwargs``, :func:`evaluation_env_kwargs`), of the run's
    :class:`agents.config.RunConfig` ``config`` (or a validated flat set of ``algo``, made one first)."""
    from .config import RunConfig, thawed

    if not isinstance(config, RunConfig):
        config = RunConfig.from_hyperparams(config, algo)
    return {
        "format": 1,
        "algo": algo,
        "env_id": env_id,
        "seed": int(seed),
        "env_kwargs": thawed(config.env_kwargs),
        "residual": config.residual.as_dict(),
        "normalize": thawed(config.normalize),
        "policy": config.agent.get("policy", "MlpPolicy"),
        "observation_transform": config.observation_transform,
        **({"past_actions": int(config.past_actions)} if config.past_actions else {}),
        **({"frame_stack": int(config.frame_stack)} if int(config.frame_stack or 1) > 1 else {}),
        **({"max_minutes": float(config.max_minutes)} if config.max_minutes is not None else {}),
        **({"eval_env_kwargs": thawed(config.eval_env_kwargs)} if config.eval_env_kwargs else {}),
        "note": (
            "agents.load(run_dir) acts on gym.make(env_id, **env_kwargs) (any terminate_on_settle); "
            "a residual agent rebuilds its base controller for those kwargs"
        ),
    }


def _moved_curriculum(env_kwargs, path):
    """Take the env option ``curriculum`` of a run saved before it became the training's setting
    out of ``env_kwargs`` (in place) and return it, with a warning: the env holds no curriculum
    now, the ``train.py:`` section's ``curriculum`` is its place (:class:`agents.config.RunConfig`)."""
    value = env_kwargs.pop("curriculum")
    warnings.warn(f"{path}: env_kwargs.curriculum={value!r} (saved before the curriculum became a training setting) is read as "
                  "the 'train.py' section's curriculum; the env is made without it", UserWarning, stacklevel=3)
    return value


def _checkpoint_names(steps):
    stem = f"ckpt_{int(steps):012d}"
    return stem + ".zip", stem + "_vecnormalize.pkl", stem + "_replay_buffer.pkl"


class RunDirectory:
    """The files of one run directory ``path`` (nothing is created until written)."""

    def __init__(self, path):
        self.path = os.fspath(path)

    def __repr__(self):
        return f"RunDirectory({self.path!r})"

    def __fspath__(self):
        return self.path

    def file(self, name):
        """The path of ``name`` in the directory."""
        return os.path.join(self.path, name)

    config_path = property(lambda self: self.file(CONFIG_FILE))
    hyperparams_path = property(lambda self: self.file(HYPERPARAMS_FILE))
    model_path = property(lambda self: self.file(MODEL_FILE))
    vecnormalize_path = property(lambda self: self.file(VECNORM_FILE))
    checkpoint_dir = property(lambda self: self.file(CHECKPOINT_DIR))
    latest_path = property(lambda self: os.path.join(self.checkpoint_dir, LATEST_FILE))
    eval_log = property(lambda self: self.file(EVAL_LOG))
    train_log = property(lambda self: self.file(TRAIN_LOG))
    tensorboard_dir = property(lambda self: self.file(TENSORBOARD_DIR))
    evaluation_md = property(lambda self: self.file(EVALUATION_MD))
    evaluation_csv = property(lambda self: self.file(EVALUATION_CSV))
    pointing_plot = property(lambda self: self.file(POINTING_PLOT))

    def pointing_plot_of(self, dynamics):
        """The final table's pointing plot on ``dynamics`` (``pointing_error_<dynamics>.png``)."""
        return self.file(POINTING_PLOT_OF.format(dynamics=dynamics))
    learning_curve_plot = property(lambda self: self.file(LEARNING_CURVE_PLOT))

    @property
    def best(self):
        """``best/``: the model of the highest periodic evaluation, a run directory of its own."""
        return RunDirectory(self.file(BEST_DIR))

    # -- the run as a whole -------------------------------------------------------------------
    def has_run(self):
        """Whether the directory holds a run (a model or a checkpoint) that a new run would replace."""
        return os.path.exists(self.model_path) or os.path.exists(self.latest_path)

    def has_model(self):
        return os.path.exists(self.model_path)

    def clean(self):
        """Create the directory and remove what a previous run left in it (one being overwritten,
        or one that never reached a checkpoint), so that nothing of it mixes with a new run."""
        os.makedirs(self.path, exist_ok=True)
        for name in _RUN_DIRS:
            shutil.rmtree(self.file(name), ignore_errors=True)
        for name in _RUN_FILES:
            if os.path.exists(self.file(name)):
                os.unlink(self.file(name))

    # -- config.json and hyperparams.yml ------------------------------------------------------
    def write_config(self, config):
        write_text(self.config_path, json.dumps(config, indent=2) + "\n")
        return config

    def read_config(self):
        """The ``config.json``; :class:`MissingFileError` / :class:`CorruptFileError` naming it."""
        path = self.config_path
        if not os.path.isfile(path):
            raise MissingFileError(
                f"agent config {path} does not exist (it records the algorithm, env id, env kwargs and residual base the model needs)",
                path,
            )
        try:
            with open(path) as f:
                cfg = json.load(f)
            for key in ("algo", "env_id", "env_kwargs", "residual"):
                cfg[key]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CorruptFileError(f"agent config {path} is corrupt: {exc!r}", path) from exc
        if isinstance(cfg["env_kwargs"], dict) and "curriculum" in cfg["env_kwargs"]:
            cfg["env_kwargs"] = dict(cfg["env_kwargs"])
            cfg["curriculum"] = _moved_curriculum(cfg["env_kwargs"], path)
        return cfg

    def write_run_files(self, algo, env_id, seed, config):
        """``config.json`` (:func:`run_config`) and ``hyperparams.yml`` (the file layout of
        ``config``, an :class:`agents.config.RunConfig` or a validated flat set of ``algo``, what
        ``--hyperparams`` and rl-zoo3 read); returns the config."""
        import yaml

        from .config import RunConfig

        if not isinstance(config, RunConfig):
            config = RunConfig.from_hyperparams(config, algo)
        cfg = self.write_config(run_config(algo, env_id, seed, config))
        # the file layout is of the flat set: RunConfig.to_document computes it here, once
        write_text(self.hyperparams_path, yaml.safe_dump(config.to_document(env_id), sort_keys=False))
        return cfg

    def read_hyperparams(self, env_id, algo):
        """The validated flat set of ``hyperparams.yml`` (:meth:`read_run_config`'s)."""
        return self.read_run_config(env_id, algo).hyperparams()

    def read_run_config(self, env_id, algo):
        """The :class:`agents.config.RunConfig` of ``hyperparams.yml`` (the run's own, to resume it)."""
        import yaml

        from .config import RunConfig

        path = self.hyperparams_path
        if not os.path.isfile(path):
            raise MissingFileError(f"cannot resume: {path} does not exist", path)
        try:
            with open(path) as f:
                doc = yaml.safe_load(f)
            env_kwargs = (doc.get(env_id) or {}).get("env_kwargs") if isinstance(doc, dict) else None
            if isinstance(env_kwargs, dict) and "curriculum" in env_kwargs:  # (a run of before the move)
                project = doc.get(PROJECT_SECTION) or {}  # (an empty section reads as None)
                doc[PROJECT_SECTION] = project
                moved = _moved_curriculum(env_kwargs, path)
                if project.get("curriculum") is None:
                    project["curriculum"] = moved
            return RunConfig.from_document(doc, env_id, algo, source=path)
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            raise CorruptFileError(f"cannot resume: {path} is corrupt: {exc!r}", path) from exc

    # -- the model ----------------------------------------------------------------------------
    def save_model(self, model, vecnorm=None):
        """``model.zip`` (SB3 ``save``) and, with ``vecnorm``, ``vecnormalize.pkl`` (``VecNormalize.save``);
        an interrupt meanwhile comes after them."""
        with deferred_interrupts():
            atomic_write(self.model_path, model.save)
            if vecnorm is not None:
                atomic_save(self.vecnormalize_path, vecnorm.save)

    def model_files(self):
        """``(model, vecnormalize)``: the paths an agent loads from, ``model.zip`` and
        ``vecnormalize.pkl``, or where there is no model yet those of the latest checkpoint."""
        if self.has_model():
            return self.model_path, self.vecnormalize_path
        try:
            ck = self.latest_checkpoint()
        except MissingFileError:
            raise MissingFileError(
                f"no model in {self.path}: neither {self.model_path} nor a checkpoint ({self.latest_path}) exists", self.model_path,
            ) from None
        return ck["model"], ck["vecnormalize"]

    @staticmethod
    def of_model_file(path):
        """``(run directory, vecnormalize path)`` of a model ``.zip``: ``DIR/model.zip`` ->
        ``DIR/vecnormalize.pkl``, ``DIR/checkpoints/ckpt_N.zip`` -> ``ckpt_N_vecnormalize.pkl`` in ``DIR``."""
        path = os.path.abspath(os.fspath(path))
        d, name = os.path.split(path)
        run = RunDirectory(os.path.dirname(d) if os.path.basename(d) == CHECKPOINT_DIR else d)
        stem = name.removesuffix(".zip")
        vec = os.path.join(d, VECNORM_FILE if stem == "model" else stem + "_vecnormalize.pkl")
        return run, vec

    # -- checkpoints --------------------------------------------------------------------------
    def save_checkpoint(self, model, vecnorm=None, save_replay_buffer=False, keep=3, extra=None):
        """Write checkpoint ``checkpoints/ckpt_<num_timesteps>`` of ``model`` (and its
        normalization statistics, and for off-policy models optionally the replay buffer), then
        make it the latest.  Keeps the ``keep`` newest checkpoints.  An interrupt meanwhile comes
        after it.  Returns the ``latest.json`` record."""
        with deferred_interrupts():
            return self._save_checkpoint(model, vecnorm, save_replay_buffer, keep, extra)

    def _save_checkpoint(self, model, vecnorm, save_replay_buffer, keep, extra):
        d = self.checkpoint_dir
        os.makedirs(d, exist_ok=True)
        steps = int(model.num_timesteps)
        mname, vname, rname = _checkpoint_names(steps)
        atomic_write(os.path.join(d, mname), model.save)
        record = {"num_timesteps": steps, "model": mname, "vecnormalize": None, "replay_buffer": None}
        if vecnorm is not None:
            atomic_save(os.path.join(d, vname), vecnorm.save)
            record["vecnormalize"] = vname
        if save_replay_buffer and getattr(model, "replay_buffer", None) is not None:
            atomic_write(os.path.join(d, rname), model.save_replay_buffer)
            record["replay_buffer"] = rname
        record.update(extra or {})
        write_text(self.latest_path, json.dumps(record, indent=2) + "\n")
        self._prune(keep, steps)
        return record

    def _prune(self, keep, current):
        d = self.checkpoint_dir
        steps = sorted(int(n[5:17]) for n in os.listdir(d) if n.startswith("ckpt_") and n.endswith(".zip") and n[5:17].isdigit())
        for s in steps[: max(0, len(steps) - max(1, keep))]:
            if s == current:
                continue
            for name in _checkpoint_names(s):
                try:
                    os.unlink(os.path.join(d, name))
                except FileNotFoundError:
                    pass

    def latest_checkpoint(self):
        """The latest complete checkpoint: a dict with ``num_timesteps`` and the absolute paths
        ``model``, ``vecnormalize``, ``replay_buffer`` (None where not saved).  Raises
        :class:`MissingFileError` / :class:`CorruptFileError` naming the path."""
        d, path = self.checkpoint_dir, self.latest_path
        if not os.path.isfile(path):
            raise MissingFileError(f"no checkpoint to resume from: {path} does not exist", path)
        try:
            with open(path) as f:
                rec = json.load(f)
            steps = int(rec["num_timesteps"])
            if not isinstance(rec["model"], str):
                raise TypeError(f"model entry {rec['model']!r} is not a file name")
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CorruptFileError(f"checkpoint index {path} is corrupt: {exc!r}", path) from exc
        out = {"num_timesteps": steps}
        for key in ("model", "vecnormalize", "replay_buffer"):
            name = rec.get(key)
            out[key] = os.path.join(d, name) if name else None
        if not os.path.isfile(out["model"]):
            raise MissingFileError(f"checkpoint model file {out['model']} (listed in {path}) does not exist", out["model"])
        return out

    def load_checkpoint(self, algo, venv, normalize):
        """The model of the latest checkpoint on ``venv`` (a training env without normalization),
        under its saved ``VecNormalize`` (training) when ``normalize``, with its replay buffer if
        saved; returns ``(model, venv)``."""
        ck = self.latest_checkpoint()
        if normalize:
            if ck["vecnormalize"] is None:
                raise CorruptFileError(f"the checkpoint {ck['model']} has no normalization statistics but the run normalizes", ck["model"])
            venv = load_vecnormalize(ck["vecnormalize"], venv)
            venv.training = True
        model = load_model(ck["model"], algo, env=venv)
        if ck.get("replay_buffer") and hasattr(model, "load_replay_buffer"):
            try:
                model.load_replay_buffer(ck["replay_buffer"])
            except Exception as exc:
                raise CorruptFileError(f"replay buffer {ck['replay_buffer']} is corrupt: {exc!r}", ck["replay_buffer"]) from exc
        return model, venv

    # -- best/ --------------------------------------------------------------------------------
    def save_best(self, model, vecnorm, config, record):
        """Write the best model so far to ``best/`` (a loadable run directory: ``model.zip``,
        ``vecnormalize.pkl``, ``config.json``) and ``best.json`` (its evaluation ``record``)."""
        best = self.best
        os.makedirs(best.path, exist_ok=True)
        best.save_model(model, vecnorm)
        best.write_config(config)
        rec = {k: (v if not isinstance(v, float) or math.isfinite(v) else str(v)) for k, v in record.items()}
        write_text(best.file(BEST_FILE), json.dumps(rec, indent=2) + "\n")

    def best_return(self):
        """The evaluation return of ``best/`` (``-inf`` when there is none)."""
        try:
            with open(self.best.file(BEST_FILE)) as f:
                return float(json.load(f)["return"])
        except (OSError, ValueError, KeyError, TypeError):
            return -math.inf

    # -- logs ---------------------------------------------------------------------------------
    def append_eval_log(self, fields, row):
        append_csv(self.eval_log, fields, row)

    def append_train_log(self, fields, row):
        append_csv(self.train_log, fields, row)
