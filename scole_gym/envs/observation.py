"""The observation of a batch of slew episodes, and the sensors: functions of a
:class:`~scole_gym.envs.task.SlewTask` (its tables, ``task.tables``:
:class:`~scole_gym.envs.tables.TaskTables`, and its episode state) and a measurement record
(:func:`scole_gym.envs.measure.measure`); :class:`SlewTask` binds them as its methods.

An observation is in linear units: ``value / scale`` (float32) of the state (reference "none":
relative to the target) or of the 14 sensor readings (:func:`observation_scale`: one unit one
tolerance, or the rate, amplitude ... that gives it), then two time entries (``t / max_time_s``
and the maneuver's phase) and, with ``observe_target``, the slew's rotation vector over pi.  A
state beyond 1e30 units (or not finite) is observed clipped to +-1e30 (a NaN as 0).  The asinh
observation the learners default to is a wrapper's (:mod:`scole_gym.wrappers`).

:func:`make_info` builds every ``info``; :func:`info_of_copy` (:func:`info_of_first`) and
:func:`infos_of_batch` are one env's and the vector env's of a batch record.  An ``info`` is of one
form everywhere: numbers, numpy arrays and dicts of them (no tuples, no object arrays), the vector
env's the single env's stacked as Gymnasium's vector envs stack them, with their ``_key`` masks.
"""

from __future__ import annotations

import numpy as np

from ..physics.rotation import rotvec_from_dcm, rotvec_to_dcm


def n_unscaled(task):
    """The observation's trailing entries that are no scaled value: the two time entries and,
    with ``observe_target``, the target's three (what an observation transform leaves as they
    are, :mod:`scole_gym.wrappers`)."""
    return 2 + task.tables.n_target


#: the largest magnitude of a measured entry (units): a state beyond it is observed at it
LINEAR_BOUND = 1.0e30


def observation_scale(task):
    """The physical size of one unit of each measured entry of the observation (float64, a new
    array): ``observation="state"``, the state scales (n_x: the attitude error's rad, the modal
    amplitudes, the rates' rad/s and the modal rates that give the tolerance), else the 14 sensor
    readings' (rad/s, m/s^2, rad); an entry is ``value / scale``."""
    if task.opts.observation == "state":
        return np.asarray(task.state_scale, dtype=np.float64).copy()
    return np.asarray(task.sensor_scale, dtype=np.float64).copy()


def observation_space(task, n_envs=None):
    """The observation space of one env of ``task`` (or, ``n_envs``, of a batch of them):
    float32, the measured entries in +-:data:`LINEAR_BOUND`, the time entries and the target's
    in [-10, 10] (they lie in [-1, 1])."""
    from gymnasium import spaces

    d, n = task.problem.obs_dim, task.problem.time_index
    high = np.full(d, 10.0, np.float32)
    high[:n] = LINEAR_BOUND
    if n_envs is not None:
        high = np.tile(high, (int(n_envs), 1))
    return spaces.Box(-high, high, high.shape, np.float32)


def obs_dim(task):
    """The observation's size: the state (n_x) or the sensors (14), two time entries and,
    with ``observe_target``, the target's three."""
    return task.problem.obs_dim  # (the layout: SlewProblem.time_index, obs_dim)


