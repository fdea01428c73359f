"""The planner's demonstrations over a maneuver distribution: a teacher's dataset for a student
network that flies any slew itself (``reference="none"``, the target and the time in its
observation).

For each maneuver of a library drawn from the distribution (:class:`TeacherSpec`: the orbit's
any axis, 5-30 deg, by default), the best classical flight: TimeOptimal (reference ``"none"``, its
plan with LQR feedback about it) or TrackingLQR (the bang-bang reference with its feedback), the
one that settles first on the maneuver's nominal episode.  Its episodes -- the nominal one and
``episodes - 1`` from randomized initial deviations (``randomize={"initial": initial}``, off the
plan, where the teacher's feedback corrects) -- are recorded as the student sees them: the
observation of the fixed maneuver inside its distribution (``reference="none"``, with the
distribution's ``observe_target`` and record length, :func:`scole_gym.envs.maneuvers.distribution_interface`)
and the whole command over the limits as the action.  A TrackingLQR flight is flown on its own
reference (the same physics as the student's env: both models are linearized about the same
bang-bang trajectory): its states observed as the student observes them (:func:`observe_state`),
its command at each interval's start as the label (the reference's switches inside an interval
make the flight's own command piecewise there).

:func:`build` makes the dataset, one file per maneuver, in parallel worker processes, with a
progress bar; it is resumable (the files made are kept, a corrupt one is made again) and cached
under a key of what defines it (:meth:`TeacherSpec.key`): a changed option makes another
directory.  :func:`load` reads it::

    python -m agents.teacher --maneuvers 64 --dynamics perturbation --workers 2

Each file ``m0000.npz`` holds ``obs`` (episodes, steps, d) float32, ``act`` (episodes, steps,
n_act) float32, ``settling_time_s`` (episodes,), ``teacher`` and the maneuver; ``spec.json`` the
spec.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys

import numpy as np

__all__ = ["FORMAT_VERSION", "TEACHERS", "TeacherData", "TeacherSpec", "build", "fixed_env", "fly_teacher", "load",
           "observe_state", "record_settling_time", "student_observation"]

#: the files' format (a change of it makes every key new; 2: the settling times the evaluator's,
#: one step later than format 1's)
FORMAT_VERSION = 2
#: the classical controllers a maneuver's teacher is chosen from, each with its reference
TEACHERS = {"time-optimal": "none", "tracking-lqr": "bang-bang"}
ENV_IDS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
DEFAULT_ROOT = os.path.join("data", "teacher")


@dataclasses.dataclass(frozen=True)
class TeacherSpec:
    """What defines a teacher dataset (and its cache key).

    Args:
        config: ``"orbit"`` or ``"lab"``.
        dynamics: ``"perturbation"`` or ``"nonlinear"``.
        angle_deg: the distribution's angle range (deg), any axis.
        n_maneuvers: the library's size (its maneuvers: the distribution's ``{"n", "seed"}``).
        seed: the library's seed (one no evaluation uses).
        episodes: episodes per maneuver (the first from the nominal initial state).
        initial: the randomized initial deviation of the others (``randomize["initial"]``).
        teachers: the controllers a maneuver's teacher is chosen from (:data:`TEACHERS`).
        n_modes, control_dt: the env's (``control_dt`` None: its default).
    """

    config: str = "orbit"
    dynamics: str = "perturbation"
    angle_deg: tuple = (5.0, 30.0)
    n_maneuvers: int = 64
    seed: int = 29_000
    episodes: int = 4
    initial: float = 1.0
    teachers: tuple = ("time-optimal", "tracking-lqr")
    n_modes: int = 10
    control_dt: float | None = None

    def __post_init__(self):
        from scole_gym.validation import fail

        if self.config not in ENV_IDS:
            fail("config", self.config, list(ENV_IDS))
        if self.dynamics not in ("perturbation", "nonlinear"):
            fail("dynamics", self.dynamics, ["perturbation", "nonlinear"])
        for name in ("n_maneuvers", "episodes", "n_modes"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                fail(name, v, "an integer >= 1")
        if not isinstance(self.seed, int) or self.seed < 0:
            fail("seed", self.seed, "an integer >= 0")
        if not (isinstance(self.initial, (int, float)) and math.isfinite(self.initial) and self.initial >= 0):
            fail("initial", self.initial, "a finite number >= 0")
        if not self.teachers or any(t not in TEACHERS for t in self.teachers) or len(set(self.teachers)) < len(self.teachers):
            fail("teachers", self.teachers, f"a non-empty tuple of distinct names from {list(TEACHERS)}")
        object.__setattr__(self, "angle_deg", tuple(float(a) for a in self.angle_deg))
        object.__setattr__(self, "teachers", tuple(self.teachers))
        object.__setattr__(self, "initial", float(self.initial))

    @property
    def distribution(self):
        """The student's ``maneuver`` option: the distribution the library is drawn from."""
        return {"axis": "random", "angle_deg": list(self.angle_deg), "n": self.n_maneuvers, "seed": self.seed}

    def env_kwargs(self):
        """The student's env options (reference ``"none"``, the distribution)."""
        kw = {"maneuver": self.distribution, "dynamics": self.dynamics, "n_modes": self.n_modes, "reference": "none"}
        if self.control_dt is not None:
            kw["control_dt"] = float(self.control_dt)
        return kw

    def maneuvers(self):
        """The library's maneuvers ``((x, y, z), angle_deg)``, as the student's env draws them."""
        from scole_gym.envs.maneuvers import maneuver_set

        return list(maneuver_set(self.distribution).maneuvers)

    def key(self):
        """A key of what defines the data: 16 hex digits of a hash of the spec and the format."""
        text = json.dumps({"format": FORMAT_VERSION, **dataclasses.asdict(self)}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass
class TeacherData:
    """A loaded dataset: ``obs`` (n, d) and ``act`` (n, n_act) of every step of every episode;
    per maneuver (``maneuvers``, ``teacher``, ``settling_time_s`` (n_maneuvers, episodes)) and
    the ``spec``."""

    spec: TeacherSpec
    obs: np.ndarray
    act: np.ndarray
    maneuvers: list
    teacher: list
    settling_time_s: np.ndarray
    path: str


def fixed_env(spec, maneuver, reference, extra=None):
    """The env of the fixed ``maneuver`` inside the spec's distribution (its ``observe_target`` and
    record length), on ``reference``, fixed-length records; ``extra``: more options."""
    import gymnasium as gym

    import scole_gym  # noqa: F401
    from scole_gym.envs.maneuvers import distribution_interface

    kw = {**spec.env_kwargs(), **distribution_interface(spec.config, spec.env_kwargs()), "maneuver": maneuver,
          "reference": reference, "terminate_on_settle": False, **(extra or {})}
    return gym.make(ENV_IDS[spec.config], **kw)


def record_settling_time(pe, dt):
    """The settling time (s) of a record of the pointing errors after each control step (the
    sample of step j at ``(j + 1) dt``): :func:`scole_gym.evaluation.settling_time`'s."""
    from scole_gym.evaluation import settling_time

    return settling_time(dt * np.arange(1, len(pe) + 1), pe)


def fly_teacher(spec, maneuver, name, seed):
    """One fixed-length episode of the teacher ``name`` on ``maneuver`` from the initial state of
    ``seed`` (seed 0 nominal, the others randomized by ``spec.initial``), in the student's
    terms: ``(obs (T, d) float32, act (T, n_act) float32, settling_time_s)``."""
    from baselines import make_baseline

    extra = None if seed == 0 else {"randomize": {"initial": spec.initial}}
    student = fixed_env(spec, maneuver, "none", extra)
    u_max = student.unwrapped.task.u_max[student.unwrapped.task.act_idx]
    if TEACHERS[name] == "none":  # it flies the student's env itself
        ctl = make_baseline(name, student)
        obs, _ = student.reset(seed=seed)
        if hasattr(ctl, "reset"):
            ctl.reset()
        X, A, pe = [], [], []
        for _ in range(student.unwrapped.max_episode_steps):
            a, _ = ctl.predict(obs)  # (the env's own observation, linear units)
            X.append(student_observation(obs, student))
            A.append(np.clip(a, -1.0, 1.0))
            obs, _, _, _, info = student.step(a)
            pe.append(info["pointing_error_deg"])
        return np.array(X, np.float32), np.array(A, np.float32), record_settling_time(pe, student.unwrapped.control_dt)
    # on its own reference; its states observed as the student's env observes them
    own = fixed_env(spec, maneuver, TEACHERS[name], extra)
    ctl = make_baseline(name, own)
    obs, _ = own.reset(seed=seed)
    student.reset(seed=seed)  # (its task's tables: the student's observation of a state)
    if hasattr(ctl, "reset"):
        ctl.reset()
    act_idx = own.unwrapped.task.act_idx
    X, A, pe = [], [], []
    for _ in range(own.unwrapped.max_episode_steps):
        X.append(student_observation(observe_state(student.unwrapped.task, own.unwrapped.task), student))
        a, _ = ctl.predict(obs)
        obs, _, _, _, info = own.step(a)
        A.append(np.clip(info["command"][act_idx] / u_max, -1.0, 1.0))
        pe.append(info["pointing_error_deg"])
    return np.array(X, np.float32), np.array(A, np.float32), record_settling_time(pe, own.unwrapped.control_dt)


def student_observation(obs, env):
    """What the student observes of ``env``'s own observation ``obs`` (linear units): the asinh
    observation (:func:`scole_gym.wrappers.asinh_observation`; the student's
    ``observation_transform`` is the default, ``asinh``)."""
    from scole_gym.wrappers import asinh_observation, unscaled_entries

    return asinh_observation(obs, unscaled_entries(env))


def observe_state(student_task, task):
    """The env's own observation (linear units) of the student's task (reference ``"none"``, the
    same maneuver and record) of the state of ``task`` (one env, any reference: the same
    perturbation coordinates about the bang-bang nominal) now, noise-free
    (:func:`student_observation` of it is the student's)."""
    x, z, _ = task.current()
    t = task.k * task.dt
    m = {"x": x, "z": z, "time_s": np.asarray(t, float), "diverged": np.zeros(1, dtype=bool)}
    return student_task.observe(m, None)[0]


def _one(job):
    """Make one maneuver's file (a worker's job): the teacher chosen on the nominal episode, then
    its other episodes; written atomically."""
    spec, j, maneuver, path = job
    import torch

    torch.set_num_threads(1)
    flights = {name: fly_teacher(spec, maneuver, name, 0) for name in spec.teachers}
    best = min(spec.teachers, key=lambda n: (flights[n][2], spec.teachers.index(n)))
    eps = [flights[best]] + [fly_teacher(spec, maneuver, best, s) for s in range(1, spec.episodes)]
    tmp = path + ".tmp.npz"
    np.savez(tmp, obs=np.stack([e[0] for e in eps]), act=np.stack([e[1] for e in eps]),
             settling_time_s=np.array([e[2] for e in eps]), teacher=np.array(best), axis=np.array(maneuver[0]),
             angle_deg=np.array(maneuver[1]), index=np.array(j),
             candidates=np.array([f"{n}:{flights[n][2]}" for n in spec.teachers]))
    os.replace(tmp, path)
    return j


def _valid(path, spec, j, maneuver):
    """Whether the file at ``path`` is a whole one of maneuver ``j`` (a corrupt or partial one is not)."""
    try:
        with np.load(path) as f:
            ok = (int(f["index"]) == j and tuple(f["axis"].tolist()) == tuple(maneuver[0])
                  and float(f["angle_deg"]) == maneuver[1] and f["obs"].shape[0] == spec.episodes
                  and f["obs"].shape[:2] == f["act"].shape[:2] and np.isfinite(f["obs"]).all())
            return bool(ok)
    except Exception:  # noqa: BLE001 - any unreadable file is made again
        return False


def directory(spec, root=DEFAULT_ROOT):
    """The dataset's directory: ``root/<spec.key()>``."""
    return os.path.join(root, spec.key())


def build(spec, root=DEFAULT_ROOT, workers=None, progress=True):
    """Make the dataset of ``spec`` under ``root`` (the maneuvers not yet made, or whose file is
    corrupt), in ``workers`` processes (default: one per CPU); returns its directory."""
    from tqdm.auto import tqdm

    out = directory(spec, root)
    os.makedirs(out, exist_ok=True)
    meta = os.path.join(out, "spec.json")
    if not os.path.exists(meta):
        with open(meta + ".tmp", "w") as f:
            json.dump({"format": FORMAT_VERSION, "key": spec.key(), **dataclasses.asdict(spec)}, f, indent=1)
        os.replace(meta + ".tmp", meta)
    jobs = []
    for j, m in enumerate(spec.maneuvers()):
        path = os.path.join(out, f"m{j:04d}.npz")
        if not _valid(path, spec, j, m):
            jobs.append((spec, j, m, path))
    if not jobs:
        return out
    workers = max(1, min(len(jobs), workers or os.cpu_count() or 1))
    bar = tqdm(total=len(spec.maneuvers()), initial=len(spec.maneuvers()) - len(jobs), desc="teacher maneuvers",
               unit="maneuver", disable=not progress)
    try:
        if workers == 1:
            for job in jobs:
                _one(job)
                bar.update()
        else:
            import multiprocessing as mp

            with mp.get_context("spawn").Pool(workers) as pool:
                for _ in pool.imap_unordered(_one, jobs):
                    bar.update()
    finally:
        bar.close()
    return out


def load(spec, root=DEFAULT_ROOT, build_missing=True, **build_kwargs):
    """The dataset of ``spec`` (:class:`TeacherData`), made first where files are missing or
    corrupt (``build_missing``; else a missing one raises ``FileNotFoundError`` naming the command
    that makes it)."""
    out = directory(spec, root)
    mans = spec.maneuvers()
    missing = [j for j, m in enumerate(mans) if not _valid(os.path.join(out, f"m{j:04d}.npz"), spec, j, m)]
    if missing:
        if not build_missing:
            raise FileNotFoundError(f"{len(missing)} of the {len(mans)} maneuvers' files are missing or corrupt in {out}; "
                                    f"make them with: python -m agents.teacher {_cli_args(spec)} --root {root}")
        build(spec, root, **build_kwargs)
    obs, act, teacher, settle = [], [], [], []
    for j in range(len(mans)):
        with np.load(os.path.join(out, f"m{j:04d}.npz")) as f:
            obs.append(f["obs"].reshape(-1, f["obs"].shape[-1]))
            act.append(f["act"].reshape(-1, f["act"].shape[-1]))
            teacher.append(str(f["teacher"]))
            settle.append(f["settling_time_s"])
    return TeacherData(spec, np.concatenate(obs), np.concatenate(act), mans, teacher, np.stack(settle), out)


def _cli_args(spec):
    args = [f"--config {spec.config}", f"--dynamics {spec.dynamics}", f"--maneuvers {spec.n_maneuvers}", f"--seed {spec.seed}",
            f"--episodes {spec.episodes}", f"--initial {spec.initial:g}", f"--n-modes {spec.n_modes}",
            f"--angle-deg {spec.angle_deg[0]:g} {spec.angle_deg[1]:g}", "--teachers " + " ".join(spec.teachers)]
    if spec.control_dt is not None:
        args.append(f"--control-dt {spec.control_dt:g}")
    return " ".join(args)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m agents.teacher", description=__doc__.splitlines()[0])
    d = TeacherSpec()
    ap.add_argument("--config", default=d.config, choices=list(ENV_IDS))
    ap.add_argument("--dynamics", default=d.dynamics, choices=["perturbation", "nonlinear"])
    ap.add_argument("--maneuvers", type=int, default=d.n_maneuvers)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--episodes", type=int, default=d.episodes)
    ap.add_argument("--initial", type=float, default=d.initial)
    ap.add_argument("--n-modes", type=int, default=d.n_modes)
    ap.add_argument("--control-dt", type=float, default=None)
    ap.add_argument("--angle-deg", type=float, nargs=2, default=list(d.angle_deg))
    ap.add_argument("--teachers", nargs="+", default=list(d.teachers))
    ap.add_argument("--root", default=DEFAULT_ROOT)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        spec = TeacherSpec(config=args.config, dynamics=args.dynamics, angle_deg=tuple(args.angle_deg),
                           n_maneuvers=args.maneuvers, seed=args.seed, episodes=args.episodes, initial=args.initial,
                           teachers=tuple(args.teachers), n_modes=args.n_modes, control_dt=args.control_dt)
    except ValueError as exc:
        ap.error(str(exc))
    out = build(spec, args.root, args.workers, progress=not args.no_progress)
    data = load(spec, args.root, build_missing=False)
    counts = {t: data.teacher.count(t) for t in spec.teachers}
    print(f"{out}: {len(data.maneuvers)} maneuvers, {len(data.obs):,} steps; teachers {counts}; nominal settling "
          f"mean {np.mean(data.settling_time_s[:, 0]):.2f} s", file=sys.stdout)


if __name__ == "__main__":
    main()
