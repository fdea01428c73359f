"""The student: an SB3 policy fitted to the planner's demonstrations (:mod:`agents.teacher`), to
fly any slew of a maneuver distribution itself (``reference="none"``, the target and the time in
its observation), then fine-tuned by PPO (``train.py``, the ``student`` key).

The policy is :class:`agents.policies.LinearMlpPolicy` (an MLP beside a linear path) or SB3's
``MlpPolicy``.  With ``base: lqr`` (the default) the linear path is a stabilizing regulator: LQR
on reference ``"none"``, built for each maneuver of the teacher's library and fitted by least
squares on the teacher's states (:func:`agents.policies.clone_linear`, one gain and an affine
term of the target and the time for the whole distribution); it alone flies every slew, slowly
(as slowly as LQR built for each maneuver: neither settles most slews within the orbit's 76 s
record, docs/training.md "The student").
The MLP is then fitted by behaviour cloning to what the teacher adds to it: the action mean is
``lin(obs) + mlp(obs)``, trained with the linear path held fixed, so that a poor fit of the
time-optimal feed-forward is still corrected by the regulator near the band while a good fit
flies as the teacher does.  With ``base: null`` the whole actor is fitted (a plain clone).

The loss knows that the action is clipped to the limits: where the teacher's command is
saturated (``|a| >= SATURATED``) any mean beyond the limit in its direction is exact
(``relu(1 - sign(a) m)^2``), elsewhere ``(m - a)^2``.  Adam, minibatches drawn by a torch
``Generator`` of the seed, float64 inside (the policy is returned in float32, as SB3 uses it).

DAgger (Ross et al. 2011; ``dagger: {rounds, maneuvers, epochs}``): each round flies the student
on ``maneuvers`` of the library (deterministic, until it diverges or the record ends; round r
from the initial state of seed r: round 0 nominal, the others randomized as the teacher's
episodes), labels every state it visits with TimeOptimal's action there (its plan and feedback,
built once for each maneuver and kept over the rounds), adds them to the data and trains
``epochs`` more epochs on the aggregate.  A maneuver whose dataset teacher is TrackingLQR is not
drawn (its labels would need the bang-bang reference's coordinates).

    from agents.student import check_student, fit_student, teacher_spec
    spec = teacher_spec(student, "scole_gym/OrbitSlew-v0", env_kwargs)
    report = fit_student(model.policy, student, spec, seed=0)
"""

from __future__ import annotations

import copy
import math

import numpy as np

from scole_gym.validation import check_number, check_whole, fail

__all__ = ["DEFAULTS", "SATURATED", "StudentReport", "check_student", "fit_student", "student_loss", "teacher_spec", "train_epochs"]

#: a teacher's command at least this far out (of the limit 1) is saturated: the loss asks only
#: that the student's mean be beyond the limit in its direction
SATURATED = 0.999
#: the keys of ``student`` and their defaults
DEFAULTS = {
    "teacher": {},
    "root": "data/teacher",
    "workers": 1,
    "base": "lqr",
    "epochs": 30,
    "batch_size": 4096,
    "learning_rate": 1.0e-3,
    "dagger": {"rounds": 0, "maneuvers": 16, "epochs": 5},
}
#: the teacher's own keys (the others of :class:`agents.teacher.TeacherSpec` are the env's)
TEACHER_KEYS = ("episodes", "initial", "teachers")
#: TeacherSpec fields taken from the env (``env_kwargs``), with where they come from
FROM_ENV = {"config": "the env id", "dynamics": "env_kwargs.dynamics", "n_modes": "env_kwargs.n_modes",
            "control_dt": "env_kwargs.control_dt", "angle_deg": "env_kwargs.maneuver", "n_maneuvers": "env_kwargs.maneuver (n)",
            "seed": "env_kwargs.maneuver (seed)"}
DAGGER_KEYS = ("rounds", "maneuvers", "epochs")
BASES = ("lqr", None)
#: env options the teacher's data does not follow: a student env must leave them at their defaults
_FIXED_ENV_OPTIONS = ("observation", "actuators", "max_time_s", "observe_target", "model_overrides")


