"""The structural-load cost of the ``challenge`` option's ``"loads"``
(:mod:`scole_gym.envs.challenge`): the mast-root bending moment and torsion and the reflector's
acceleration of every copy, against their limits
(:data:`~scole_gym.envs.structural_loads.LOAD_LIMITS`).  The root moments are rows of the
elastic coordinates (:func:`root_rows`, :func:`root_load_rows`); on the perturbation dynamics
the loads are rows of the state and the step's input, a table per structure (made when a copy
first flies it), on the nonlinear dynamics they are taken from its accelerations.
:class:`StructuralLoads` is the part of :class:`~scole_gym.envs.challenge.Challenge` that
computes them.
"""

from __future__ import annotations

import numpy as np

from ..physics.maneuver import bang_bang_rates

#: the structural loads' limits of the cost (``"loads"``): the mast-root bending moment (N m),
#: its torsion (N m) and the reflector's acceleration (m/s^2): about 1.5 times the peaks of the
#: zero-order bang-bang roll20 flown without feedback (10 modes; orbit:
#: 6.7e3 N m, 890 N m, 0.75 m/s^2; laboratory: 128 N m, of which 74 N m at rest under its own
#: weight at the reflector's offset, 17 N m, 1.1 m/s^2), so that the ideal slew is within them and
#: a harsher one is not; not a strength of the SCOLE mast, which no source at hand gives
LOAD_LIMITS = {
    "orbit": {"bending_nm": 1e4, "torsion_nm": 1.5e3, "accel_ms2": 1.0},
    "lab": {"bending_nm": 200.0, "torsion_nm": 25.0, "accel_ms2": 1.5},
}
_LOAD_KEYS = ("bending_nm", "torsion_nm", "accel_ms2")
#: the least copies of a batch whose loads' rows go into the perturbation batch's product
#: (:meth:`StructuralLoads.fused_load_rows`, every structure's table made with the batch); a smaller
#: batch (the single env) takes the gathered product of :meth:`StructuralLoads._table_product`,
#: whose tables are made as its copies first fly each structure
FUSED_LOADS_MIN_COPIES = 64


