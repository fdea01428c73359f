"""The measurement of a batch of slew episodes: functions of a
:class:`~scole_gym.envs.task.SlewTask` (its nominal problems' per-step tables, its simulators'
states and its episode counters); :class:`SlewTask` binds them as its methods.

:func:`measure` gives the record of a step (or of a reset's state): the deviation, the pointing
error, the vibration energy, the reward and its terms, the settle and divergence tests (which it
applies to the episode counters), the total command and the maneuver.
"""

from __future__ import annotations

import math

import numpy as np

from .reward import TERMS
from .simulators import _cross


def current(task):
    """(deviation x, scaled deviation z = x / state_scale, finite mask) of the batch, for
    the variant each env runs."""
    if len(task.sims) == 1:
        x = task.sim.deviation()
    else:
        x = np.empty((task.n_envs, task.sim.n_x))
        for j, sim in enumerate(task.sims):
            sel = task.variant == j
            if sel.any():
                x[sel] = sim.deviation()[sel]
    z = x * task._inv_state_scale
    # a NaN or an infinity in a row makes its sum of squares non-finite
    finite = np.isfinite(np.einsum("ij,ij->i", z, z))
    return x, z, finite


def pointing_and_energy(task, x, k=None, z=None):
    """Pointing error (deg) and vibration energy (J) of perturbation-coordinate states, each copy
    of the structure it flies (its own LOS geometry and frequencies, where there are variants).

    The LOS of the perturbed attitude C = exp(-skew dphi) C0 is compared with the target in
    nominal body axes: C0 l = exp(skew dphi) r (Rodrigues' formula, exact for any dphi).  The
    energy is the elastic modes' kinetic plus strain energy about the static deflection at the
    attitude C (``dynamics.static_deflection``; zero in orbit, so there it is the elastic
    energy): in the laboratory a structure at rest at any attitude has none.
    """
    k = np.minimum(task._k() if k is None else k, task.max_steps)
    several = len(task.sims) > 1  # structural variants: each copy's own structure's LOS and frequencies
    if not several:
        dyn = task.nominal_model.dynamics
        r = dyn.los_base + x[:, 3 : 3 + task._n] @ dyn.los_phi.T
    else:
        v = task.variant
        r = task._struct_los_base[v] + np.einsum("eij,ej->ei", task._struct_los_phi[v], x[:, 3 : 3 + task._n])
    phi = x[:, :3]
    th = np.sqrt(np.einsum("ij,ij->i", phi, phi))
    # sin(t)/t and (1 - cos t)/t^2 = 0.5 (sin(t/2)/(t/2))^2, both exact at t = 0 via sinc
    a = np.sinc(th * (1.0 / math.pi))
    b = 0.5 * np.sinc(th * (0.5 / math.pi)) ** 2
    pr = _cross(phi, r)
    v = r + a[:, None] * pr + b[:, None] * _cross(phi, pr)
    # the target is the nominal's, an inertial direction whatever the structure: a variant of the
    # laboratory whose sag tilts its LOS at rest has that tilt as an error (docs/scole.md section 4)
    tgt = task._at(task._tgt, k)
    if tgt.ndim == 1:  # lockstep: one target for the whole batch
        tgt = np.broadcast_to(tgt, v.shape)
    cr = _cross(v, tgt)
    pe = np.degrees(np.arctan2(np.sqrt(np.einsum("ij,ij->i", cr, cr)), np.einsum("ij,ij->i", v, tgt)))
    if z is None:
        z = x * task._inv_state_scale
    if task._static_maps is None:
        q = task._struct_qdiag_half_scaled[task.variant] if several else task._qdiag_half_scaled
        energy = np.einsum("ij,ij->i", z, z * q)
    else:
        dev = static_offset(task, x, k, a, b)
        rates = x[:, 6 + task._n_p : 6 + task._n_p + task._n]
        w2h = task._struct_w2_half[task.variant] if several else task._w2_half
        energy = np.einsum("ij,ij->i", dev, dev * w2h) + 0.5 * np.einsum("ij,ij->i", rates, rates)
    return pe, energy