def observe(task, m, rngs=None, rows=None):
    """The observations (n_envs, obs_dim), float32, of the measurement record ``m``; sensor noise
    from each env's generator in ``rngs`` (None: noise-free).  ``rows``: ``m`` is the record of
    those copies alone (``measure(..., rows=rows)``), and so are the observations (the noise
    drawn from their generators only)."""
    tables = task.tables
    x = m["x"]
    t = m["time_s"]
    if task.opts.observation == "state":
        if task.feedforward:
            raw = m["z"]
        else:
            raw = _relative_to_target(task, tables, x.copy(), t, rows) * tables.inv_state_scale
    else:
        y = sensors(task, x, t, rngs, rows)
        if task.challenge is not None:  # bias, LOS quantization, dropped and stuck readings
            y = task.challenge.sense(y, rows)
        raw = y / task.sensor_scale
    d = task.problem.time_index  # (= raw.shape[1])
    n_target = tables.n_target
    obs = np.empty((raw.shape[0], d + 2 + n_target), dtype=np.float32)
    if raw is m["z"] and "z_norm2" in m:  # |z| <= 1e30 wherever |z|^2 <= 1e60 (the record's)
        big = not m["z_norm2"].max(initial=0.0) <= 1e60
    else:
        big = bool(raw.size) and not (raw.min() >= -1e30 and raw.max() <= 1e30)  # (a NaN fails both)
    if big:
        raw = np.clip(np.nan_to_num(raw, nan=0.0), -LINEAR_BOUND, LINEAR_BOUND)
    obs[:, :d] = raw  # float32: the observation's precision
    m0 = task.m0  # the maneuver whose duration the phase is of: every copy's, else each copy's own
    which = m0 if m0 is not None else task.m_idx if rows is None else task.m_idx[rows]
    if isinstance(m.get("step_index"), int) and m0 is not None and len(t):  # every copy at one time
        obs[:, d], obs[:, d + 1] = _time_entries_one(float(tables.durations[m0]), float(t[0]), task.max_time_s)
    else:
        obs[:, d], obs[:, d + 1] = _time_entries(tables.durations[which], t, task.max_time_s)
    if n_target:  # the episode's target: the slew's rotation vector over pi
        obs[:, d + 2 :] = tables.target_obs[task.m_idx if rows is None else task.m_idx[rows]]
    if task.challenge is not None:  # the observation delay (the measured entries)
        obs = task.challenge.delay(obs, rows)
    return obs


def time_entries(task, t, maneuver=None):
    """The observation's two time entries at times ``t`` (s, an array; of every copy, or of
    the library's maneuver(s) ``maneuver``, an index or one per time): ``t / max_time_s`` and
    the maneuver's phase, from -1 at its start to 1 at its end and after."""
    which = maneuver if maneuver is not None else task.m0 if task.m0 is not None else task.m_idx
    return _time_entries(task.tables.durations[which], t, task.max_time_s)


def _time_entries(T, t, max_time_s):
    """:func:`time_entries` of maneuvers of durations ``T`` (s: one, or one per time) in an
    episode of ``max_time_s``."""
    if np.ndim(T) == 0:
        T = float(T)
        if T <= 0:  # (a hold: phase 1 throughout)
            return t / max_time_s, np.ones_like(t)
        ph = np.minimum(t / T, 1.0)
        ph *= 2.0
        ph -= 1.0
        return t / max_time_s, ph
    safe = np.where(T > 0, T, 1.0)
    return t / max_time_s, np.where(T > 0, 2.0 * np.minimum(t / safe, 1.0) - 1.0, 1.0)


def _time_entries_one(T, t, max_time_s):
    """:func:`_time_entries` of one time ``t`` and duration ``T`` (Python floats; the same
    operations, so the same numbers)."""
    if T <= 0:
        return t / max_time_s, 1.0
    return t / max_time_s, 2.0 * min(t / T, 1.0) - 1.0


def time_rows(task, k, maneuver=None):
    """``(t, t / max_time_s, phase)`` of the step indices ``k`` (an array) of maneuver
    ``maneuver`` (default copy 0's), as a list of tuples of Python floats (the single-env
    step's table)."""
    t = k * task.dt
    j = int(task.m_idx[0]) if maneuver is None else maneuver
    return list(zip(t.tolist(), *(e.tolist() for e in time_entries(task, t, j))))


def relative_to_target(task, z, t, rows=None):
    """Deviations ``z`` (n, n_x; changed in place and returned) as reference "none" observes
    them: the attitude error relative to the target and the absolute rates, at the control
    instants ``t`` (s, (n,); the per-step tables of the nominal attitude and rate); ``rows``:
    the copies they are of (default every copy)."""
    return _relative_to_target(task, task.tables, z, t, rows)


