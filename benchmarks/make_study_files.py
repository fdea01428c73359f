"""Write the learnability study's rows as hyperparameter files, once: ``benchmarks/study/<row>_<algo>.yml``.

The rows were a dict of shorthand settings in ``benchmarks/learnability.py`` (``ROWS``, mapped to an
:class:`agents.config.RunConfig` by its ``row_config``).  This script reads that module as it was
at :data:`SOURCE_COMMIT` (``git show``; the study reads the files since, and holds no dict) and
writes, for each row, the file of its configuration (:meth:`agents.config.RunConfig.to_document`:
rl-zoo3's layout, the ``train.py:`` section; loadable by ``train.py --hyperparams`` and
:func:`agents.training.train_run`) with the settings the shorthand meant beside it:

* ``max_minutes``: the row's own wall-clock budget where it had one (``minutes``: the ``bc`` rows'
  0, the clone before any update); the other rows take the study's ``--minutes``;
* ``eval.every`` :data:`NO_PERIODIC` (the checkpoints with it): no periodic evaluation inside the
  wall time, as the study made none;
* ``shaping`` (the ``*-shaped`` rows) and ``ars_common_random_numbers`` false (``ars-no-crn``),
  the settings of the rows' ``shaping`` and ``crn``;
* ``clone``: a ``bc-ppo`` row's teacher where its policy is ``LinearMlpPolicy`` (the study cloned
  the linear path by least squares on 64 of the teacher's episodes, from seed 10,000, what
  ``clone`` does in ``train_run``, from seed 10,000 + the run's seed);
* ``behaviour_cloning``: the teacher of a ``bc-ppo`` row with an MLP (the study's regression, its
  defaults: 64 episodes, 300 epochs, batches of 4096, Adam at 0.001), ``ars_zero_time_weights``
  (``no_time``) and ``eval_env_kwargs`` (the agent-interface options, ``max_time_s``, where the
  study's evaluation differed from the training: ``ars-horizon30``, ``ars-run-on-30``);
* a row that trains nothing (``nothing``): ARS's zero policy at ``n_timesteps`` 0 (:data:`NOTHING`);

and a ``learnability:`` section (rl-zoo3 and ``train.py`` ignore it) with what the study reads
beyond the configuration: the row's name, its ``what`` (:data:`WHAT` where the shorthand's text
was wrong), the ``learner``, the evaluation's env options (``eval_env_kwargs``: the study's base
options with the row's ``eval_kw``), ``clone_env_kwargs`` for a bc row (``--study-trainers``), and
``missing``: what ``train_run`` does not do of the row (empty for every row: the file alone is the
row).

    python benchmarks/make_study_files.py            # writes benchmarks/study/ (refuses to overwrite)
    python benchmarks/make_study_files.py --check    # the files are what it would write

Each file read back is the configuration written (checked before it is written).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import types

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: the commit whose benchmarks/learnability.py holds the rows' shorthand settings (the last before the files)
SOURCE_COMMIT = "e1aff98"
#: where the files go
STUDY_DIR = os.path.join(ROOT, "benchmarks", "study")
#: the study's own keys of the ``learnability:`` section
SECTION = "learnability"
#: ``eval.every`` (and so ``checkpoint_every``) of every file: the study's rows evaluated and saved
#: nothing while they trained, so a run of the file makes its periodic evaluation at the start
#: and at the end only (``--curve-every`` of the study gives a learning curve)
NO_PERIODIC = 10**12


class _Dumper(yaml.SafeDumper):
    """``yaml.safe_dump`` without anchors: every mapping written out where it is."""

    def ignore_aliases(self, data):
        return True


def old_study():
    """benchmarks/learnability.py at :data:`SOURCE_COMMIT`, as a module (its rows and ``row_config``)."""
    src = subprocess.run(["git", "-C", ROOT, "show", f"{SOURCE_COMMIT}:benchmarks/learnability.py"], check=True, capture_output=True,
                         text=True).stdout
    module = types.ModuleType("learnability_at_" + SOURCE_COMMIT)
    module.__file__ = os.path.join(ROOT, "benchmarks", "learnability.py")
    exec(compile(src, f"{SOURCE_COMMIT}:benchmarks/learnability.py", "exec"), module.__dict__)  # noqa: S102 (the project's own file)
    return module


#: the rows' ``what`` where the text at :data:`SOURCE_COMMIT` said otherwise than the row did:
#: "held at zero" -- the study zeroed the policy's time weights after each iteration, and so ARS's
#: own (the policy's weight was a view of them), but each iteration's candidates perturbed them
WHAT = {"ars-moonshot-asinh-notime": "ars-moonshot-asinh with the weights on the two time entries set to zero after each ARS "
                                     "update (the flown policy a pure state feedback; the candidates still perturb them)"}
#: the configuration of a row that trains nothing (``learner: none``): ARS's linear policy at its
#: zero start (``zero_policy``) trained 0 steps, a pure policy at full authority: it acts 0, the
#: study's zero policy (one candidate pair: the smallest batched env that is built and never flown)
NOTHING = {"n_timesteps": 0, "policy": "LinearPolicy", "n_delta": 1, "n_eval_episodes": 1, "zero_policy": True,
           "residual": {"base": None, "scale": 1.0}}


def _interface_differences(train_kw, eval_kw):
    """The env options of the agent's interface that the study's evaluation ``eval_kw`` sets
    otherwise than the row's training ``train_kw`` (sorted)."""
    from scole_gym.controller_options import AGENT_INTERFACE_OPTIONS

    return sorted(k for k in AGENT_INTERFACE_OPTIONS if train_kw.get(k) != eval_kw.get(k))


