"""Step 3 of a training run (:func:`agents.training.train_run`): the final evaluation of the saved
agent, its base and the other baselines (:func:`~agents.final_evaluation.final_evaluation_plan`,
as ``python evaluate.py`` runs it on the run directory), on each dynamics of the final table,
and the report (:func:`~agents.final_evaluation.report`): ``evaluation.md`` /
``evaluation.csv``, the paired comparison with the base
(:func:`~agents.final_evaluation.paired_lines`) and the plots.  Imported from
:mod:`agents.training` too.
"""

from __future__ import annotations

import json
import os

from scole_gym.validation import UserError

from .config import thawed
from .training_options import CONTROLLER_OPTIONS, FINAL_DYNAMICS, FINAL_EPISODES, FINAL_SEED, final_dynamics


def _final_controllers(r, label):
    """``([(label, agent)], [path])``: the saved agent, and the best-evaluated one when it differs."""
    from .inference import load

    agent = load(r.out)
    controllers, paths = [(label, agent)], [r.out]
    if r.run.best.has_model():
        best = load(r.run.best.path)
        if best.num_timesteps != agent.num_timesteps:
            controllers.append((f"{label} (best evaluation, {best.num_timesteps} steps)", best))
            paths.append(r.run.best.path)
    return controllers, paths


def final_evaluation_plan(r, with_baselines=True, episodes=None, dynamics=None):
    """The final evaluation, as ``python evaluate.py`` runs it on the run directory: a dict with
    the ``controllers`` (``[(label, agent)]``: the saved agent, and the best-evaluated one when it
    differs), the ``baselines`` (the agent's residual base first, beside it), its ``base`` (None
    for a pure agent or without baselines), the common ``env_kwargs`` -- the training env's
    options, so its conditions (randomization, dynamics, ...), with the ``eval_env_kwargs``
    setting's over them (a record length, randomization or reward weights of its own), less the
    :data:`~agents.training_options.CONTROLLER_OPTIONS` that every controller sets for itself
    (a curriculum is no env option: nothing to leave out) -- ``episodes`` (``episodes``, else
    :data:`~agents.training_options.FINAL_EPISODES` or the YAML's ``eval.episodes`` if larger),
    ``seed`` (:data:`~agents.training_options.FINAL_SEED`, held out), the ``training_dynamics``
    and the ``blocks``, one per dynamics scored (``dynamics``, default
    :data:`~agents.training_options.FINAL_DYNAMICS`; the training one first,
    :func:`final_dynamics`): each a dict of its ``dynamics``, ``trained`` (whether it is the
    training one), its ``env_kwargs`` (the common ones with that ``dynamics``) and the
    equivalent ``command``."""
    import shlex

    from .report import BASELINE_NAMES

    cfg = r.config
    base = cfg.residual.base
    controllers, paths = _final_controllers(r, r.algo + (f" + {base}" if base else ""))
    baselines = ()
    if with_baselines:
        baselines = tuple(([base] if base else []) + [b for b in BASELINE_NAMES if b != base])
    # (every evaluation records to the time limit: terminate_on_settle is its own)
    # (the evaluations' own options over the training's: the eval_env_kwargs setting)
    flown = {**thawed(cfg.env_kwargs), **thawed(cfg.eval_env_kwargs or {})}
    common = {k: v for k, v in flown.items() if k not in CONTROLLER_OPTIONS and k != "terminate_on_settle"}
    episodes = int(max(FINAL_EPISODES, int(cfg.eval.episodes)) if episodes is None else episodes)
    trained_on = common.get("dynamics", FINAL_DYNAMICS[0])
    blocks = []
    for dyn in final_dynamics(trained_on, dynamics):
        kwargs = {**common, "dynamics": dyn}
        cmd = ["python", "evaluate.py", "--env", r.env_id, "--controllers", ",".join(list(baselines) + paths),
               "--episodes", str(episodes), "--seed", str(FINAL_SEED), "--env-kwargs", json.dumps(kwargs, sort_keys=True)]
        blocks.append({"dynamics": dyn, "trained": dyn == trained_on, "env_kwargs": kwargs, "command": shlex.join(cmd)})
    return {"controllers": controllers, "baselines": baselines, "base": base if with_baselines else None,
            "env_kwargs": common, "episodes": episodes, "seed": FINAL_SEED,
            "training_dynamics": trained_on, "blocks": blocks}