def check_student(hp, algo, source="hyperparameters"):
    """The ``student`` key of the set ``hp`` (in place): None, or a mapping of :data:`DEFAULTS`'
    keys, filled and checked; a student needs PPO with ``LinearMlpPolicy`` (``base: lqr``) or
    ``MlpPolicy`` (``base: null``), a pure policy at full authority on the asinh observation
    (the default transform's), no ``clone`` and no observation normalization."""
    st = hp.get("student")
    if st is None:
        hp["student"] = None
        return None
    if not isinstance(st, dict):
        fail("student", st, "a mapping with keys " + str(list(DEFAULTS)) + " or null", where=source)
    bad = sorted(set(st) - set(DEFAULTS))
    if bad:
        raise ValueError(f"{source}: unknown student key(s) {bad}; allowed: {list(DEFAULTS)}")
    out = {**copy.deepcopy(DEFAULTS), **copy.deepcopy(st)}
    out["teacher"] = _check_teacher(out["teacher"], source)
    if out["base"] not in BASES:
        fail("student.base", out["base"], "'lqr' (the linear path a regulator, the MLP the rest) or null (the whole actor)",
             where=source)
    if not isinstance(out["root"], str) or not out["root"]:
        fail("student.root", out["root"], "a directory (the teacher datasets' root)", where=source)
    out["workers"] = check_whole("student.workers", out["workers"], 1, where=source)
    out["epochs"] = check_whole("student.epochs", out["epochs"], 0, where=source)
    out["batch_size"] = check_whole("student.batch_size", out["batch_size"], 1, where=source)
    out["learning_rate"] = check_number("student.learning_rate", out["learning_rate"], 0, lo_open=True, where=source)
    out["dagger"] = _check_dagger(out["dagger"], source)
    _check_student_set(hp, algo, out, source)
    hp["student"] = out
    return out