def _train_run_settings(cfg, config, eval_kw):
    """The settings of train_run that do what the study's own trainer did beyond the
    configuration of a row (``cfg``: its shorthand, ``config``: its RunConfig): a bc-ppo row's
    MLP clone (``behaviour_cloning``, its teacher, the study's fit's defaults), ``no_time``
    (``ars_zero_time_weights``) and an evaluation on a record length of its own
    (``eval_env_kwargs``: the study evaluated on ``eval_kw``)."""
    out = {}
    if cfg["learner"] == "bc-ppo" and config.agent["policy"] != "LinearMlpPolicy":
        out["behaviour_cloning"] = {"teacher": cfg.get("teacher", "tracking-lqr")}
    if cfg.get("no_time"):
        out["ars_zero_time_weights"] = True
    differ = _interface_differences(config.env_kwargs, eval_kw)
    if differ:
        out["eval_env_kwargs"] = {k: eval_kw.get(k) for k in differ}
    return out


def row_document(old, name):
    """``(file name, document, configuration)`` of row ``name`` of the study module ``old``."""
    from agents.config import RunConfig

    what, cfg = old.ROWS[name]
    what = WHAT.get(name, what)
    algo = old.LEARNER_ALGOS[cfg["learner"]] or "ars"
    env_id = cfg.get("env", old.ENV_ID)
    eval_kw = {**old.BASE_KW, **cfg.get("eval_kw", {})}
    config = old.row_config(name)
    if config is None:  # (trains nothing: ARS's zero policy, 0 steps, on the study's options)
        config = RunConfig.from_hyperparams({**NOTHING, "env_kwargs": dict(old.BASE_KW)}, "ars", source=f"row {name}")
    settings = _train_run_settings(cfg, config, eval_kw)
    if "minutes" in cfg:
        settings["max_minutes"] = float(cfg["minutes"])
    if cfg["learner"] == "bc-ppo" and config.agent["policy"] == "LinearMlpPolicy":
        settings["clone"] = cfg.get("teacher", "tracking-lqr")
    if cfg.get("shaping"):
        settings["shaping"] = True
    if cfg.get("crn") is False:
        settings["ars_common_random_numbers"] = False
    # (no periodic evaluation nor checkpoint inside the wall time: the study had none)
    config = config.with_overrides(settings=settings, eval_every=NO_PERIODIC, source=f"row {name}")
    section = {"row": name, "what": what, "learner": cfg["learner"], "eval_env_kwargs": eval_kw}
    if cfg["learner"] == "bc-ppo":
        section["clone_env_kwargs"] = {**old.BASE_KW, **cfg.get("train_kw", {})}
    section["missing"] = []  # what train_run does not do of the row: nothing, for every row
    doc = config.to_document(env_id)
    doc[SECTION] = section
    again = RunConfig.from_document(yaml.safe_load(yaml.safe_dump(doc, sort_keys=False)), env_id, algo, source=f"row {name}")
    assert again == config and again.hyperparams() == config.hyperparams(), name
    return f"{name}_{algo}.yml", doc, config


def header(name, what, file_name, config):
    """The file's comment lines: what the row is and how to train it alone."""
    lines = [f"# The learnability study's row {name} (benchmarks/learnability.py; docs/results.md, 'The learnability study'):",
             f"#   {what}",
             f"# Written once by benchmarks/make_study_files.py from the row's settings at {SOURCE_COMMIT}; the study reads this file."]
    if config.n_timesteps == 0:
        lines += ["# Trains nothing (n_timesteps 0: ARS's zero policy, flown untrained):",
                  f"#   python benchmarks/learnability.py {name} --seed 0",
                  f"#   python train.py --hyperparams benchmarks/study/{file_name} --seed 0"]
    else:
        lines += ["# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):",
                  f"#   python benchmarks/learnability.py {name} --minutes 3 --seed 0",
                  f"#   python train.py --hyperparams benchmarks/study/{file_name} --max-minutes 3 --seed 0"]
    lines.append("# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.")
    return "\n".join(lines) + "\n"


def render(old, name):
    file_name, doc, config = row_document(old, name)
    return file_name, header(name, doc[SECTION]["what"], file_name, config) + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=120)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/make_study_files.py", description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare the files with what would be written; exit 1 where one differs")
    ap.add_argument("--out", default=STUDY_DIR)
    args = ap.parse_args(argv)
    old = old_study()
    texts = dict(render(old, name) for name in old.ROWS)
    if args.check:
        bad = [f for f, text in texts.items() if not os.path.isfile(os.path.join(args.out, f))
               or open(os.path.join(args.out, f)).read() != text]
        extra = sorted(set(os.listdir(args.out)) - set(texts)) if os.path.isdir(args.out) else []
        print(f"{len(texts) - len(bad)} of {len(texts)} files as written" + (f"; differ: {bad}" if bad else "")
              + (f"; not the study's: {extra}" if extra else ""))
        return 1 if bad or extra else 0
    if os.path.isdir(args.out) and os.listdir(args.out):
        print(f"{args.out} is not empty: the files are the study's source now (--check compares them)", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    for file_name, text in texts.items():
        with open(os.path.join(args.out, file_name), "w") as f:
            f.write(text)
    print(f"wrote {len(texts)} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
