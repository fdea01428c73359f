"""The measurement of a batch of slew episodes: functions of a
:class:`~scole_gym.envs.task.SlewTask` (its tables, ``task.tables``:
:class:`~scole_gym.envs.tables.TaskTables`; its simulators' states and its episode counters);
:class:`SlewTask` binds them as its methods.

:func:`measure` gives the record of a step (or of a reset's state): the deviation, the pointing
error, the vibration energy, the reward and its terms, the settle and divergence tests (which it
applies to the episode counters), the episode's end (:func:`~scole_gym.envs.reward.step_end`),
the total command and the maneuver.  The single env's fast step
(:class:`~scole_gym.envs.fast_step.FastStepper`) computes the same quantities in scalars by its
own arithmetic, equal to rounding, and shares with this the reward, the settle and divergence
tests and the episode's end (:mod:`scole_gym.envs.reward`): its module docstring says what is in
two forms and why.
"""

from __future__ import annotations

import math

import numpy as np

from .reward import TERMS, TOLERANCE_DEG, step_end
from .simulators import _cross


def current(task, rows=None):
    """(deviation x, scaled deviation z = x / state_scale, finite mask) of the batch (or of the
    copies ``rows``), for the variant each env runs."""
    if _one_state(task):
        x = _deviation(task, rows)
    else:
        n = task.n_envs if rows is None else len(rows)
        x = np.empty((n, task.sim.n_x))
        var = task.variant if rows is None else task.variant[rows]
        for j, sim in enumerate(task.sims):
            sel = var == j
            if sel.any():
                x[sel] = (sim.deviation() if rows is None else sim.deviation()[rows])[sel]
    z = x * task.tables.inv_state_scale
    # a NaN or an infinity in a row makes its sum of squares non-finite
    finite = np.isfinite(np.einsum("ij,ij->i", z, z))
    return x, z, finite


def _one_state(task):
    """Whether one simulator's state is every copy's (one structure, or a batch's shared state)."""
    return len(task.sims) == 1 or task.p_batch is not None


def _deviation(task, rows):
    x = task.sim.deviation()
    return x if rows is None else x[rows]


def _current_fast(task, tables, rows, x=None):
    """:func:`current`, and where the energy is a diagonal quadratic form of z (the orbit, one
    structure) the energy too, from one product of z^2 that also gives the squared norm of z and
    the squared rate deviation: ``(x, z, finite, energy or None, z_norm2 or None, rate2 or None)``
    (``tables``: ``task.tables``; ``x``: the batch's state where the caller has it, contiguous,
    else the simulators')."""
    if x is None:
        if tables.static_maps is not None or len(task.sims) > 1:
            return (*current(task, rows), None, None, None)
        x = _deviation(task, rows)
    elif tables.static_maps is not None or len(task.sims) > 1:  # (the squared norm of z also bounds the observation)
        z = x * tables.inv_state_scale
        sq = np.einsum("ij,ij->i", z, z)
        return x, z, np.isfinite(sq), None, sq, None
    z = x * tables.inv_state_scale
    sq_energy = (z * z) @ tables.sq_energy_weights
    sq = sq_energy[:, 0]
    finite = np.isfinite(sq)
    return x, z, finite, sq_energy[:, 1], sq, sq_energy[:, 2]


def select(task, rows=None, k=None):
    """``(kk, mm, vv)``: the step indices (clipped to the record), the maneuvers and the
    structures (None: one structure) of the batch's copies, or of the copies ``rows``; ``kk`` and
    ``mm`` are Python integers where every copy shares them (a batch in lockstep on one maneuver),
    which the tables' reads (:func:`table_rows`) broadcast."""
    if k is None:
        kk = task.step_index() if rows is None else np.minimum(task.k[rows], task.max_steps)
    else:
        kk = np.minimum(k, task.max_steps)
        if np.ndim(kk) == 0:
            kk = int(kk)
    m0 = task.m0
    mm = m0 if m0 is not None else (task.m_idx if rows is None else task.m_idx[rows])
    vv = None if len(task.sims) == 1 else (task.variant if rows is None else task.variant[rows])
    return kk, mm, vv


def table_rows(table, kk, mm):
    """The rows of a per-maneuver table (M, K + 1, ...) at steps ``kk`` of maneuvers ``mm``
    (:func:`select`): one row where both are integers, else one per copy (by ``numpy.take``
    of the flattened table: a third of the time of fancy indexing, the same rows)."""
    if isinstance(mm, (int, np.integer)):
        if isinstance(kk, (int, np.integer)):
            return table[mm][kk]
        return np.take(table[mm], kk, axis=0)
    if not table.flags.c_contiguous:
        return table[mm, kk]
    return np.take(table.reshape((-1,) + table.shape[2:]), mm * table.shape[1] + kk, axis=0)