def paired_lines(rows, base):
    """``[(agent name, paired_settling result, verdict line)]``: each agent row (those before the
    baselines) against the row of its ``base`` controller, on the same episodes."""
    from scole_gym.reporting import paired_settling, paired_verdict

    by_name = {name: res for name, res, _ in rows}
    base_res = by_name.get(base) if base else None
    if base_res is None:
        return []
    out = []
    for name, res, _ in rows:
        if name == base:
            break
        if res is not None:
            cmp = paired_settling(res.episodes, base_res.episodes)
            out.append((name, cmp, paired_verdict(name, base, cmp)))
    return out


def _dynamics_name(block):
    return f"{block['dynamics']}{' (trained on)' if block['trained'] else ''}"


def _table_header(r, plan):
    n, seed = plan["episodes"], plan["seed"]
    seeds = f"seed {seed}" if n == 1 else f"seeds {seed}..{seed + n - 1}"
    scored = [b["dynamics"] for b in plan["blocks"]]
    if len(scored) > 1:
        on = f"both dynamics ({', '.join(_dynamics_name(b) for b in plan['blocks'])})"
    else:
        on = f"the {scored[0]} dynamics only{' (trained on)' if plan['blocks'][0]['trained'] else ''}"
    title = (f"{r.algo.upper()} agent ({r.model.num_timesteps} steps){'' if not r.options.baselines else ' vs baselines'} on "
             f"{r.env_id}, {on}, {n} episode(s) per controller per dynamics ({seeds})")
    others = {k: v for k, v in plan["env_kwargs"].items() if k != "dynamics"}
    own = json.dumps(thawed(r.config.eval_env_kwargs or {}), sort_keys=True)
    # (with eval_env_kwargs the evaluation's distribution is not the training's: the opening says so)
    where = f"the evaluation options {own} (eval_env_kwargs) over the training's" if r.config.eval_env_kwargs else \
        "the distribution the agent trained for"
    text = (f"Final evaluation on {where} (trained on the {plan['training_dynamics']} dynamics), "
            f"on each dynamics of {', '.join(scored)}: {n} held-out episode(s) ({seeds}; the periodic evaluations of "
            f"eval_log.csv, which pick best/, use {r.config.eval.episodes} episode(s) from seed {r.config.eval.seed} on, "
            f"on the training dynamics), fixed-length records (terminate_on_settle=False), every controller on the training "
            f"env's options {json.dumps(others, sort_keys=True)} with the dynamics of its block, plus the options it needs.")
    if r.config.eval_env_kwargs:
        text = text.replace("on the training env's options", f"on the training env's options with the run's eval_env_kwargs {own} "
                                                            "over them,", 1)
    return f"**{title}**\n\n{text}"


def _block_text(block, rows):
    lines = [f"### dynamics: {_dynamics_name(block)}", "",
             f"The same as `{block['command']}`. Env options per controller:", ""]
    for name, res, _ in rows:
        if res is not None:
            opts = {k: v for k, v in res.env_kwargs.items() if k != "terminate_on_settle"}
            lines.append(f"- {name}: {json.dumps(opts, sort_keys=True, default=str)}")
    from .report import markdown_table

    return "\n".join(lines) + "\n\n" + markdown_table(rows, dynamics=block["dynamics"])


