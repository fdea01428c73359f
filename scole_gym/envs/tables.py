"""The task's tables: :class:`TaskTables` (``task.tables`` of a
:class:`~scole_gym.envs.task.SlewTask`), what the measurement (:mod:`scole_gym.envs.measure`),
the observation (:mod:`scole_gym.envs.observation`) and the single env's fast step
(:mod:`scole_gym.envs.fast_step`) read of the task: each maneuver's per-step nominal tables,
the state's layout and the measurement's weights, and each structure's geometry, made once when
the task is set up, so that a step needs no trigonometry.

The task's other modules read these fields and no private attribute of the task
(tests/test_private_attributes.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class TaskTables:
    """The tables of a task's ``M`` maneuvers (``task.problems``, each ``K + 1 = max_steps + 1``
    steps), of its state (``n_x = 6 + 2 n_p``) and of its ``S`` structures (``task.models``).

    Made by :meth:`build` (the maneuvers' tables and the weights) and :meth:`with_structures`
    (the structures', each time the task builds its simulators).  The fields are not assigned
    again (frozen); the per-maneuver arrays' rows are written in place where a continuous
    distribution draws a slot's maneuver at a copy's reset (``SlewTask.reset``).  Copy ``i``
    flies maneuver ``task.m_idx[i]`` on structure ``task.variant[i]``; a maneuver's row of step
    ``k`` is ``table[m][k]`` (:func:`~scole_gym.envs.measure.table_rows`).
    """

    # ---- each maneuver's per-step nominal tables (M, K + 1, ...) and its entries (M, ...) ----
    #: the feedback's lower limits (M, K + 1, 5): the command's limits less the nominal command
    du_lo: np.ndarray
    #: the feedback's upper limits (M, K + 1, 5)
    du_hi: np.ndarray
    #: the nominal command at the start of each interval (M, K + 1, 5)
    u0_start: np.ndarray
    #: the nominal attitude (body from inertial axes) at each step (M, K + 1, 3, 3)
    C0: np.ndarray
    #: the nominal body rate (rad/s) at each step (M, K + 1, 3)
    om0: np.ndarray
    #: the target LOS in nominal body axes at each step (M, K + 1, 3)
    tgt_body: np.ndarray
    #: reference ``"none"``: the nominal attitude relative to the target at each step (M, K + 1, 3, 3)
    C0_rel: np.ndarray
    #: the laboratory: gravity in nominal body axes at each step, ``C0 g`` (M, K + 1, 3); None in orbit
    gravity: np.ndarray | None
    #: each maneuver's duration (s) (M,)
    durations: np.ndarray
    #: the target LOS (inertial axes) of each maneuver (M, 3)
    target_los: np.ndarray
    #: the observation's target entries of each maneuver (``observe_target``): the rotation vector
    #: of the slew (axis times angle, rad) over pi (M, 3), float32
    target_obs: np.ndarray
    #: each maneuver's ``((x, y, z), angle_deg)`` (:func:`~scole_gym.envs.maneuvers.maneuver_pair`), a list
    pairs: list
    #: ``info["maneuver"]["axis"]`` of each maneuver (M, 3)
    axes: np.ndarray
    #: ``info["maneuver"]["angle_deg"]`` of each maneuver (M,)
    angles_deg: np.ndarray

    # ---- the state's layout and the measurement's weights (of the nominal model) -------------
    #: the elastic modes (``model.n_modes``): the state's entries ``3 : 3 + n_modes`` (the modal
    #: coordinates eta) and ``6 + n_p : 6 + n_p + n_modes`` (their rates)
    n_modes: int
    #: the elastic coordinates (``dynamics.n_p``: the modes and, in the laboratory, the cable's):
    #: the state is ``[dphi (3), eta (n_p), omega (3), eta rates (n_p)]``
    n_p: int
    #: the observation's target entries: 3 with ``observe_target``, else 0
    n_target: int
    #: the elastic energy's weights (n_x,): the orbit's energy is ``sum(qdiag_half * x^2)``
    qdiag_half: np.ndarray
    #: half the squared modal frequencies, ``0.5 w^2`` (n_modes,)
    w2_half: np.ndarray
    #: ``1 / state_scale`` (n_x,): the scaled deviation ``z = x * inv_state_scale``
    inv_state_scale: np.ndarray
    #: the elastic energy's weights on z: ``qdiag_half * state_scale^2`` (n_x,)
    qdiag_half_scaled: np.ndarray
    #: the rows that take a state to dphi and to the LOS vector less its constant part, each
    #: extended to the rows 0, 1, 2, 0, 1 (10, n_x): a cross product's rolled rows are slices
    pr_rows: np.ndarray
    #: ``z^2 @`` these (n_x, 3): the squared norm of z, (the orbit) the energy and the squared
    #: rate deviation (rad/s)^2, in one product
    sq_energy_weights: np.ndarray
    #: the effort's weights ``1 / u_max^2`` (5,)
    inv_umax2: np.ndarray

    # ---- each structure's (S: the nominal and any variants; :meth:`with_structures`) ---------
    #: the laboratory: each structure's static deflection map (S, n_modes, 4), ``eta_s = map @ [1,
    #: C g]`` (``dynamics.static_deflection_map``); None in orbit
    static_maps: np.ndarray | None = None
    #: each structure's LOS at rest (S, 3) (``dynamics.los_base``)
    struct_los_base: np.ndarray | None = None
    #: each structure's LOS rows of the modal coordinates (S, 3, n_modes) (``dynamics.los_phi``)
    struct_los_phi: np.ndarray | None = None
    #: each structure's ``0.5 w^2`` (S, n_modes)
    struct_w2_half: np.ndarray | None = None
    #: each structure's :attr:`qdiag_half_scaled` (S, n_x)
    struct_qdiag_half_scaled: np.ndarray | None = None

    @classmethod
    def build(cls, problems, pairs, model):
        """The tables of the maneuvers ``problems`` (:class:`~scole_gym.envs.problem.SlewProblem`,
        one layout and episode length), their ``pairs`` (:attr:`pairs`) and the weights of the
        nominal ``model``; no structure's yet (:meth:`with_structures`)."""
        P = problems
        dyn = model.dynamics
        p0 = P[0]
        C0 = np.stack([p.C0_table for p in P])
        n, n_p = model.n_modes, dyn.n_p
        state_scale = p0.state_scale
        # elastic energy = 0.5 sum(qdiag * x^2)
        qdiag = np.zeros(6 + 2 * n_p)
        qdiag[3 : 3 + n] = model.modal_frequencies_rad**2
        qdiag[6 + n_p : 6 + n_p + n] = 1.0
        qdiag_half = 0.5 * qdiag
        qdiag_half_scaled = qdiag_half * state_scale**2  # energy from z = x / scale
        pr_rows = np.zeros((10, 6 + 2 * n_p))
        for j, c in enumerate((0, 1, 2, 0, 1)):
            pr_rows[j, c] = 1.0
            pr_rows[5 + j, 3 : 3 + n] = dyn.los_phi[c]
        rate_w = np.zeros_like(qdiag_half)
        rate_w[3 + n_p : 6 + n_p] = state_scale[3 + n_p : 6 + n_p] ** 2
        return cls(
            du_lo=np.stack([p.du_lo for p in P]),
            du_hi=np.stack([p.du_hi for p in P]),
            u0_start=np.stack([p.u0_start for p in P]),
            C0=C0,
            om0=np.stack([p.om0_table for p in P]),
            tgt_body=np.stack([p.tgt_body for p in P]),
            C0_rel=np.stack([p.C0_table @ p.maneuver.dcm(p.maneuver.duration + 1.0).T for p in P]),
            # the laboratory: the energy is that of the vibration about the static deflection at
            # the current attitude, eta_s = map @ [1, C g] (dynamics.static_deflection); the
            # weight in nominal body axes C0 g per step, rotated by the attitude error at each
            # measurement
            gravity=None if dyn.static_deflection_map is None else C0 @ dyn.g_inertial,
            durations=np.array([p.maneuver.duration for p in P]),
            target_los=np.stack([model.target_los(p.target_maneuver) for p in P]),
            target_obs=np.stack([np.asarray(p.target_maneuver.axis) * p.target_maneuver.angle / math.pi for p in P]
                                ).astype(np.float32),
            pairs=list(pairs),
            axes=np.array([a for a, _ in pairs]),
            angles_deg=np.array([t for _, t in pairs]),
            n_modes=n,
            n_p=n_p,
            n_target=p0.n_target,  # (the problem's layout: every maneuver's is the same)
            qdiag_half=qdiag_half,
            w2_half=0.5 * model.modal_frequencies_rad**2,
            inv_state_scale=1.0 / state_scale,
            qdiag_half_scaled=qdiag_half_scaled,
            pr_rows=pr_rows,
            sq_energy_weights=np.stack([np.ones_like(qdiag_half), qdiag_half_scaled, rate_w], axis=1),
            inv_umax2=1.0 / p0.u_max**2,
        )

    def with_structures(self, models, state_scale):
        """These tables with the structures ``models`` (the task's, in the order of
        ``task.sims``; ``state_scale``: the problems' scale of the state, ``1 / inv_state_scale``):
        each one's own geometry and frequencies, for what the task measures of the structure that
        flies (its LOS and vibration energy) where there are several (structural variants), and
        (the laboratory) its static deflection."""
        w2 = np.stack([m.modal_frequencies_rad**2 for m in models])
        qd = np.zeros((len(models), len(self.qdiag_half)))
        qd[:] = self.qdiag_half
        qd[:, 3 : 3 + self.n_modes] = 0.5 * w2
        return dataclasses.replace(
            self,
            static_maps=None if self.gravity is None else np.stack([m.dynamics.static_deflection_map for m in models]),
            struct_los_base=np.stack([m.dynamics.los_base for m in models]),
            struct_los_phi=np.stack([m.dynamics.los_phi for m in models]),
            struct_w2_half=0.5 * w2,
            struct_qdiag_half_scaled=qd * state_scale**2,
        )