class StructuralLoads:
    """The structural loads' methods of :class:`~scole_gym.envs.challenge.Challenge` (a base of
    it): :meth:`loads` and the tables and rows it reads.  What they read and keep is the
    challenge's: ``_limits`` (the limits, in the order of ``_LOAD_KEYS``), the step's input
    (``applied``), and ``_load_rows`` and ``_acc_key`` / ``_acc_tables`` (made on first use;
    the tables are left out of a pickle)."""

    def loads(self, task, x, t, rows=None, fused=None):
        """The structural loads of perturbation-coordinate states ``x`` (of every copy, or of the
        copies ``rows``) at times ``t``, each on the structure it flies, and their cost: ``{"cost":
        (n,), the number of limits exceeded (0 to 3), "structural_loads": (n, 3), the mast-root
        bending moment (N m), its torsion (N m) and the reflector's acceleration (m/s^2)}``.

        The root moments are the root element's internal moments, ``EI w''`` and ``GJ theta'``
        at the root (:func:`root_load_rows`, the mode-displacement method) of the deflection
        (the laboratory's includes its sag under its weight); the acceleration is that of the
        reflector's c.m.: the nominal rigid slew's (:meth:`_nominal_acceleration`) plus the
        deviation from it (the reflector accelerometer's noise-free reading, ``observation.sensors``),
        without the orbit's own terms (the orbital rate's, ~1e-3 rad/s).  On the perturbation
        dynamics both are rows of the state and the step's input (:meth:`_load_tables`): one
        product a step.

        ``fused``: ``(La, stale)`` where the step's product gave every copy's loads (``La`` (n_envs,
        6), the rows of :meth:`fused_load_rows`; ``stale``, an index array or None: the copies whose
        rows it did not give, reset or moved to another structure since, or whose state was not
        finite, taken by the gathered product), for ``rows=None``."""
        tables = self._load_tables(task)
        if tables is None:
            L, acc = self._loads_of_sensors(task, x, t, rows)
        else:
            if fused is not None and rows is None:
                La, stale = fused
                if stale is not None and len(stale):
                    La = La.copy()
                    La[stale] = self._table_product(task, tables, x[stale], stale)
            else:
                La = self._table_product(task, tables, x, rows)
            L, acc = La[:, 3:], La[:, :3]
        out = np.empty((len(x), 3))
        out[:, 0] = np.hypot(L[:, 0], L[:, 1])
        np.abs(L[:, 2], out=out[:, 1])
        out[:, 2] = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        cost = (~(out <= self._limits)).sum(axis=1).astype(float)  # (a load that is not a number: over every limit)
        return {"cost": cost, "structural_loads": out}


    def _root_rows(self, task):
        """``(G, g0)`` of :func:`root_load_rows`, stacked over the task's structures."""
        key = id(task.models), len(task.models)
        if self._load_rows is None or self._load_rows[0] != key:
            G, g0 = zip(*(root_load_rows(m) for m in task.models))
            self._load_rows = key, np.stack(G), np.stack(g0)
        return self._load_rows[1:]

    def _loads_of_sensors(self, task, x, t, rows=None):
        """The root moments (n, 3) and the reflector c.m.'s acceleration (n, 3) of states ``x``
        (every copy's, or the copies ``rows``) at times ``t``: the root rows of the elastic
        coordinates, and the reflector accelerometer's noise-free reading of the simulators'
        accelerations (``observation.sensors``) plus the nominal slew's.  The nonlinear
        dynamics' path, and the definition that :meth:`_load_tables` gives in rows."""
        from .observation import sensors

        G, g0 = self._root_rows(task)
        eta = x[:, 3 : 3 + task.tables.n_modes]
        if len(G) == 1:
            L = eta @ G[0].T + g0[0]
        else:
            v = task.variant if rows is None else task.variant[rows]
            L = np.einsum("eij,ej->ei", G[v], eta) + g0[v]
        return L, sensors(task, x, t, None, rows)[:, 9:12] + self._nominal_acceleration(task, t, rows)

    def _load_tables(self, task):
        """The loads as rows of the perturbation model, a table per structure (made by
        :meth:`_load_table` when a copy first flies it: a list, None where not yet made); None
        on the nonlinear dynamics (its accelerations are not rows of the state).  Kept while
        the task's structures are."""
        key = id(task.models), len(task.models), id(task.sims), len(task.sims)
        if self._acc_key != key:
            from .simulators import PerturbationSim

            self._acc_key = key
            self._acc_tables = [None] * len(task.sims) if all(isinstance(s, PerturbationSim) for s in task.sims) else None
        return self._acc_tables

    def _load_table(self, task, v):
        """Structure ``v``'s table ``(n_maneuvers, max_steps + 1, 6, n_x + 6)``: at step k of
        maneuver j, the rows that give from ``[x, du, 1]`` the reflector c.m.'s acceleration (3:
        the reflector accelerometer's readings of the model's accelerations,
        ``observation.sensors``, and the nominal rigid slew's, :meth:`_nominal_acceleration`, in
        the last column), then the root moments (3: :func:`root_load_rows`, the sag's in the
        last column)."""
        from .sensors import sensor_readings

        tables = self._acc_tables
        if tables[v] is not None:
            return tables[v]
        sim = task.sims[v]
        G, g0 = self._root_rows(task)
        steps = np.arange(task.max_steps + 1)
        n_x, n_w, n = sim.n_x, sim.n_x - 3 - sim.pm.n_p, task.tables.n_modes
        # the accelerometer's reading is linear in the accelerations, whatever the state: its rows
        R = sensor_readings(task.problems[0], np.zeros((n_w, n_x)), np.eye(n_w), np.zeros(n_w),
                            model=task.models[v])[:, 9:12].T
        T = np.zeros((len(sim.pms), len(steps), 6, n_x + 6))
        for j, pm in enumerate(sim.pms):
            A, B, d = pm.grid_coefficients(keep=False)  # (the table keeps what it needs of them)
            kk = np.minimum(steps, pm.n_steps)
            T[j, :, :3, :n_x] = R @ A[kk][:, n_x - n_w :]
            T[j, :, :3, n_x : n_x + 5] = R @ B[kk][:, n_x - n_w :]
            nominal = nominal_acceleration(task, np.full(len(steps), j), steps * task.dt)
            T[j, :, :3, -1] = d[kk][:, n_x - n_w :] @ R.T + nominal
        T[:, :, 3:, 3 : 3 + n] = G[v]
        T[:, :, 3:, -1] = g0[v]
        tables[v] = T
        return T

    def fused_load_rows(self, task, v, j, k0, M):
        """The loads' rows (K, 6, n_x + 6) on ``[1, du, x]`` before a step of structure ``v``'s
        maps ``M`` (K, n_x, n_x + 6) of maneuver ``j`` at the steps ``k0`` to ``k0 + K - 1``: the
        rows of :meth:`_load_table` at the step after (its state ``M @ [1, du, x]``, its input
        ``du``), the extra outputs of the perturbation batch's product
        (:class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`'s ``extra``): the loads of
        a copy that stays on its structure, to the rounding of the products."""
        self._load_tables(task)
        T = self._load_table(task, v)[j]
        n_x = M.shape[1]
        Tn = T[np.minimum(k0 + np.arange(len(M)) + 1, task.max_steps)]
        E = np.matmul(Tn[:, :, :n_x], M)
        E[:, :, 1:6] += Tn[:, :, n_x : n_x + 5]
        E[:, :, 0] += Tn[:, :, n_x + 5]
        return E

    def _table_product(self, task, tables, x, rows=None):
        """The loads' rows of :meth:`_load_tables` times ``[x, du, 1]`` (n, 6) of states ``x``
        (every copy's, or the copies ``rows``), each copy on its maneuver, step and structure:
        one gathered product (one GEMM where the copies are in lockstep on one map)."""
        idx = slice(None) if rows is None else np.asarray(rows)
        k = np.minimum(task.k[idx], task.max_steps)
        m = task.m_idx[idx]
        du = self.applied(task.last_du)
        du = np.broadcast_to(du, (task.n_envs, 5))[idx]
        aug = np.concatenate([x, du, np.ones((len(x), 1))], axis=1)
        if len(tables) == 1:
            return _rows_times(self._load_table(task, 0), m, k, aug)
        v = task.variant[idx]
        if len(x) <= 32:  # a few copies (a step's resets, say): each one's rows, gathered
            Tr = np.stack([self._load_table(task, vi)[mi, ki] for vi, mi, ki in zip(v.tolist(), m.tolist(), k.tolist())])
            return np.einsum("nij,nj->ni", Tr, aug)
        out = np.empty((len(x), 6))
        for j in np.unique(v).tolist():
            sel = v == j
            out[sel] = _rows_times(self._load_table(task, j), m[sel], k[sel], aug[sel])
        return out

    def _nominal_acceleration(self, task, t, rows=None):
        """:func:`nominal_acceleration` of every copy (or of the copies ``rows``) at times ``t``."""
        return nominal_acceleration(task, task.m_idx if rows is None else task.m_idx[rows], t)