def _ext(v3):
    """(3, n) -> (5, n): the rows 0, 1, 2, 0, 1, so that the rolled rows of a cross product are
    slices."""
    out = np.empty((5,) + v3.shape[1:])
    out[:3] = v3
    out[3:] = v3[:2]
    return out


def _rodrigues_coefficients(th2):
    """sin(t) / t and (1 - cos t) / t^2 of t = sqrt(th2): their series where t^2 < 1e-2 (to
    the rounding of doubles: the first term left out is below 3e-18; three terms where every
    t^2 < 1e-6), else the functions."""
    if th2.max(initial=0.0) < 1e-6:  # (the terms from t^6 on below 2e-22)
        return 1.0 + th2 * (-1.0 / 6.0 + th2 * (1.0 / 120.0)), 0.5 + th2 * (-1.0 / 24.0 + th2 * (1.0 / 720.0))
    a = 1.0 + th2 * (-1.0 / 6.0 + th2 * (1.0 / 120.0 + th2 * (-1.0 / 5040.0 + th2 * (1.0 / 362880.0))))
    b = 0.5 + th2 * (-1.0 / 24.0 + th2 * (1.0 / 720.0 + th2 * (-1.0 / 40320.0 + th2 * (1.0 / 3628800.0))))
    big = th2 >= 1e-2
    if big.any():
        tb = th2[big]
        t = np.sqrt(tb)
        a[big] = np.sin(t) / t
        b[big] = (1.0 - np.cos(t)) / tb
    return a, b


def pointing_and_energy(task, x, k=None, z=None, rows=None, energy=True):
    """Pointing error (deg) and vibration energy (J) of perturbation-coordinate states ``x`` (of
    every copy, or of the copies ``rows``), each copy of the structure it flies (its own LOS
    geometry and frequencies, where there are variants); ``k``: the step indices (default the
    copies' own).

    The LOS of the perturbed attitude C = exp(-skew dphi) C0 is compared with the target in
    nominal body axes: C0 l = exp(skew dphi) r (Rodrigues' formula, exact for any dphi).  The
    energy is the elastic modes' kinetic plus strain energy about the static deflection at the
    attitude C (``dynamics.static_deflection``; zero in orbit, so there it is the elastic
    energy): in the laboratory a structure at rest at any attitude has none.
    """
    kk, mm, vv = select(task, rows, k)
    return _pointing_and_energy(task, task.tables, x, kk, mm, vv, z, energy)


def _los_vectors(tables, x, vv):
    """The LOS vectors (n, 3) of states ``x`` on the structures ``vv``: ``los_base + los_phi @ eta``."""
    return tables.struct_los_base[vv] + np.einsum("eij,ej->ei", tables.struct_los_phi[vv], x[:, 3 : 3 + tables.n_modes])


