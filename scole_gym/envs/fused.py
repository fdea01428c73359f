"""The single environment's fused maps over the perturbation simulator: :class:`FusedMap`.

For a batch of one, each step's affine map of :class:`~scole_gym.envs.simulators.PerturbationSim`,
``x_next = M[k] @ [1, du, x]``, is extended by the rows of the task's linear outputs (the LOS
vector, the total command, in the laboratory eta - eta_s) into one map ``G[k]`` per step and
maneuver, so that a step is one matrix-vector product from one of two buffers
``[1, du, x, outputs]`` into the other (:meth:`FusedMap.step_one`), and the ``[1, du]`` slots are
never computed.  :func:`fuse` makes it for a simulator, which then keeps its state in the current
buffer (its ``x`` and its batched step read it there) and its per-step maps as views of the
fused ones (no second copy).  :class:`~scole_gym.envs.fast_step.FastStepper` makes it and steps
it; what the step reads is bound once (memoryviews, lists of row views).
"""

from __future__ import annotations

import numpy as np

from ..pickling import RebindsViews

__all__ = ["FusedMap", "fuse"]


def _fused_maps(Ms, state_rows, step_rows, next_rows):
    """``G`` of each maneuver: its maps ``M`` (K x n_x x (n_x + 6)), then ``state_rows`` (r x
    (n_x + 1), on ``[x_next, 1]``), then its ``step_rows`` (K x r2 x (n_x + 6), on ``[1, du, x]``
    itself), then its ``next_rows`` if given (K x r3 x (n_x + 1), per step on ``[x_next, 1]``);
    cut where the maps are the same from some step on."""
    n_x = state_rows.shape[1] - 1
    Gs = []
    for j, M in enumerate(Ms):
        on_next = np.einsum("ij,kjl->kil", state_rows[:, :n_x], M)
        on_next[:, :, 0] += state_rows[:, n_x]
        blocks = [M, on_next, step_rows[j]]
        if next_rows is not None:  # per-step rows on [x_next, 1] (K x r3 x (n_x + 1)), last
            extra = np.einsum("kij,kjl->kil", next_rows[j][:, :, :n_x], M)
            extra[:, :, 0] += next_rows[j][:, :, n_x]
            blocks.append(extra)
        G = np.concatenate(blocks, axis=1)
        # where the maps are the same from some step on (the laboratory after the maneuver: no
        # orbit), one copy serves every later step (less memory, and it stays in the cache)
        changes = np.flatnonzero(np.any(G[1:] != G[:-1], axis=(1, 2)))
        k_const = int(changes[-1]) + 1 if len(changes) else 0
        if k_const < len(G) - 1:
            G = G[: k_const + 1].copy()
        Gs.append(G)
    return Gs


def fuse(sim, state_rows, step_rows, next_rows=None, n_scratch=0):
    """Fuse ``sim`` (a :class:`~scole_gym.envs.simulators.PerturbationSim` of one env) with its
    outputs: ``sim.fused`` becomes a :class:`FusedMap` of the maps ``G[k]`` that take
    ``aug = [1, du, x]`` to ``[x_next, outputs]`` (the rows: :func:`_fused_maps`; ``step_rows``
    and ``next_rows`` are lists, one per maneuver), its buffers ``[1, du, x, outputs]`` then
    ``n_scratch`` entries for the caller that the product does not write; the simulator's state
    moves into the current buffer and its maps become views of the fused ones.  Returns the map."""
    if len(sim.k) != 1:
        raise ValueError(f"the fused maps are for a simulator of one env, got n_envs={len(sim.k)}")
    Gs = _fused_maps(sim.maps(), state_rows, step_rows, next_rows)
    bufs = np.zeros((2, 6 + Gs[0].shape[1] + n_scratch))
    bufs[:, 0] = 1.0
    bufs[:, 6 : sim.n_x + 6] = sim.x[0]
    m0 = sim.m0 if sim.m0 is not None else int(sim.m_idx[0])
    sim.fused = FusedMap(Gs, bufs, sim.n_x, sim.k, m0)
    sim.take_fused_maps()
    return sim.fused


class FusedMap(RebindsViews):
    """The fused maps ``Gs`` (one per maneuver, each (K, rows, n_x + 6)) and the two buffers
    ``bufs`` of a simulator of one env: :attr:`step_one` steps from buffer ``cur`` into the other;
    ``aug`` is the current buffer's ``[1, du, x]`` as a batch of one (the simulator's state),
    ``du_slots`` the buffers' du slots and ``k_slot`` the step index (the simulator's ``k``), as
    memoryviews (an item assignment of a Python float is ~5x cheaper than numpy's)."""

    #: what a copy or a pickle drops (views of ``Gs``, ``bufs`` and ``k``) and :meth:`_bind_views` makes again
    _VIEWS = ("_G_rows_all", "_flips", "du_slots", "k_slot", "_aug2", "aug", "step_one")

    def __init__(self, Gs, bufs, n_x, k, m):
        self.Gs, self.bufs, self.n_x = Gs, bufs, n_x
        self.k = k  # the simulator's step index array (one entry), shared
        self.cur = 0
        self.m = m  # the maneuver the maps are bound to
        self._bind_views()

    def _bind_views(self):
        bufs, n_x = self.bufs, self.n_x
        self._G_rows_all = [list(G) for G in self.Gs]  # each step's map as its own view (a list is faster to index)
        n_out = self.Gs[0].shape[1]
        out1 = (bufs[0, 6 : 6 + n_out], bufs[1, 6 : 6 + n_out])
        aug1 = (bufs[0, : n_x + 6], bufs[1, : n_x + 6])
        self.du_slots = (memoryview(bufs[0, 1:6]), memoryview(bufs[1, 1:6]))
        self.k_slot = memoryview(self.k)
        self._aug2 = (bufs[0:1, : n_x + 6], bufs[1:2, : n_x + 6])
        self.aug = self._aug2[self.cur]
        # from buffer cur: the product's input and output, the next batch view and index
        self._flips = [(aug1[c], out1[1 - c], self._aug2[1 - c], 1 - c) for c in (0, 1)]
        self.select(self.m)

    def select(self, m):
        """Bind the step (:attr:`step_one`) to maneuver ``m``'s maps."""
        self.m = m
        self.step_one = self._make_step_one(self._G_rows_all[m])

    def state_maps(self):
        """The simulator's per-step maps of each maneuver, views of the fused ones (their first
        n_x rows)."""
        return [G[:, : self.n_x, :] for G in self.Gs]

    def _make_step_one(self, G_rows):
        """``step_one(k)``, the step from step ``k`` (``k_slot[0]``) by the maps ``G_rows`` (one
        maneuver's, a list of row views), the feedback already in ``du_slots[cur]``: it returns
        the index of the buffer that now holds ``[1, du (of the next step), x_next, outputs]``
        (the new ``cur``).  A closure: what it reads is bound once, as its own variables."""
        flips, k_slot, k_last, fused = self._flips, self.k_slot, len(G_rows) - 1, self

        def step_one(k):
            src, dst, aug, nxt = flips[fused.cur]
            G_rows[k if k < k_last else k_last].dot(src, dst)
            fused.cur = nxt
            fused.aug = aug
            k_slot[0] = k + 1
            return nxt

        return step_one

    def _rebind_views(self):
        self._bind_views()