def _rows_times(T, m, k, aug):
    """Each copy's rows ``T[m, k]`` times its ``aug``: one GEMM where the copies are in lockstep
    on one maneuver, else a gathered product."""
    if len(k) and k.min() == k.max() and m.min() == m.max():
        return aug @ T[m[0], k[0]].T
    return np.einsum("nij,nj->ni", T[m, k], aug)


def fused_extra_rows(task, los, loads):
    """The ``extra`` rows function of a perturbation batch
    (:class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`; :meth:`SlewTask._fused_rows
    <scole_gym.envs.task.SlewTask._fused_rows>`): ``extra(s, j, k0, M)``, for structure ``s``,
    maneuver ``j`` and the maps ``M`` from step ``k0``, the rows of the linear outputs of the state
    after the step that the batch's product gives beside it: with ``los`` the LOS vector of the
    structure flown (``los_base + los_phi @ eta``, 3 columns), then with ``loads`` the loads' rows
    (6 columns, :meth:`StructuralLoads.fused_load_rows`)."""
    n = task.tables.n_modes
    tb, ch = task.tables, task.challenge

    def extra(s, j, k0, M):
        parts = []
        if los:  # the next state's eta is rows 3 : 3 + n of M @ [1, du, x]
            E = np.matmul(tb.struct_los_phi[s], M[:, 3 : 3 + n, :])
            E[:, :, 0] += tb.struct_los_base[s]
            parts.append(E)
        if loads:
            parts.append(ch.fused_load_rows(task, s, j, k0, M))
        return np.concatenate(parts, axis=1)
    return extra


def nominal_acceleration(task, m_idx, t):
    """The reflector c.m.'s acceleration (body axes, m/s^2) in the nominal rigid slews of the
    task's maneuvers ``m_idx`` (n,) at times ``t``: ``w' x r + w x (w x r)``, ``r`` from the
    point it turns about (in orbit the c.m., in the laboratory the joint B), of the nominal model."""
    dyn = task.nominal_model.dynamics
    if task.nominal_model.config == "orbit":
        r = dyn.los_base - dyn.S0 / dyn.m
    else:
        r = dyn.los_base - task.nominal_model.joint_position
    w, wd = bang_bang_rates([p.maneuver for p in task.problems], m_idx, t)
    return np.cross(wd, r) + np.cross(w, np.cross(w, r))


def root_rows(model):
    """(3, ndof): the mast-root moments about body x, y and z (N m; the moments the shuttle
    applies to the mast's root, which hold it deflected) of the appendage's finite-element
    coordinates q (:func:`~scole_gym.physics.structure.discretize_appendage`): the root element's
    stiffness rows at its root node, which are its internal moments there, ``EI w''(0)`` and
    ``GJ theta'(0)``, exactly, for its cubic and linear shape functions."""
    from ..physics.structure import _bending_stiffness

    p = model.params
    le = p.mast_length / p.n_elements
    R = np.zeros((3, model.mode_shapes.shape[0]))  # node 1's dofs: ux, theta_y, uy, theta_x, theta_z
    kb_y = _bending_stiffness(p.mast_ei_y, le)  # uy, theta_x: the moment about x
    R[0, 2], R[0, 3] = kb_y[1, 2], kb_y[1, 3]
    kb_x = _bending_stiffness(p.mast_ei_x, le)  # ux, theta_y (w' = -theta_y): the moment about y
    R[1, 0], R[1, 1] = -kb_x[1, 2], kb_x[1, 3]
    R[2, 4] = -p.mast_gj / le  # theta_z: the torsion
    return R


def root_load_rows(model):
    """``(G, g0)``: the mast-root moments (:func:`root_rows`) of a structure's elastic
    coordinates, ``G @ eta + g0``: the rows times the mode shapes, and ``g0`` the laboratory's
    sag under its own weight (``model.static_deflection``, about which its modes are; zero in
    orbit)."""
    R = root_rows(model)
    q0 = getattr(model, "static_deflection", None)
    g0 = np.zeros(3) if q0 is None else R @ q0
    return R @ model.mode_shapes, g0
