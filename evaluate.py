r"""Evaluate baselines (and saved agents) on a SCOLE slew environment and compare them with the
lower bounds.

    python evaluate.py --env scole_gym/OrbitSlew-v0 \
        --controllers bang-bang,lqr,tracking-lqr,time-optimal[,PATH_TO_AGENT] \
        --episodes N --out DIR [--env-kwargs JSON] [--seed S] [--no-progress]

Every controller runs ``--episodes`` fixed-length episodes (:func:`scole_gym.evaluation.evaluate`)
on an env made with ``--env-kwargs`` plus the options that controller needs; a controller that is
not a baseline name is a path to a saved agent (``agents.load``).  Writes ``results.md`` (the
bounds and the table of summary metrics, also printed), ``results.csv`` and the plots of the
first episode to ``--out``; user errors exit with status 2.  A saved residual agent flown beside
its base controller (``--controllers time-optimal,RUN_DIR``) gets the paired comparison of their
settling times on the same episodes and a verdict line (:func:`scole_gym.reporting.paired_settling`).
To score an agent on the conditions it trained for, give them in ``--env-kwargs`` (e.g.
``{"randomize": {"initial": 1.0}}``): they apply to every controller alike.  In detail:
``docs/training.md``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys

import numpy as np

from baselines import STANDARD, NamedBaseline
from scole_gym import reporting
from scole_gym.comparison import plan, run_plan
from scole_gym.controller_options import record_env_kwargs
from scole_gym.envs.maneuvers import pair_of_info
from scole_gym.envs.reward import TOLERANCE_DEG
from scole_gym.evaluation import DEFAULT_ENV, METRICS, build_controller
from scole_gym.reporting import PAIRED_RULE, format_number, paired_settling, paired_verdict
from scole_gym.validation import UserError, check_int

#: the default ``--controllers``: the standard baselines (:data:`baselines.STANDARD`)
DEFAULT_CONTROLLERS = ",".join(STANDARD)

#: (column header, summary key, format) of the results.md table
TABLE_COLUMNS = (
    ("settling time (s)", "settling_time_s", "{:.2f}"),
    ("settling / flexible bound", "settling_over_flexible_bound", "{:.2f}"),
    ("settled fraction", "settled_fraction", "{:.2f}"),
    ("peak pointing error after slew (deg)", "peak_pointing_error_after_slew_deg", "{:.4g}"),
    ("final pointing error (deg)", "final_pointing_error_deg", "{:.3g}"),
    ("residual elastic energy (J)", "residual_elastic_energy_j", "{:.3g}"),
    ("control effort (s)", "control_effort", "{:.3g}"),
    ("peak command fraction", "peak_command_fraction", "{:.3f}"),
    ("return", "return", "{:.2f}"),
)

#: the columns results.csv adds after some of the evaluator's per-episode METRICS (its
#: ``settled`` / ``env_settled`` flags, and the ratio to the flexible bound computed here)
_DERIVED = {"settling_time_s": ("settling_over_flexible_bound", "settled"), "env_settle_time_s": ("env_settled",)}
#: per-episode scalar columns of results.csv: the evaluator's METRICS, each followed by what is
#: derived from it, then the number of steps
CSV_METRICS = tuple(c for m in METRICS for c in (m, *_DERIVED.get(m, ()))) + ("n_steps",)
CSV_BOUNDS = ("flexible_min_time_s", "rigid_min_time_s", "rigid_min_time_shuttle_s")
CSV_COLUMNS = ("controller", "episode", "seed", "maneuver") + CSV_METRICS + CSV_BOUNDS + ("env_id", "env_kwargs")


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def build_parser():
    ap = argparse.ArgumentParser(
        prog="python evaluate.py",
        description="Evaluate SCOLE baselines and agents on fixed-length records and compare them with the lower bounds.",
    )
    ap.add_argument("--env", default=DEFAULT_ENV,
                    help=f"{DEFAULT_ENV} (default) or scole_gym/LabSlew-v0; 'orbit' and 'lab' are accepted")
    ap.add_argument("--controllers", default=DEFAULT_CONTROLLERS,
                    help=f"comma-separated baseline names and/or agent paths (default {DEFAULT_CONTROLLERS})")
    ap.add_argument("--episodes", type=int, default=1, help="episodes per controller (default 1)")
    ap.add_argument("--out", default=os.path.join("runs", "evaluate"), help="output directory (default runs/evaluate)")
    ap.add_argument("--env-kwargs", default="{}", help='JSON object of env options, e.g. \'{"maneuver": "pitch90", "n_modes": 4}\'')
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i uses seed + i)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def resolve_env_id(env):
    """:func:`scole_gym.envs.resolve_env_id` of ``--env``; a name it does not know is a ``UserError``."""
    from scole_gym.envs import resolve_env_id as resolve

    try:
        return resolve(env, where="--env")
    except ValueError as exc:
        raise UserError(str(exc)) from None


def parse_env_kwargs(text):
    """``--env-kwargs`` as a dict (``scole_gym.envs.options.parse_env_kwargs``), a user error otherwise."""
    from scole_gym.envs.options import parse_env_kwargs as parse

    try:
        return parse(text)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def baseline_names():
    from baselines import BASELINES

    return list(BASELINES)


def _load_agent(path):
    """The saved agent at ``path`` (``agents.load``); a ``UserError`` where the ``agents``
    package cannot be imported (its dependencies missing)."""
    try:
        from agents import load
    except ImportError as exc:
        raise UserError(f"controller {path!r} is an existing path, but the 'agents' package cannot be imported ({exc}), "
                        "so there is no agents.load(path) to load it with") from None
    return load(path)


def resolve_controllers(spec):
    """``[(label, kind, obj)]`` for the comma-separated ``spec``: kind ``"baseline"`` (obj a
    :class:`baselines.NamedBaseline`) or ``"agent"`` (obj the loaded agent); each states the env
    options it needs (``env_options``)."""
    names = [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise UserError("--controllers is empty; give baseline names and/or agent paths, comma-separated")
    allowed = baseline_names()
    out, seen = [], set()
    for name in names:
        if name in seen:
            raise UserError(f"controller {name!r} is given twice in --controllers")
        seen.add(name)
        if name in allowed:
            out.append((name, "baseline", NamedBaseline(name)))
        elif os.path.exists(name):
            out.append((name, "agent", _load_agent(name)))
        else:
            raise UserError(f"controller {name!r} is neither a baseline (allowed: {allowed}) nor an existing agent path")
    return out


# ---------------------------------------------------------------------------------------------
# evaluation
# ---------------------------------------------------------------------------------------------
class _StepProgress:
    """Wraps a controller (SB3 interface) and advances a progress bar at every ``predict``."""

    def __init__(self, inner, bar):
        self.inner = inner
        self.bar = bar

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        out = self.inner.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        self.bar.update()
        return out

    def reset(self):
        reset = getattr(self.inner, "reset", None)
        if callable(reset):
            reset()

    def __getattr__(self, name):  # everything else from the wrapped controller
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


class _BuildError(Exception):
    def __init__(self, label, exc):
        super().__init__(f"controller {label!r} cannot be built for this env: {exc}")


def _make_bar(label, total):
    try:
        from tqdm.auto import tqdm
    except ImportError:  # optional dependency: no bar
        return None
    return tqdm(total=total, desc=f"{label:>14s}", unit="step", leave=True, file=sys.stderr)


def _factory(label, obj, bars, episodes):
    """A callable env -> controller for :func:`scole_gym.evaluation.evaluate`: ``obj`` built for
    the env (a build error is a :class:`_BuildError`); with ``bars`` (a list) the controller is
    wrapped so that a progress bar (appended to ``bars``) counts steps."""

    def build(env):
        try:
            ctrl = build_controller(obj, env)
        except (ValueError, TypeError) as exc:
            raise _BuildError(label, exc) from exc
        if bars is None:
            return ctrl
        bar = _make_bar(label, episodes * int(env.unwrapped.task.max_steps))
        if bar is None:
            return ctrl
        bars.append(bar)
        return _StepProgress(ctrl, bar)

    return build


def _check_env(env_id, kwargs, label):
    """Make the env once (validates the options) and return its lower bounds and a description."""
    import gymnasium as gym

    from scole_gym.bounds import lower_bounds

    try:
        env = gym.make(env_id, disable_env_checker=True, **record_env_kwargs(kwargs))
    except (ValueError, TypeError) as exc:
        raise UserError(f"the env options for controller {label!r} are not valid: {exc}") from None
    try:
        task = env.unwrapped.task
        bounds = lower_bounds(env)
        bounds["max_time_s"] = float(task.max_time_s)
        bounds["max_steps"] = int(task.max_steps)
        bounds["bang_bang_duration_s"] = float(task.maneuver.duration)
        bounds["u_max"] = np.asarray(task.u_max, dtype=float).copy()
        bounds["n_maneuvers"] = int(task.n_maneuvers)
        bounds["distribution"] = bool(task.is_distribution)  # (a continuous distribution: a fresh maneuver each episode)
        bounds["continuous"] = bool(task.continuous)
    finally:
        env.close()
    return bounds


def _episode_bounds(env_id, kwargs, maneuver, cache):
    """The lower bounds of one episode's maneuver on a maneuver distribution (an episode record's
    ``(axis, angle_deg)``, or one env's ``info["maneuver"]``): the env's options with that fixed
    maneuver (cached per maneuver)."""
    man = pair_of_info(maneuver) if isinstance(maneuver, dict) else (tuple(float(a) for a in maneuver[0]), float(maneuver[1]))
    key = (env_id, json.dumps({k: v for k, v in kwargs.items() if k != "maneuver"}, sort_keys=True, default=str), man)
    if key not in cache:
        cache[key] = _check_env(env_id, {**kwargs, "maneuver": man}, "")
    return cache[key]


def _ratio(settle, bound):
    if not (math.isfinite(bound) and bound > 0):
        return math.nan
    return settle / bound


def evaluate_controllers(env_id, controllers, user_kwargs, episodes, seed, progress):
    """Run every controller on the same episodes, on ``--env-kwargs`` plus the options it needs
    (:mod:`scole_gym.comparison`, the path of a training run's final table too); returns
    ``[{label, kind, env_kwargs, bounds, result, base}]``."""
    try:
        entries = plan([(label, obj) for label, _, obj in controllers], user_kwargs, source="--env-kwargs")
    except ValueError as exc:  # a key set to another value than a controller needs
        raise UserError(str(exc)) from None
    # validate every env (and compute the bounds, cached per configuration) before the long runs
    if progress:
        print("computing the lower bounds ...", file=sys.stderr, flush=True)
    bounds = [_check_env(env_id, e.env_kwargs, e.label) for e in entries]
    episode_bounds = {}
    out = []
    for (label, kind, obj), e, bnd in zip(controllers, entries, bounds):
        bars = [] if progress else None
        if progress:
            print(f"building {label} ...", file=sys.stderr, flush=True)
        try:
            res = run_plan([e], env_id, episodes, seed, wrap=lambda e: _factory(e.label, e.controller, bars, episodes))[0][1]
        except _BuildError as exc:
            raise UserError(str(exc)) from None
        finally:
            for bar in bars or ():
                bar.close()
        # on a maneuver distribution every episode is compared with its own maneuver's bound
        per_episode = ([_episode_bounds(env_id, e.env_kwargs, ep["maneuver"], episode_bounds) for ep in res.episodes]
                       if bnd["distribution"] else [bnd] * len(res.episodes))
        for ep, b in zip(res.episodes, per_episode):
            ep["settling_over_flexible_bound"] = _ratio(float(ep["settling_time_s"]), float(b["flexible_min_time_s"]))
        # the mean of the episodes' ratios (for one maneuver: the mean settling time over its bound)
        res.summary["settling_over_flexible_bound"] = float(np.mean([ep["settling_over_flexible_bound"] for ep in res.episodes]))
        base = (getattr(obj, "residual", None) or {}).get("base") if kind == "agent" else None
        out.append({"label": label, "kind": kind, "env_kwargs": e.env_kwargs, "bounds": bnd, "episode_bounds": per_episode,
                    "result": res, "base": base})
    return out


def paired_comparisons(runs):
    """``[(agent label, base label, paired_settling result)]``: every residual agent among ``runs``
    whose base controller (``agent.residual["base"]``) was flown too, on the same seeds."""
    baselines = {r["label"]: r for r in runs if r["kind"] == "baseline"}
    out = []
    for r in runs:
        base = r.get("base")
        if r["kind"] == "agent" and base in baselines:
            out.append((r["label"], base, paired_settling(r["result"].episodes, baselines[base]["result"].episodes)))
    return out


def paired_text(runs):
    """The verdict lines of :func:`paired_comparisons` (one per agent), or ``""``."""
    pairs = paired_comparisons(runs)
    return "\n".join(f"- {paired_verdict(a, b, cmp)}" for a, b, cmp in pairs)


# ---------------------------------------------------------------------------------------------
# reports
# ---------------------------------------------------------------------------------------------
def _fmt(fmt, value):
    return format_number(float(value), fmt)


def markdown_table(runs):
    rows = [[r["label"]] + [_fmt(fmt, r["result"].summary[key]) for _, key, fmt in TABLE_COLUMNS] for r in runs]
    return reporting.markdown_table(["controller"] + [c[0] for c in TABLE_COLUMNS], rows, numeric_from=1)


def _bounds_key(b):
    return tuple(b[k] for k in ("rigid_min_time_s", "flexible_min_time_s", "rigid_min_time_shuttle_s", "dt", "actuators", "n_modes",
                                "max_time_s"))


def _maneuver_text(man):
    """A preset's name, or ``"<angle> deg about [x, y, z]"`` of an ``(axis, angle_deg)`` pair (an
    episode record's) or of one env's ``info["maneuver"]``."""
    if isinstance(man, str):
        return man
    if isinstance(man, dict):
        man = pair_of_info(man)
    return f"{float(man[1]):g} deg about [{', '.join(f'{float(a):.4f}' for a in man[0])}]"


def _distribution_bounds_text(rs):
    """The lines of a maneuver distribution's bounds: their range over the episodes flown."""
    b = rs[0]["bounds"]
    who = "" if len(rs) == 1 else f" (for {', '.join(r['label'] for r in rs)})"
    eps = [eb for r in rs for eb in r["episode_bounds"]]
    flex = np.array([eb["flexible_min_time_s"] for eb in eps], dtype=float)
    rigid = np.array([eb["rigid_min_time_s"] for eb in eps], dtype=float)
    return [
        f"Lower bounds{who}: a maneuver distribution of "
        f"{'a fresh maneuver per episode' if b.get('continuous') else str(b['n_maneuvers']) + ' maneuvers'}, each episode against its own "
        f"maneuver's bounds (results.csv: maneuver, flexible_min_time_s); actuators {b['actuators']!r}, control interval "
        f"{b['dt']:g} s, {b['n_modes']} modes, record {b['max_time_s']:g} s ({b['max_steps']} steps):",
        "",
        f"- rigid time-optimal over the episodes: {_fmt('{:.3f}', rigid.min())} to {_fmt('{:.3f}', rigid.max())} s "
        f"(mean {_fmt('{:.3f}', rigid.mean())} s)",
        f"- flexible time-optimal over the episodes: {_fmt('{:.3f}', flex.min())} to {_fmt('{:.3f}', flex.max())} s "
        f"(mean {_fmt('{:.3f}', flex.mean())} s); the table's ratio is the mean of the episodes' ratios",
        "",
    ]


def bounds_text(runs):
    groups = {}
    for r in runs:
        groups.setdefault(_bounds_key(r["bounds"]), []).append(r)
    lines = []
    for rs in groups.values():
        b = rs[0]["bounds"]
        if b.get("distribution", b["n_maneuvers"] > 1):
            lines += _distribution_bounds_text(rs)
            continue
        who = "" if len(groups) == 1 else f" (for {', '.join(r['label'] for r in rs)})"
        man = _maneuver_text(b["maneuver"])
        lines.append(
            f"Lower bounds{who}: maneuver {man}, actuators {b['actuators']!r}, control interval {b['dt']:g} s, "
            f"{b['n_modes']} modes, record {b['max_time_s']:g} s ({b['max_steps']} steps):"
        )
        lines.append("")
        lines.append(f"- rigid time-optimal, same actuators: **{_fmt('{:.3f}', b['rigid_min_time_s'])} s**")
        flex_note = "" if b.get("attitude_controllable", True) else " (these actuators cannot turn the attitude: not a physical bound)"
        lines.append(
            f"- flexible time-optimal, same actuators (perturbation model, every state at rest at the target): "
            f"**{_fmt('{:.3f}', b['flexible_min_time_s'])} s**{flex_note}"
        )
        lines.append(
            f"- rigid, shuttle moments only (bang-bang eigen-axis slew): {_fmt('{:.3f}', b['rigid_min_time_shuttle_s'])} s "
            f"on the control grid ({_fmt('{:.3f}', b['rigid_min_time_shuttle_continuous_s'])} s continuous)"
        )
        lines.append("")
    return "\n".join(lines)


def markdown_report(env_id, runs, user_kwargs, episodes, seed):
    lines = [f"# SCOLE evaluation: {env_id}", ""]
    seeds = f"seed {seed}" if episodes == 1 else f"seeds {seed}..{seed + episodes - 1}"
    lines.append(f"{episodes} episode(s) per controller ({seeds}); --env-kwargs {json.dumps(user_kwargs, sort_keys=True)}; "
                 "fixed-length records (terminate_on_settle=False); tolerance 0.02 deg.")
    lines.append("")
    lines.append(bounds_text(runs))
    lines.append(markdown_table(runs))
    lines.append("")
    paired = paired_text(runs)
    if paired:
        lines += ["Each agent against its base controller, episode by episode:", "", paired, "",
                  f"Rule: {PAIRED_RULE}.", ""]
    lines.append("Means over the episodes (an unsettled episode makes the mean settling time inf). "
                 "Settling time: the first time after which the pointing error stays <= 0.02 deg to the end of the record. "
                 "Peak pointing error after slew: from the end of the bang-bang reference maneuver on "
                 f"({_duration_text(runs[0]['bounds'])}), for every controller. "
                 "Control effort: sum over the 5 actuators of |command| / limit integrated over time (s of full authority).")
    lines.append("")
    lines.append("Env options per controller:")
    lines.append("")
    for r in runs:
        lines.append(f"- {r['label']}: {json.dumps(r['env_kwargs'], sort_keys=True, default=str)}")
    lines.append("")
    return "\n".join(lines)


def _duration_text(b):
    if b.get("distribution", b["n_maneuvers"] > 1):
        return "each episode's own maneuver"
    return f"{b['bang_bang_duration_s']:.3f} s"


def _csv_value(v):
    if isinstance(v, (bool, np.bool_)):
        return int(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


def write_csv(path, env_id, runs):
    rows = []
    for r in runs:
        for i, (ep, b) in enumerate(zip(r["result"].episodes, r["episode_bounds"])):
            row = [r["label"], i, ep["seed"], _maneuver_text(ep["maneuver"])]
            row += [_csv_value(ep[k]) for k in CSV_METRICS]
            row += [_csv_value(float(b[k])) for k in CSV_BOUNDS]
            row += [env_id, json.dumps(r["env_kwargs"], sort_keys=True, default=str)]
            rows.append(row)
    reporting.write_csv(path, CSV_COLUMNS, rows)


def write_plots(out_dir, env_id, runs):
    """The three figures (first episode of every controller, :mod:`scole_gym.plots`); returns the
    paths written, or [] without matplotlib."""
    from scole_gym.plots import plot_commands, plot_trace, pyplot

    if pyplot() is None:
        print("matplotlib not installed (pip install -e '.[plot]'): no plots written", file=sys.stderr)
        return []
    title = env_id.split("/")[-1]
    rows = [(r["label"], r["result"]) for r in runs]
    path = functools.partial(os.path.join, out_dir)
    return [
        plot_trace(rows, path("pointing_error.png"), "pointing_error_deg", "pointing error (deg)",
                   title=f"{title}: pointing error (first episode)", tolerance_deg=TOLERANCE_DEG),
        plot_trace(rows, path("elastic_energy.png"), "elastic_energy_j", "elastic energy (J)", floor=1e-12,
                   title=f"{title}: elastic energy (first episode)"),
        plot_commands(rows, path("commands.png"), runs[-1]["bounds"]["u_max"],
                      title=f"{title}: total commands / limits (first episode)"),
    ]


# ---------------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------------
def run(argv=None):
    """Parse ``argv``, evaluate, write the reports; returns 0.  User errors: ``SystemExit(2)``
    with the message on stderr (``parser.error``)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        try:
            check_int("--episodes", args.episodes, 1)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        env_id = resolve_env_id(args.env)
        user_kwargs = parse_env_kwargs(args.env_kwargs)
        controllers = resolve_controllers(args.controllers)
        runs = evaluate_controllers(env_id, controllers, user_kwargs, args.episodes, args.seed, not args.no_progress)
    except UserError as exc:
        parser.error(str(exc))
    os.makedirs(args.out, exist_ok=True)
    report = markdown_report(env_id, runs, user_kwargs, args.episodes, args.seed)
    with open(os.path.join(args.out, "results.md"), "w") as fh:
        fh.write(report)
    write_csv(os.path.join(args.out, "results.csv"), env_id, runs)
    plots = write_plots(args.out, env_id, runs)
    print(bounds_text(runs))
    print(markdown_table(runs))
    paired = paired_text(runs)
    if paired:
        print("\n" + paired)
    written = ["results.md", "results.csv"] + [os.path.basename(p) for p in plots]
    print(f"\nwrote {', '.join(written)} to {args.out}")
    return 0


def main(argv=None):
    return run(argv)


if __name__ == "__main__":
    raise SystemExit(main())