def _check_teacher(teacher, source):
    """The student's ``teacher`` keys (a mapping of :data:`TEACHER_KEYS`), checked by
    :class:`agents.teacher.TeacherSpec`'s own checks."""
    teacher = teacher if teacher is not None else {}
    if not isinstance(teacher, dict):
        fail("student.teacher", teacher, f"a mapping with keys {list(TEACHER_KEYS)}", where=source)
    derived = sorted(set(teacher) & set(FROM_ENV))
    if derived:
        raise ValueError(f"{source}: student.teacher key(s) {derived} are not allowed: the teacher's "
                         + ", ".join(f"{k} is {FROM_ENV[k]}" for k in derived) + f"; allowed: {list(TEACHER_KEYS)}")
    bad = sorted(set(teacher) - set(TEACHER_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown student.teacher key(s) {bad}; allowed: {list(TEACHER_KEYS)}")
    if "teachers" in teacher and isinstance(teacher["teachers"], tuple):
        teacher["teachers"] = list(teacher["teachers"])  # (a list: the set is saved as YAML)
    try:  # the teacher's own checks (TeacherSpec's), on a spec of the defaults and these keys
        from .teacher import TeacherSpec

        TeacherSpec(**_spec_keys(teacher))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: student.teacher: {exc}") from None
    return teacher


def _check_dagger(dag, source):
    """The student's ``dagger`` keys (:data:`DAGGER_KEYS`), filled from the defaults."""
    dag = dag if dag is not None else {"rounds": 0}
    if not isinstance(dag, dict):
        fail("student.dagger", dag, f"a mapping with keys {list(DAGGER_KEYS)}", where=source)
    bad = sorted(set(dag) - set(DAGGER_KEYS))
    if bad:
        raise ValueError(f"{source}: unknown student.dagger key(s) {bad}; allowed: {list(DAGGER_KEYS)}")
    dag = {**DEFAULTS["dagger"], **dag}
    dag["rounds"] = check_whole("student.dagger.rounds", dag["rounds"], 0, where=source)
    dag["maneuvers"] = check_whole("student.dagger.maneuvers", dag["maneuvers"], 1, where=source)
    dag["epochs"] = check_whole("student.dagger.epochs", dag["epochs"], 0, where=source)
    return dag


def _check_student_set(hp, algo, out, source):
    """What a student needs of the rest of the set: PPO with its policy, no clone, a pure policy
    at full authority on the asinh observation, no observation normalization."""
    policy = hp.get("policy")
    need = "LinearMlpPolicy" if out["base"] else "MlpPolicy or LinearMlpPolicy"
    if algo != "ppo" or policy not in (("LinearMlpPolicy",) if out["base"] else ("LinearMlpPolicy", "MlpPolicy")):
        raise ValueError(f"{source}: student (base {out['base']!r}) needs algo ppo with policy: {need}; got {algo} with policy {policy!r}")
    if hp.get("clone"):
        raise ValueError(f"{source}: student and clone={hp['clone']!r} are not allowed together; allowed: clone: null "
                         "(the student's base sets the linear path)")
    res = hp["residual"]
    if res["base"] is not None or not np.all(np.asarray(res["scale"], float) == 1.0):
        raise ValueError(f"{source}: student needs a pure policy at full authority (residual base null, scale 1); "
                         f"got base {res['base']!r}, scale {res['scale']!r}")
    from .wrappers import DEFAULT_OBSERVATION_TRANSFORM

    if hp["observation_transform"] != DEFAULT_OBSERVATION_TRANSFORM:
        raise ValueError(f"{source}: student needs observation_transform: {DEFAULT_OBSERVATION_TRANSFORM} (the teacher's data is "
                         f"the asinh observation); got {hp['observation_transform']!r}")
    if hp["normalize"] and hp["normalize"].get("norm_obs"):
        raise ValueError(f"{source}: student needs normalize.norm_obs: false (the policy is fitted on the asinh observation); "
                         f"got normalize={hp['normalize']!r}")
    for key, none in (("past_actions", 0), ("frame_stack", 1)):
        if hp.get(key, none) != none:
            raise ValueError(f"{source}: student and {key}={hp[key]!r} are not allowed together; allowed: {key}: {none} "
                             "(the teacher's data is one asinh observation, and the student is fitted on it)")


def teacher_spec(student, env_id, env_kwargs):
    """The :class:`agents.teacher.TeacherSpec` of a checked ``student`` for the training env:
    the env's library (``maneuver: {axis: random, angle_deg, n, seed}``), dynamics, modes and
    control interval, the student's ``teacher`` keys; ``ValueError`` naming what does not fit
    (reference ``"none"``, a library drawn on a random axis, the options the data cannot follow
    at their defaults)."""
    from .hyperparams import resolve_env_id
    from .teacher import ENV_IDS, TeacherSpec

    env_id = resolve_env_id(env_id)
    config = {v: k for k, v in ENV_IDS.items()}.get(env_id)
    if config is None:
        fail("env", env_id, list(ENV_IDS.values()), where="student")
    kw = dict(env_kwargs or {})
    if kw.get("reference") != "none":
        fail("env_kwargs.reference", kw.get("reference"), "'none' (the student flies the whole slew itself)", where="student")
    man = kw.get("maneuver")
    if not (isinstance(man, dict) and man.get("axis") == "random" and isinstance(man.get("n"), int)
            and isinstance(man.get("angle_deg"), (list, tuple)) and len(man["angle_deg"]) == 2):
        fail("env_kwargs.maneuver", man, "a library of the distribution, {axis: random, angle_deg: [lo, hi], n: N, seed: S} "
             "(the teacher's maneuvers are the library's)", where="student")
    fixed = sorted(k for k in _FIXED_ENV_OPTIONS if k in kw)
    if fixed:
        raise ValueError(f"student: env_kwargs sets {fixed}, which the teacher's data does not follow; allowed: leave them out")
    return TeacherSpec(config=config, dynamics=kw.get("dynamics", "perturbation"), angle_deg=tuple(man["angle_deg"]),
                       n_maneuvers=int(man["n"]), seed=int(man.get("seed", 0)), n_modes=int(kw.get("n_modes", 10)),
                       control_dt=kw.get("control_dt"), **_spec_keys(student["teacher"]))


def _spec_keys(teacher):
    """The student's ``teacher`` keys as :class:`agents.teacher.TeacherSpec` takes them."""
    out = dict(teacher)
    if isinstance(out.get("teachers"), list):
        out["teachers"] = tuple(out["teachers"])
    return out


class StudentReport(dict):
    """What :func:`fit_student` did: ``base_r2`` (the linear path's R^2 per actuator, or None),
    ``losses`` (one per epoch, the clone's then each DAgger round's), ``dagger`` (per round:
    states visited, mean steps flown), ``n_samples`` (the aggregate's size), ``cpu_s``."""

    def summary(self):
        parts = [f"{self['n_samples']:,} samples"]
        if self.get("base_r2") is not None:
            parts.append("linear path LQR (R^2 " + ", ".join(f"{v:.4f}" for v in self["base_r2"]) + ")")
        if self["losses"]:
            parts.append(f"loss {self['losses'][0]:.4g} -> {self['losses'][-1]:.4g} over {len(self['losses'])} epochs")
        for i, d in enumerate(self["dagger"]):
            parts.append(f"DAgger round {i + 1}: {d['states']:,} states, {d['mean_steps']:.0f} steps a flight")
        return "; ".join(parts) + f"; {self['cpu_s']:.0f} CPU s"


def student_loss(mean, target, saturated=SATURATED):
    """The behaviour-cloning loss of action means ``mean`` against the teacher's ``target``
    (torch tensors (n, n_act)): ``(m - a)^2`` where ``|a| < saturated``, ``relu(1 - sign(a) m)^2``
    where the teacher is saturated (any mean beyond the limit in its direction is exact, since
    the action is clipped); the mean over every entry."""
    import torch as th

    sat = th.abs(target) >= saturated
    err = th.where(sat, th.relu(1.0 - th.sign(target) * mean), mean - target)
    return th.mean(err**2)


def _actor_mean(policy, obs):
    """The policy's action mean (before the clip to the limits) of a tensor of observations (a
    Box observation: SB3's preprocessing, a cast to float32, left out so that float64 stays)."""
    features = policy.pi_features_extractor(obs)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _base_labels(spec, maneuvers, obs_per_maneuver, base):
    """The base controller's actions on each maneuver's states (built for that fixed maneuver)."""
    from baselines import make_baseline

    from .teacher import fixed_env

    out = []
    from scole_gym.wrappers import linear_preimage, unscaled_entries

    for m, X in zip(maneuvers, obs_per_maneuver):
        env = fixed_env(spec, m, "none")
        env.reset(seed=0)
        ctl = make_baseline(base, env)
        # X is the student's (asinh): the controller reads the linear units that gave it
        out.append(ctl.predict(linear_preimage(X, unscaled_entries(env)))[0])
        env.close()
    return out


def _fit_linear_base(policy, spec, data, base):
    """Fit the linear path to ``base`` on the teacher's states, per maneuver's controller."""
    from .policies import LinearMlpPolicy, clone_linear

    if not isinstance(policy, LinearMlpPolicy):
        raise ValueError(f"student base {base!r} needs a LinearMlpPolicy; got {type(policy).__name__}")
    n = len(data.maneuvers)
    per = data.obs.reshape(n, -1, data.obs.shape[-1])
    labels = _base_labels(spec, data.maneuvers, per, base)
    return clone_linear(policy, data.obs, np.concatenate(labels))


def train_epochs(params, predict, loss_fn, X, Y, epochs, batch_size, lr, gen, bar=None):
    """Minibatch Adam on ``params``: ``epochs`` passes over ``(X, Y)`` in an order drawn by the
    torch ``Generator`` ``gen``, each minibatch's loss ``loss_fn(predict(x), y)``; the mean loss of
    each epoch (``bar``: a tqdm bar advanced once an epoch).  The student's fit, and the plain
    clone of ``benchmarks/clone_student.py``."""
    import torch as th

    opt = th.optim.Adam(params, lr=lr)
    losses = []
    for _ in range(epochs):
        perm = th.randperm(len(X), generator=gen)
        total = 0.0
        for i in range(0, len(X), batch_size):
            idx = perm[i : i + batch_size]
            loss = loss_fn(predict(X[idx]), Y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / max(len(X), 1))
        if bar is not None:
            bar.update()
            bar.set_postfix(loss=f"{losses[-1]:.4g}")
    return losses


def _train(policy, params, X, Y, epochs, batch_size, lr, gen, bar=None):
    return train_epochs(params, lambda x: _actor_mean(policy, x), student_loss, X, Y, epochs, batch_size, lr, gen, bar)


def _trainable(policy, base):
    """The parameters the fit trains: the MLP's and its output columns (``base``: the linear
    path's columns and the bias held fixed by a gradient mask), or the whole actor."""
    import torch as th

    net = policy.action_net
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(net.parameters())
    if not policy.share_features_extractor:
        params += list(policy.pi_features_extractor.parameters())
    hooks = []
    if base is not None:
        n_lin = policy.mlp_extractor.n_linear
        mask = th.ones_like(net.weight)
        mask[:, :n_lin] = 0.0
        hooks.append(net.weight.register_hook(lambda g: g * mask.to(g.dtype)))
        hooks.append(net.bias.register_hook(lambda g: th.zeros_like(g)))
    return params, hooks


def _fly_and_label(policy, spec, maneuver, teacher, seed):
    """The states the student visits on ``maneuver`` from the initial state of ``seed`` (until it
    diverges or the record ends) and ``teacher``'s actions there; the steps flown."""
    from .teacher import fixed_env, student_observation

    extra = None if seed == 0 else {"randomize": {"initial": spec.initial}}
    env = fixed_env(spec, maneuver, "none", extra)
    obs, _ = env.reset(seed=seed)
    if hasattr(teacher, "reset"):
        teacher.reset()
    X, A = [], []
    for _ in range(env.unwrapped.max_episode_steps):
        label, _ = teacher.predict(obs)  # (the env's own observation, linear units)
        seen = student_observation(obs, env)
        X.append(seen)
        A.append(np.clip(label, -1.0, 1.0))
        act, _ = policy.predict(seen, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(act)
        if terminated or truncated:
            break
    env.close()
    return np.array(X, np.float32), np.array(A, np.float32)


def _dagger_round(policy, spec, data, picks, teachers, r, progress):
    """DAgger round ``r``: the student (float32, as SB3 flies it) on the maneuvers ``picks`` of
    the dataset from the initial state of seed ``r``, every state it visits labelled by
    TimeOptimal built for the maneuver (kept in ``teachers`` over the rounds); the states and
    labels, stacked."""
    import torch as th
    from baselines import make_baseline
    from tqdm.auto import tqdm

    from . import teacher as T

    Xs, As = [], []
    policy.to(th.float32)
    for j in tqdm(picks, desc=f"DAgger round {r + 1}", unit="maneuver", disable=not progress, leave=False):
        if j not in teachers:
            env = T.fixed_env(spec, data.maneuvers[j], "none")
            env.reset(seed=0)
            teachers[j] = make_baseline("time-optimal", env)
        x, a = _fly_and_label(policy, spec, data.maneuvers[j], teachers[j], r)
        Xs.append(x)
        As.append(a)
    policy.to(th.float64)
    return np.concatenate(Xs), np.concatenate(As)


def fit_student(policy, student, spec, seed=0, data=None, progress=True, verbose=0):
    """Fit ``policy`` (an SB3 ``ActorCriticPolicy``: :class:`agents.policies.LinearMlpPolicy`
    with ``base``, or any with ``base: null``) to the teacher's dataset of ``spec`` (made first
    where missing, under ``student["root"]`` with ``student["workers"]`` processes; ``data``: a
    loaded :class:`agents.teacher.TeacherData` instead), then ``student["dagger"]["rounds"]``
    DAgger rounds; in place.  ``student`` is a checked mapping (:func:`check_student`).
    Returns a :class:`StudentReport`."""
    import time

    import torch as th
    from tqdm.auto import tqdm

    from . import teacher as T

    t0 = time.process_time()
    if data is None:
        data = T.load(spec, root=student["root"], workers=student["workers"], progress=progress)
    elif data.spec != spec:
        raise ValueError(f"the data's spec {data.spec} is not the student's {spec}")
    base = student["base"]
    r2 = _fit_linear_base(policy, spec, data, base) if base is not None else None
    gen = th.Generator().manual_seed(int(seed))
    rng = np.random.default_rng(int(seed))
    obs, act = data.obs, data.act
    policy.to(th.float64)
    params, hooks = _trainable(policy, base)
    policy.set_training_mode(False)
    dag = student["dagger"]
    losses, rounds = [], []
    total = student["epochs"] + dag["rounds"] * dag["epochs"]
    bar = tqdm(total=total, desc="student epochs", unit="epoch", disable=not progress)
    try:
        X, Y = th.as_tensor(obs, dtype=th.float64), th.as_tensor(act, dtype=th.float64)
        losses += _train(policy, params, X, Y, student["epochs"], student["batch_size"], student["learning_rate"], gen, bar)
        teachers = {}
        eligible = [j for j, t in enumerate(data.teacher) if t == "time-optimal"]
        if dag["rounds"] and not eligible:
            raise ValueError("DAgger needs maneuvers whose teacher is time-optimal; the dataset has none")
        for r in range(dag["rounds"]):
            picks = rng.choice(eligible, size=min(dag["maneuvers"], len(eligible)), replace=False)
            x, a = _dagger_round(policy, spec, data, picks, teachers, r, progress)
            rounds.append({"states": len(x), "mean_steps": len(x) / len(picks)})
            obs, act = np.concatenate([obs, x]), np.concatenate([act, a])
            X, Y = th.as_tensor(obs, dtype=th.float64), th.as_tensor(act, dtype=th.float64)
            losses += _train(policy, params, X, Y, dag["epochs"], student["batch_size"], student["learning_rate"], gen, bar)
            if verbose:
                print(f"DAgger round {r + 1}: {len(x):,} states on {len(picks)} maneuvers, aggregate {len(obs):,}"
                      + (f"; loss {losses[-1]:.4g}" if losses else ""))
    finally:
        bar.close()
        for h in hooks:
            h.remove()
        policy.to(th.float32)
    if not all(math.isfinite(v) for v in losses):
        raise ValueError(f"the student's fit diverged (losses {losses}); lower student.learning_rate")
    return StudentReport(base_r2=None if r2 is None else [float(v) for v in r2], losses=losses, dagger=rounds,
                         n_samples=int(len(obs)), cpu_s=time.process_time() - t0)

