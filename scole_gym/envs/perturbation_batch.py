"""The perturbation model's step for a whole batch: :class:`PerturbationBatch`.

Each copy of a batch flies its own structure (a structural variant), its own maneuver of the
library and its own step of the episode, so its map ``x_next = M[k] @ [1, du, x]`` is one of
(structures x maneuvers x steps).  :class:`PerturbationBatch` holds every map once, transposed
and contiguous in one array (``MT``: the row-major GEMM's operand), and steps the copies in
classes of equal maps:

* every copy on one map (one maneuver in lockstep, the common case): one GEMM;
* classes of at least :data:`GROUP_ROWS` copies on one map (a library in lockstep; the
  laboratory's holds, whose maps stop changing after the maneuver): one stacked GEMM over a grid
  of the classes' rows (each padded with its first copy);
* the other copies (ones that reset at steps of their own): one batched product, each copy with
  its own map, gathered.

The classes are found (a sort of the copies' map indices) only when they may have changed and
otherwise carried, since copies on one map stay on one map: after a reset of ``GROUP_ROWS``
copies or more, where ``GROUP_ROWS`` of the per-copy product's copies have reached their
maneuver's last distinct map (where they could share one), or where the step counters were set
from outside.  A reset of fewer copies (:meth:`assign`) puts them in the per-copy product --
their former class still steps them, and the product, last, writes their rows -- so that its
cost is in proportion to them.

A structure of a stiffness drift's chain (:mod:`scole_gym.envs.randomizer`) holds the maps of
its segment alone, from its simulator's ``first_step`` on; the copies fly it only there, so its
maps are indexed from that step.

The state lives in one array ``aug = [1, du, x]`` (n_envs, n_x + 6) and the step counter in
``k``, which every structure's :class:`~scole_gym.envs.simulators.PerturbationSim` shares (so
``sim.x``, ``sim.k`` and ``sim.reset`` read and write them): a copy's row is its state on the
structure it flies.
"""

from __future__ import annotations

import numpy as np

__all__ = ["GROUP_ROWS", "PerturbationBatch"]

#: the least copies of one map stepped by a GEMM of their own (below it the per-copy product
#: is cheaper per copy; docs/performance.md)
GROUP_ROWS = 24


def _last_change(M):
    """The first step ``kc`` of a map table (K, ...) from which its maps are the same bit for bit
    (K - 1 where the last two differ)."""
    if len(M) < 2:
        return 0
    bits = M.reshape(len(M), -1).view(np.int64)
    differs = np.flatnonzero(~(bits[:-1] == bits[-1]).all(axis=1))
    return int(differs[-1]) + 1 if len(differs) else 0