def _pointing_and_energy(task, tables, x, kk, mm, vv, z, energy, los=None):
    """:func:`pointing_and_energy` of the copies whose step indices, maneuvers and structures
    :func:`select` gave (``tables``: ``task.tables``; ``los``: the LOS vectors (n, 3) of the
    copies on their structures where the caller has them, :func:`_los_vectors`'s to the rounding)."""
    n = tables.n_modes
    eta = x[:, 3 : 3 + n]
    # the vectors as rows (5, n_copies: rows 0, 1, 2, 0, 1, so that a cross product's rolled rows
    # are slices): every operation below is on contiguous rows
    if vv is None:  # dphi, and the LOS r by one product of the elastic coordinates
        dyn = task.nominal_model.dynamics
        P = _ext(x[:, :3].T)
        R = _ext(dyn.los_phi @ eta.T + dyn.los_base[:, None])
    else:
        P = _ext(x[:, :3].T)
        R = _ext((_los_vectors(tables, x, vv) if los is None else los).T)
    th2 = np.einsum("ij,ij->j", P[:3], P[:3])
    a, b = _rodrigues_coefficients(th2)
    Q = _ext(P[1:4] * R[2:5] - P[2:5] * R[1:4])  # dphi x r
    V = _ext(R[:3] + a * Q[:3] + b * (P[1:4] * Q[2:5] - P[2:5] * Q[1:4]))  # + dphi x (dphi x r)
    # the target is the nominal's, an inertial direction whatever the structure: a variant of the
    # laboratory whose sag tilts its LOS at rest has that tilt as an error (docs/scole.md section 4)
    tgt = table_rows(tables.tgt_body, kk, mm)
    if tgt.ndim == 1:  # one target for every copy
        T = np.concatenate([tgt, tgt[:2]])[:, None]
        dot = tgt @ V[:3]
    else:
        T = _ext(tgt.T)
        dot = np.einsum("ij,ij->j", V[:3], T[:3])
    C = V[1:4] * T[2:5] - V[2:5] * T[1:4]
    pe = np.arctan2(np.sqrt(np.einsum("ij,ij->j", C, C)), dot)
    pe *= 180.0 / math.pi  # (numpy's degrees)
    if not energy:  # (the caller has it)
        return pe, None
    if z is None:
        z = x * tables.inv_state_scale
    if tables.static_maps is None:
        if vv is None:
            energy = (z * z) @ tables.qdiag_half_scaled
        else:
            energy = np.einsum("ij,ij->i", z, z * tables.struct_qdiag_half_scaled[vv])
    else:
        dev = _static_offset(task, tables, x, kk, a, b, mm, vv)
        n_p = tables.n_p
        rates = x[:, 6 + n_p : 6 + n_p + n]
        w2h = tables.struct_w2_half[vv] if vv is not None else tables.w2_half
        energy = np.einsum("ij,ij->i", dev, dev * w2h) + 0.5 * np.einsum("ij,ij->i", rates, rates)
    return pe, energy


def static_offset(task, x, k, a=None, b=None, mm=None, vv=None):
    """eta - eta_s (n_envs, n), the laboratory's elastic coordinates less their static
    deflection at the attitude C = exp(-skew dphi) C0[k] of perturbation-coordinate states x
    (``dynamics.static_deflection``, for each env's structure): exact on the nonlinear
    dynamics (C g by Rodrigues' formula; a, b = sin t / t, (1 - cos t) / t^2 of ``|dphi|`` if
    known); on the perturbation dynamics to first order in dphi (C g = C0 g - dphi x C0 g),
    as the perturbation model's gravity terms are.  (That model's own rest state differs from
    it by a term of second order in the sag, from linearizing M(q)^-1 f about the sagging
    nominal: ~7e-7 J after roll20, 5e-4 E_ref.)  ``mm``, ``vv``: the copies' maneuvers and
    structures (:func:`select`; default every copy's)."""
    if mm is None:
        k, mm, vv = select(task, None, k)  # (k clipped to the record)
    return _static_offset(task, task.tables, x, k, a, b, mm, vv)


def _static_offset(task, tables, x, k, a, b, mm, vv):
    """:func:`static_offset` at the step indices ``k`` (clipped to the record) of the copies'
    maneuvers ``mm`` and structures ``vv`` (``tables``: ``task.tables``)."""
    phi = x[:, :3]
    g0 = table_rows(tables.gravity, k, mm)
    maps = tables.static_maps
    if g0.ndim == 1 and task.sim.is_linear and len(maps) == 1:
        # one gravity row for every copy, to first order: eta_s = c + A C0 g + A skew(C0 g) dphi,
        # the rows of the single env's fused map (one product of dphi)
        A = maps[0][:, 1:]
        skew_g = np.array([[0.0, -g0[2], g0[1]], [g0[2], 0.0, -g0[0]], [-g0[1], g0[0], 0.0]])
        dev = x[:, 3 : 3 + tables.n_modes] - (maps[0][:, 0] + A @ g0)
        dev -= phi @ (A @ skew_g).T
        return dev
    if g0.ndim == 1:
        g0 = np.broadcast_to(g0, phi.shape)
    pg = _cross(phi, g0)
    if task.sim.is_linear:
        gb = g0 - pg
    else:
        if a is None:
            th = np.sqrt(np.einsum("ij,ij->i", phi, phi))
            a, b = np.sinc(th * (1.0 / math.pi)), 0.5 * np.sinc(th * (0.5 / math.pi)) ** 2
        gb = g0 - a[:, None] * pg + b[:, None] * _cross(phi, pg)
    if len(maps) == 1:
        eta_s = maps[0][:, 0] + gb @ maps[0][:, 1:].T
    else:
        m = maps[vv if vv is not None else task.variant]
        eta_s = m[:, :, 0] + np.einsum("eij,ej->ei", m[:, :, 1:], gb)
    return x[:, 3 : 3 + tables.n_modes] - eta_s