def _relative_to_target(task, tables, z, t, rows):
    """:func:`relative_to_target` (``tables``: ``task.tables``)."""
    from .measure import select, table_rows

    n_p = tables.n_p
    kk = np.clip(np.rint(np.asarray(t) / task.dt).astype(np.int64), 0, task.max_steps)
    _, mm, _ = select(task, rows, kk)
    z[:, :3] = -rotvec_from_dcm(rotvec_to_dcm(z[:, :3]) @ table_rows(tables.C0_rel, kk, mm))
    z[:, 3 + n_p : 6 + n_p] += table_rows(tables.om0, kk, mm)
    return z


def sensors(task, x, t, rngs, rows=None):
    """The 14 sensor readings (n_envs, 14) of the batch's current states ``x`` (n_envs, n_x)
    at times ``t`` (s, (n_envs,)): rate gyros (shuttle, reflector), accelerometers (shuttle,
    reflector; from the simulators' accelerations now), LOS sensor (2), each copy's read on the
    structure it flies (a structural variant's geometry and mode shapes).  ``rows``: ``x`` and
    ``t`` are of those copies alone.

    Readings are deviations from their nominal values along the reference (known to the
    controller), in body axes, unscaled; noise from each env's own generator in ``rngs``
    (None: noise-free).
    """
    from .sensors import sensor_readings

    idx = np.arange(task.n_envs) if rows is None else np.asarray(rows)
    variant = task.variant[idx]
    wdot = np.zeros((len(idx), 3 + task.nominal_model.dynamics.n_p))
    du = task.last_du if task.challenge is None else task.challenge.applied(task.last_du)  # (a disturbance's too)
    for j, sim in enumerate(task.sims):
        sel = variant == j
        if sel.any():
            wdot[sel] = sim.accelerations(du, idx[sel])
    m0 = task.m0
    if m0 is not None and len(task.sims) == 1:
        y = sensor_readings(task.problems[m0], x, wdot, t)
    else:  # each copy against its own maneuver's target (a row of the tables), on the structure it flies
        from .measure import table_rows

        y = np.empty((len(x), 14))
        t = np.broadcast_to(np.asarray(t, float), (len(x),))
        kk = np.clip(np.rint(t / task.dt).astype(np.int64), 0, task.max_steps)
        tgt_b = table_rows(task.tables.tgt_body, kk, task.m_idx[idx])
        p0 = task.problems[0]  # (its dt and steps are every maneuver's; the target is tgt_b)
        for v in np.unique(variant).tolist():
            sel = variant == v
            y[sel] = sensor_readings(p0, x[sel], wdot[sel], t[sel], model=task.models[v], tgt_b=tgt_b[sel])
    if rngs is not None:
        sig = task.opts.sensor_noise
        std = np.concatenate([np.full(6, sig["gyro"]), np.full(6, sig["accel"]), np.full(2, sig["los"])])
        noise = np.stack([rngs[i].standard_normal(14) for i in idx]) * std
        y = y + noise
    return y


def make_info(pointing_error_deg, elastic_energy_j, settled, diverged, time_s, command, feedback, reward_components,
              maneuver, tolerance_deg=None, cost=None, structural_loads=None):
    """The ``info`` of a step or reset, the one builder of every path (the single env's batched and
    fast steps, the vector env): its keys, in the order the env docs list them, with the values
    given -- Python scalars and one env's arrays, or a batch's arrays, one entry per copy --
    and ``tolerance_deg`` (the episode's band, once one was set), ``cost`` and ``structural_loads`` (the challenge
    ``"loads"``) only where they are given.  ``maneuver`` is :func:`maneuver_entry`'s dict."""
    info = {
        "pointing_error_deg": pointing_error_deg,
        "elastic_energy_j": elastic_energy_j,
        "settled": settled,
        "diverged": diverged,
        "time_s": time_s,
        "command": command,
        "feedback": feedback,
        "reward_components": reward_components,
        "maneuver": maneuver,
    }
    if tolerance_deg is not None:
        info["tolerance_deg"] = tolerance_deg
    if cost is not None:
        info["cost"], info["structural_loads"] = cost, structural_loads
    return info