def _verdict(r, plan, scored):
    """The paired comparison with the base, one line per agent row and dynamics."""
    from scole_gym.reporting import PAIRED_RULE

    res = r.config.residual
    lines = [f"- {_dynamics_name(block)}: {line}" for block, _, pairs in scored for _, _, line in pairs]
    if lines:
        text = ("\n**Against its base, episode by episode, per dynamics:**\n\n" + "\n".join(lines)
                + f"\n\nRule: {PAIRED_RULE}.\n")
        if res.base_kwargs:
            text += (f"\n(The {plan['base']} row is the default {plan['base']}; the agent's base has the base_kwargs "
                     f"{json.dumps(res.base_kwargs, sort_keys=True)}.)\n")
        return text
    if res.base and not r.options.baselines:
        return f"\n(--no-baselines: its base, {res.base}, is not flown; no paired comparison.)\n"
    return ""


def _plots(r, scored):
    from .report import plot_learning_curve, plot_pointing

    flown = {block["dynamics"] for block, _, _ in scored}
    for dyn in FINAL_DYNAMICS:  # (a resumed run's plot of a dynamics not scored this time would mislead)
        if dyn not in flown and os.path.exists(r.run.pointing_plot_of(dyn)):
            os.unlink(r.run.pointing_plot_of(dyn))
    for block, rows, _ in scored:
        plot_pointing(rows, r.run.pointing_plot_of(block["dynamics"]),
                      title=f"{r.env_id} {r.config.env_kwargs.get('maneuver', '')}, dynamics {_dynamics_name(block)}")
    trained = [rows for block, rows, _ in scored if block["trained"]]  # eval_log.csv is on the training dynamics
    refs = {name: res.summary for name, res, _ in (trained[0][1:] if trained else [])
            if res is not None and name in ("tracking-lqr", "lqr")}
    plot_learning_curve(r.run.eval_log, r.run.learning_curve_plot, refs)


def report(r):
    """Step 3: the final evaluation of the saved agent, its base and the other baselines as
    :func:`final_evaluation_plan` describes it, on each of its dynamics (a block each: the
    command and the options above its table), written to ``evaluation.md`` / ``evaluation.csv``
    (its first column the dynamics of the row) with the paired comparison with the base on each
    dynamics (:func:`paired_lines`) below, and the plots (``pointing_error_<dynamics>.png``).
    Sets ``r.final``: ``[{"dynamics", "trained", "command", "rows", "paired"}]`` in the blocks'
    order, and ``r.paired`` the first block's pairs.  Returns ``(rows, table, agent)``: ``rows``
    of the first block (the training dynamics, unless ``final_dynamics`` leaves it out)."""
    from .report import compare, write_csv

    opts = r.options
    plan = final_evaluation_plan(r, with_baselines=opts.baselines, episodes=opts.final_episodes, dynamics=opts.final_dynamics)
    scored = []
    for block in plan["blocks"]:
        try:
            rows = compare(plan["controllers"], r.env_id, block["env_kwargs"], episodes=plan["episodes"], seed=plan["seed"],
                           baselines=plan["baselines"], progress=False)
        except ValueError as exc:
            raise UserError(f"the final evaluation cannot run on the {block['dynamics']} dynamics: {exc}")
        scored.append((block, rows, paired_lines(rows, plan["base"])))
    r.final = [{"dynamics": b["dynamics"], "trained": b["trained"], "command": b["command"], "rows": rows, "paired": pairs}
               for b, rows, pairs in scored]
    r.paired = scored[0][2]
    table = (_table_header(r, plan) + "\n\n" + "\n".join(_block_text(b, rows) for b, rows, _ in scored)
             + _verdict(r, plan, scored))
    with open(r.run.evaluation_md, "w") as f:
        f.write(table)
    write_csv([row for _, rows, _ in scored for row in rows], r.run.evaluation_csv,
              dynamics=[b["dynamics"] for b, rows, _ in scored for _ in rows])
    if opts.verbose:
        print(table)
    if opts.plots:
        _plots(r, scored)
    return scored[0][1], table, plan["controllers"][0][1]