def _stale(stale, finite, out):
    """The copies whose rows of a step's extra outputs ``out`` (n, c) are not theirs: ``stale``
    (an index array or None), those whose state was not finite (``finite``, a mask) and those
    whose rows are not (a finite but huge state overflows the product, where the state's own
    rows give inf), an index array or None."""
    ok = finite & np.isfinite(out).all(axis=1)
    if bool(ok.all()):
        return stale
    bad = np.flatnonzero(~ok)
    return bad if stale is None or not len(stale) else np.union1d(stale, bad)


def _errors(task, tables, rows, x=None, k=None, fused=None):
    """The batch's state after a step and its errors: ``(x, z, finite, pe, energy, z_norm2, rate2,
    kk, mm)``, a non-finite state zeroed (``finite`` marks the copies whose state was finite),
    ``rate2`` the squared rate error, ``kk``, ``mm`` the table rows of :func:`select`
    (``tables``: ``task.tables``; ``x``, ``k``: the state and the step index where the caller has
    them, :func:`measure`)."""
    x, z, finite, energy, z_norm2, rate2 = _current_fast(task, tables, rows, x)
    if not bool(finite.all()):
        x = np.where(np.isfinite(x), x, 0.0)
        z = x * tables.inv_state_scale
        energy = z_norm2 = rate2 = None
    kk, mm, vv = select(task, rows, k)
    los = None
    if fused is not None and fused[1]["los"] is not None and vv is not None:  # the LOS vectors of the step's product
        los = fused[0][:, fused[1]["los"]]
        stale = _stale(fused[2], finite, los)
        if stale is not None and len(stale):
            los = los.copy()
            los[stale] = _los_vectors(tables, x[stale], vv[stale])
    pe, e = _pointing_and_energy(task, tables, x, kk, mm, vv, z, energy is None, los)
    if energy is None:
        energy = e
    n_p = tables.n_p
    om_err = x[:, 3 + n_p : 6 + n_p]
    if not task.feedforward:
        # the agent flies the slew: rate error relative to rest at the target
        om_err = om_err + table_rows(tables.om0, kk, mm)
        rate2 = None
    if rate2 is None:
        rate2 = np.einsum("ij,ij->i", om_err, om_err)
    return x, z, finite, pe, energy, z_norm2, rate2, kk, mm


def _tolerance(band, rows):
    """The pointing tolerance (deg) and the spec's squared scale: the episodes' band (per copy,
    of ``rows`` where given; :class:`~scole_gym.envs.band.EpisodeBand`) once one was set, else
    the fixed ones."""
    if band.active:
        tol, scale2 = band.tolerance_deg, band.spec_scale2
        if rows is not None:
            tol, scale2 = tol[rows], scale2[rows]
        return tol, scale2
    return TOLERANCE_DEG, 1.0


def reference_row(kk):
    """The row of the reference command table (``u0_start``) that the total command of the record
    at step ``kk`` (clipped to the record: an integer or an array) adds to the feedback: the
    command at the start of the interval that led to it, ``max(kk - 1, 0)``; the one definition
    for the batch's record and the single env's fused maps and records."""
    return np.maximum(kk - 1, 0)


def _keep_settling(task, count, settled, fresh):
    """Keep the settling counters of a step (``count``, in-spec steps; ``settled``, the mask
    :func:`~scole_gym.envs.reward.step_end` gave), the copies just reset (``fresh``) left alone
    (their settled flag is their reset's, which it gave them)."""
    if fresh is None:
        task.in_spec_steps[:] = count
    else:
        np.copyto(task.in_spec_steps, count, where=~fresh)
    task.settled[:] = settled