class PerturbationBatch:
    """The batched step of the simulators ``sims`` (one :class:`~scole_gym.envs.simulators.PerturbationSim`
    per structure, each with the maps of every maneuver of the library); ``variant`` and
    ``m_idx``: the task's arrays of each copy's structure and maneuver (read at :meth:`assign`)."""

    def __init__(self, sims, variant, m_idx):
        s0 = sims[0]
        self.n_x = s0.n_x
        self.n_man = len(s0.pms)
        blocks, offsets, ends = [], [], []
        off = 0
        for sim in sims:
            k0 = sim.__dict__.get("first_step", 0)  # (a drift's chain: maps from that step on, the copies there)
            for M in sim.maps():
                kc = _last_change(M)
                blocks.append(np.swapaxes(M[: kc + 1], 1, 2))
                offsets.append(off - k0)
                ends.append(off + kc)
                off += kc + 1
        #: every distinct map, transposed: ``x_next = aug @ MT[g]`` for map index g
        self.MT = np.ascontiguousarray(np.concatenate(blocks))
        self._offsets = np.array(offsets, dtype=np.int64)
        self._ends = np.array(ends, dtype=np.int64)
        self.variant, self.m_idx = variant, m_idx
        self.aug = s0.aug  # (its own array: a batch's simulators are not fused)
        self.k = s0.k
        for sim in sims:  # one state for every structure's simulator; the maps are held here
            sim.share_state(self.aug, self.k)
            sim.drop_maps()
        n = len(self.k)
        self._next = np.empty((n, self.n_x))
        self._base = np.zeros(n, dtype=np.int64)  # each copy's first map index
        self._end = np.zeros(n, dtype=np.int64)  # and its last (distinct) one
        self._dirty = True
        self.assign(np.arange(n))

    def assign(self, idx):
        """Take up the structure and maneuver of the copies ``idx`` (after their reset, their step
        counters 0): a few copies join the per-copy product (their former class steps them
        too, and the product then writes their rows), many or a batch in lockstep make the
        classes be found again at the next step."""
        idx = np.asarray(idx, dtype=np.int64)
        blk = self.variant[idx] * self.n_man + self.m_idx[idx]
        self._base[idx] = self._offsets[blk]
        self._end[idx] = self._ends[blk]
        if self._dirty or len(idx) >= GROUP_ROWS:
            self._dirty = True
            return
        self._g[idx] = np.minimum(self._base[idx] + self.k[idx], self._end[idx])
        self._k_seen[idx] = self.k[idx]
        new = idx[~self._in_rest[idx]]
        if len(new):
            self._in_rest[new] = True
            self._rest = new.copy() if self._rest is None else np.concatenate([self._rest, new])
            self._n_joined += len(new)
            if self._n_joined >= GROUP_ROWS:  # enough to make a class, or to leave much work stale
                self._dirty = True

    def regroup(self):
        """Find the classes again at the next step (after :meth:`assign` moved every copy, say:
        they may share a map again)."""
        self._dirty = True

    def _partition(self):
        """Find the classes of copies on one map: ``_g0`` (every copy on one map), else ``_grid``
        (one row per class of at least :data:`GROUP_ROWS` copies, padded with its first copy's
        index) with ``_grid_g`` (their maps), and ``_rest`` (the other copies)."""
        n = len(self.k)
        g = np.minimum(self._base + self.k, self._end)
        self._g = g
        self._k_seen = self.k.copy()
        self._dirty = False
        self._n_joined = 0
        self._in_rest = np.zeros(n, dtype=bool)
        self._grid = self._rest = None
        # copies of one maneuver meet on its last distinct map (the laboratory's hold): watched, and
        # found again once GROUP_ROWS of the rest are there
        self._watch_end = bool((self._end > self._base).any())
        self._n_rest_at_end = 0
        if n == 1 or g.min() == g.max():
            self._g0 = int(g[0])  # one map for every copy
            self._g0_end = int(self._end[0])
            return
        self._g0 = None
        order = np.argsort(g, kind="stable")
        gs = g[order]
        starts = np.flatnonzero(np.r_[True, gs[1:] != gs[:-1]])
        sizes = np.diff(np.r_[starts, n])
        big = sizes >= GROUP_ROWS
        if big.any():
            cap = int(sizes[big].max())
            grid = np.empty((int(big.sum()), cap), dtype=np.int64)
            for j, (s0, m) in enumerate(zip(starts[big].tolist(), sizes[big].tolist())):
                grid[j, :m] = order[s0 : s0 + m]
                grid[j, m:] = order[s0]  # (a copy twice: the same row, the same result)
            self._grid = grid
            self._grid_g = g[grid[:, 0]]
            self._grid_end = self._end[grid[:, 0]]
            self._grid_out = np.empty(grid.shape + (self.n_x,))
        in_small = np.repeat(~big, sizes)  # (in the sorted order: the rest by map index, for the gather)
        if in_small.any():
            self._rest = order[in_small]
            self._in_rest[self._rest] = True
            self._n_rest_at_end = int(np.count_nonzero(g[self._rest] == self._end[self._rest]))

    @property
    def next_state(self):
        """The state that the last :meth:`step` wrote, every copy's row (n_envs, n_x), as one
        contiguous array (the state ``aug[:, 6:]`` is a strided view): this batch's buffer, valid
        until the next step and blind to resets since (whose rows the caller writes in)."""
        return self._next

    def step(self, du):
        """One control interval of every copy with the feedback ``du`` (n_envs, 5)."""
        aug, k, MT, nxt = self.aug, self.k, self.MT, self._next
        aug[:, 1:6] = du
        if self._dirty or not np.array_equal(k, self._k_seen):  # a reset, or counters set from outside
            self._partition()
        g = self._g
        if self._g0 is not None:  # every copy (but the ones joined since: the rest) on one map
            np.matmul(aug, MT[self._g0], out=nxt)
            self._g0 = min(self._g0 + 1, self._g0_end)
        grid = self._grid
        if grid is not None:
            out = self._grid_out
            np.matmul(aug[grid], MT[self._grid_g], out=out)
            nxt[grid] = out
            np.minimum(self._grid_g + 1, self._grid_end, out=self._grid_g)
        rest = self._rest
        if rest is not None:  # last: it writes the rows of the copies that joined it
            g_rest = g[rest]
            nxt[rest] = np.matmul(aug[rest][:, None, :], MT[g_rest])[:, 0, :]
        aug[:, 6:] = nxt
        k += 1
        self._k_seen += 1
        if rest is not None:  # (the others' map indices are their class's; found again at a partition)
            g[rest] = np.minimum(g_rest + 1, self._end[rest])
        if self._watch_end and rest is not None:
            n_end = int(np.count_nonzero(g_rest + 1 >= self._end[rest]))
            if n_end - self._n_rest_at_end >= GROUP_ROWS:
                self._dirty = True