def static_offset(task, x, k, a=None, b=None):
    """eta - eta_s (n_envs, n), the laboratory's elastic coordinates less their static
    deflection at the attitude C = exp(-skew dphi) C0[k] of perturbation-coordinate states x
    (``dynamics.static_deflection``, for each env's structure): exact on the nonlinear
    dynamics (C g by Rodrigues' formula; a, b = sin t / t, (1 - cos t) / t^2 of |dphi| if
    known); on the perturbation dynamics to first order in dphi (C g = C0 g - dphi x C0 g),
    as the perturbation model's gravity terms are.  (That model's own rest state differs from
    it by a term of second order in the sag, from linearizing M(q)^-1 f about the sagging
    nominal: ~7e-7 J after roll20, 5e-4 E_ref.)"""
    phi = x[:, :3]
    g0 = task._at(task._gravity, k)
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
    maps = task._static_maps
    if len(maps) == 1:
        eta_s = maps[0][:, 0] + gb @ maps[0][:, 1:].T
    else:
        m = maps[task.variant]
        eta_s = m[:, :, 0] + np.einsum("eij,ej->ei", m[:, :, 1:], gb)
    return x[:, 3 : 3 + task._n] - eta_s


def measure(task, du, update=True):
    """Measure the batch after a step with the feedback ``du`` (n_envs, 5); ``update=False`` (at
    reset) leaves the settling counters alone.  Returns the record (a dict of per-copy arrays)."""
    x, z, finite = current(task)
    all_finite = bool(finite.all())
    if not all_finite:
        x = np.where(np.isfinite(x), x, 0.0)
        z = x * task._inv_state_scale
    k_now = task._k()
    k = task._step_index()
    pe, energy = pointing_and_energy(task, x, k, z)
    t = k_now * task.dt
    n_p = task._n_p
    om_err = x[:, 3 + n_p : 6 + n_p]
    if not task.feedforward:
        # the agent flies the slew: rate error relative to rest at the target
        om_err = om_err + task._at(task._om0, k)
    rew = task.reward
    unsettled = ~task.settled
    cur = task.curriculum
    tol, scale2 = cur.tolerance_deg, cur.spec_scale2  # 0.02 and 1 without a curriculum
    settle, nonfinite = update, False
    ok = finite & np.isfinite(pe) & np.isfinite(energy)
    if not ok.all():  # a non-finite state, error or energy: diverged, not settled
        nonfinite = ~ok
        settle = update & ok
        pe = np.where(np.isfinite(pe), pe, 180.0)
        energy = np.where(np.isfinite(energy), energy, 0.0)
    total = du + task._at(task._u0_start, np.maximum(k - 1, 0)) if task.feedforward else du.copy()
    effort = (total * total) @ task._inv_umax2
    count, newly_settled, diverged, reward, comps = rew.assess(
        task.in_spec_steps, unsettled, pe, energy, np.einsum("ij,ij->i", om_err, om_err), effort, np.log1p,
        tol, scale2, nonfinite, settle,
    )
    if update:
        task.in_spec_steps[:] = count
        task.settled |= newly_settled
    m = {
        "x": x,
        "z": z,
        "pointing_error_deg": pe,
        "elastic_energy_j": energy,
        "settled": task.settled.copy(),
        "newly_settled": newly_settled,
        "diverged": diverged,
        "time_s": t.astype(float),
        "command": total,
        "feedback": du.copy(),
        "reward": reward,
        "reward_components": dict(zip(TERMS, comps)),
        "maneuver_axis": task._man_axes[task.m_idx],
        "maneuver_angle_deg": task._man_angles[task.m_idx],
    }
    if cur.active:
        m["tolerance_deg"] = cur.tolerance_deg.copy()
    return m