def maneuver_entry(axis, angle_deg, index):
    """``info["maneuver"]``: ``{"axis": the unit axis (3,) float64, "angle_deg": float, "index":
    int}`` of one env (``index``: the maneuver's index in the library, ``task.problems``, 0 for a
    fixed maneuver, -1 on a continuous distribution, which has no library), or of a batch the same
    keys with one row per copy (``(n, 3)``, ``(n,)``, ``(n,)`` int64)."""
    return {"axis": axis, "angle_deg": angle_deg, "index": index}


def info_of_copy(m, i):
    """One env's ``info`` of copy ``i`` of a batch record ``m``
    (:func:`~scole_gym.envs.measure.measure`): its entries as Python scalars and its own arrays
    (:func:`make_info`)."""
    return make_info(
        float(m["pointing_error_deg"][i]), float(m["elastic_energy_j"][i]), bool(m["settled"][i]), bool(m["diverged"][i]),
        float(m["time_s"][i]), m["command"][i].copy(), m["feedback"][i].copy(),
        {k: float(v[i]) for k, v in m["reward_components"].items()},
        maneuver_entry(m["maneuver_axis"][i].copy(), float(m["maneuver_angle_deg"][i]), int(m["maneuver_index"][i])),
        float(m["tolerance_deg"][i]) if "tolerance_deg" in m and m["band_active"][i] else None,
        *((float(m["cost"][i]), m["structural_loads"][i].copy()) if "cost" in m else ()),
    )


def info_of_first(m):
    """The single env's ``info`` of a batch record ``m``: copy 0's (:func:`info_of_copy`)."""
    return info_of_copy(m, 0)


def infos_of_batch(m):
    """The vector env's ``info`` of a batch record ``m``: every entry an array of one value per
    copy (the record's own arrays, which :func:`~scole_gym.envs.measure.measure` makes for each
    record), ``maneuver`` as ``{"axis": (n, 3), "angle_deg": (n,), "index": (n,)}``
    (:func:`make_info`), and beside each entry, nested ones too, its mask ``_key``, true for every
    copy (:func:`with_masks`): what Gymnasium's ``SyncVectorEnv`` makes of the single envs' infos."""
    info = make_info(
        m["pointing_error_deg"], m["elastic_energy_j"], m["settled"], m["diverged"],
        m["time_s"], m["command"], m["feedback"], dict(m["reward_components"]),
        maneuver_entry(m["maneuver_axis"], m["maneuver_angle_deg"], m["maneuver_index"]),
        m.get("tolerance_deg"), m.get("cost"), m.get("structural_loads"),
    )
    info = with_masks(info, len(m["pointing_error_deg"]))
    if "tolerance_deg" in info:  # (only the copies whose episode runs with a set band carry it)
        info["_tolerance_deg"] = m["band_active"].copy()
    return info


def with_masks(info, n, mask=None):
    """``info`` (a batch's, of ``n`` copies) with Gymnasium's vector-env mask ``_key`` (a bool
    array (n,), all true) after each entry ``key``, in a nested dict's too
    (``gymnasium.vector.VectorEnv._add_info``); a new dict, the values not copied.  Every mask of
    one info is one array (a native batch's masks are all true; one array of trues made per
    info instead of one per entry)."""
    if mask is None:
        mask = np.ones(n, dtype=bool)
    out = {}
    for key, val in info.items():
        out[key] = with_masks(val, n, mask) if isinstance(val, dict) else val
        out[f"_{key}"] = mask
    return out