def measure(task, du, update=True, rows=None, fresh=None, x=None, k=None, fused=None):
    """Measure the batch after a step with the feedback ``du`` (n_envs, 5); ``update=False`` (at
    reset) leaves the settling counters alone; ``rows`` (an index array, with ``update=False``):
    the record of those copies alone, ``du`` theirs; ``fresh`` (a mask): the copies just reset,
    whose rows are their reset's record (no settling, their counters left alone); ``x``: every
    copy's deviation (n_envs, n_x), where the caller has it as a contiguous array (the batch's
    last product, :attr:`~scole_gym.envs.perturbation_batch.PerturbationBatch.next_state`, with
    the reset rows written in), else the simulators' state is read; ``k``: the step index of
    every copy where the caller knows it is one integer (a batch in lockstep).  Returns the
    record (a dict of per-copy arrays, each made for it but ``x``, which may be the batch's product
    buffer (:attr:`~scole_gym.envs.perturbation_batch.PerturbationBatch.next_state`), valid until
    the next step; ``z_norm2``, ``|z|^2`` of each copy, only where the energy's product gives it;
    ``step_index``, the step indices clipped to the record, one integer where every copy is at
    one step; ``settled``, ``terminated``, ``truncated``: the episode's end after the step,
    :func:`~scole_gym.envs.reward.step_end`'s, which the envs return).  ``fused``: ``(out, cols, stale)``, the extra outputs of the step's product
    (:meth:`~scole_gym.envs.task.SlewTask._fused_rows`: the LOS vectors and the challenge "loads"'
    rows, ``cols`` their columns) and the copies they are not of (an index array or None: reset or
    moved to another structure since; the copies whose state was not finite are added here), for
    ``rows=None``: those copies' LOS and loads are computed as without them."""
    if rows is not None and update:
        raise ValueError("measure(rows=...) is a reset's record: update=False")
    tables = task.tables
    if fused is not None and rows is not None:
        fused = None
    x, z, finite, pe, energy, z_norm2, rate2, kk, mm = _errors(task, tables, rows, x, k, fused)
    k_after = task.k if rows is None else task.k[rows]
    t = k_after * task.dt
    rew = task.reward
    settled = task.settled if rows is None else task.settled[rows]
    unsettled = ~settled
    tol, scale2 = _tolerance(task.band, rows)
    settle, nonfinite = (update if fresh is None or not update else ~fresh), False
    ok = finite & np.isfinite(pe) & np.isfinite(energy)
    if not ok.all():  # a non-finite state, error or energy: diverged, not settled
        nonfinite = ~ok
        settle = settle & ok  # (the copies just reset stay out of it)
        pe = np.where(np.isfinite(pe), pe, 180.0)
        energy = np.where(np.isfinite(energy), energy, 0.0)
    total = du + table_rows(tables.u0_start, reference_row(kk), mm) if task.feedforward else du.copy()
    effort = (total * total) @ tables.inv_umax2
    count, newly_settled, diverged, reward, comps = rew.assess(
        task.in_spec_steps if rows is None else task.in_spec_steps[rows], unsettled, pe, energy,
        rate2, effort, np.log1p, tol, scale2, nonfinite, settle,
    )
    settled, terminated, truncated = step_end(unsettled, newly_settled, diverged, k_after, task.max_steps,
                                              task.opts.terminate_on_settle)
    if update:
        _keep_settling(task, count, settled, fresh)
    n = len(x)
    if task.m0 is not None:  # every copy on one maneuver: its entries, copied (not gathered)
        man_axis, man_angle, man_index = task.maneuver_entries(n)
    else:
        m_idx = task.m_idx if rows is None else task.m_idx[rows]
        man_axis, man_angle = tables.axes[m_idx], tables.angles_deg[m_idx]
        man_index = np.full(n, -1, dtype=np.int64) if task.continuous else m_idx.copy()  # (-1: no library)
    m = {
        "x": x,
        "z": z,
        "pointing_error_deg": pe,
        "elastic_energy_j": energy,
        "settled": settled,
        "newly_settled": newly_settled,
        "diverged": diverged,
        "terminated": terminated,
        "truncated": truncated,
        "time_s": t if t.dtype == np.float64 else t.astype(float),
        "command": total,
        "feedback": du.copy(),
        "reward": reward,
        "reward_components": dict(zip(TERMS, comps)),
        "maneuver_axis": man_axis,
        "maneuver_angle_deg": man_angle,
        "maneuver_index": man_index,
        "step_index": kk,  # (clipped to the record: one integer where every copy is at one step)
    }
    if task.band.active:  # (the copies whose episode runs with a set band: ``band_active``)
        m["tolerance_deg"] = tol.copy()
        m["band_active"] = task.band.active_rows.copy() if rows is None else task.band.active_rows[rows]
    if z_norm2 is not None:  # (the observation's bound on |z|, where it came with the energy)
        m["z_norm2"] = z_norm2
    if task.challenge is not None and task.challenge.has_loads:  # the structural-load cost (challenge "loads")
        loads = None
        if fused is not None and fused[1]["loads"] is not None:  # (a state not finite: the loads of the zeroed state)
            La = fused[0][:, fused[1]["loads"]]
            loads = (La, _stale(fused[2], finite, La))
        m.update(task.challenge.loads(task, x, t, rows, fused=loads))
    return m
