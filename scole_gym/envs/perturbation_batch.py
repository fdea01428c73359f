"""The perturbation model's step for a whole batch: :class:`PerturbationBatch`.

Each copy of a batch flies its own structure (a structural variant), its own maneuver of the
library and its own step of the episode, so its map ``x_next = M[k] @ [1, du, x]`` is one of
(structures x maneuvers x steps).  :class:`PerturbationBatch` holds every map once, transposed
and contiguous in one array (``MT``: the row-major GEMM's operand), and steps the copies in
cohorts of equal maps:

* in cohorts, the copies on one map: copies that reset together on one maneuver and structure
  stay on one map (their step counters and maps advance together), so a cohort is found once
  and kept;
* the main cohort (every copy in lockstep on one maneuver, the common case; else one of at
  least half the batch) by one GEMM of the whole batch, first;
* the other cohorts binned by size, each bin padded to a size of its own (:func:`_bins`), one
  stacked product a bin (:func:`numpy.matmul` over (cohorts, size, n_x + 6) against the cohorts' maps), after
  the main one, whose rows of their copies they overwrite: a map is read once per cohort, not
  once per copy.

The cohorts are found (a sort of the copies' map indices) at the first step, after a reset of
:data:`GROUP_ROWS` copies or more, where many cohorts have met on a maneuver's last distinct
map (the laboratory's hold, whose maps stop changing), where the slots left empty by resets
add up to a quarter of the batch, where the main cohort keeps fewer than a quarter of it, or
where the step counters were set from outside.  A reset of fewer copies (:meth:`assign`) empties
their slots (they then point at a scratch row) and makes new cohorts of them: its cost is in
proportion to them.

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

#: the least copies reset at once that make the cohorts be found again (fewer join as new cohorts)
GROUP_ROWS = 24


def _bins(sizes):
    """Each cohort's bin, the padded size that holds it: a power of two up to 8 copies, then a
    multiple of 8 (at most 7 empty rows a cohort: a library's cohorts of 20-45 copies in 4 bins)."""
    sizes = np.maximum(sizes, 1)
    return np.where(sizes <= 8, np.left_shift(1, np.ceil(np.log2(sizes)).astype(np.int64)), (sizes + 7) // 8 * 8)


def _last_change(M):
    """The first step ``kc`` of a map table (K, ...) from which its maps are the same bit for bit
    (K - 1 where the last two differ)."""
    if len(M) < 2:
        return 0
    bits = M.reshape(len(M), -1).view(np.int64)
    differs = np.flatnonzero(~(bits[:-1] == bits[-1]).all(axis=1))
    return int(differs[-1]) + 1 if len(differs) else 0


class _Bin:
    """The cohorts of one padded size: ``rows`` (C, size) the copies of each (an empty slot: the
    scratch row, n_envs), ``g`` and ``end`` their maps' indices now and last (C,)."""

    __slots__ = ("rows", "g", "end", "out", "eout")

    def __init__(self, rows, g, end):
        self.rows, self.g, self.end = rows, g, end
        self.out = self.eout = None

    def add(self, rows, g, end):
        self.rows = np.concatenate([self.rows, rows])
        self.g = np.concatenate([self.g, g])
        self.end = np.concatenate([self.end, end])
        self.out = self.eout = None


class PerturbationBatch:
    """The batched step of the simulators ``sims`` (one :class:`~scole_gym.envs.simulators.PerturbationSim`
    per structure, each with the maps of every maneuver of the library); ``variant`` and
    ``m_idx``: the task's arrays of each copy's structure and maneuver (read at :meth:`assign`).

    ``extra``: None, or ``extra(s, j, k0, M)``, the rows of further outputs linear in ``[1, du, x]``
    that the step gives beside the next state (the challenge "loads"' rows of the state after the
    step, :meth:`~scole_gym.envs.structural_loads.StructuralLoads.fused_load_rows`) of structure
    ``s``'s maneuver ``j``, whose maps ``M`` (K, n_x, n_x + 6) are of the steps ``k0`` to ``k0 + K - 1``:
    an array (K, n_e, n_x + 6), called here only (not kept); a product of their own beside the
    state's, by cohort as it (:attr:`extra_out`), so that the state's is as without them."""

    def __init__(self, sims, variant, m_idx, extra=None):
        s0 = sims[0]
        self.n_x = s0.n_x
        self.n_man = len(s0.pms)
        blocks, eblocks, offsets, ends, early = [], [], [], [], []
        off = 0
        for s, sim in enumerate(sims):
            k0 = sim.__dict__.get("first_step", 0)  # (a drift's chain: maps from that step on, the copies there)
            for j, M in enumerate(sim.maps()):
                E = None if extra is None else extra(s, j, k0, M)
                kc = _last_change(M if E is None else np.concatenate([M, E], axis=1))  # (where both stop changing)
                blocks.append(np.swapaxes(M[: kc + 1], 1, 2))
                if E is not None:
                    eblocks.append(np.swapaxes(E[: kc + 1], 1, 2))
                offsets.append(off - k0)
                ends.append(off + kc)
                early.append(kc < len(M) - 1)
                off += kc + 1
        #: every distinct map, transposed: ``x_next = aug @ MT[g]`` for map index g
        self.MT = np.ascontiguousarray(np.concatenate(blocks))
        #: the ``extra`` outputs' rows, transposed, indexed as ``MT`` (None without them)
        self.ET = np.ascontiguousarray(np.concatenate(eblocks)) if eblocks else None
        self._offsets = np.array(offsets, dtype=np.int64)
        self._ends = np.array(ends, dtype=np.int64)
        #: whether a block's maps stop changing before its table's end (the laboratory's hold),
        #: where its cohorts meet on one map
        self._meets = bool(np.any(early))
        self.variant, self.m_idx = variant, m_idx
        self.aug = s0.aug  # (its own array: a batch's simulators are not fused)
        self.k = s0.k
        for sim in sims:  # one state for every structure's simulator; the maps are held here
            sim.share_state(self.aug, self.k)
            sim.drop_maps()
        n = len(self.k)
        self._next = np.empty((n + 1, self.n_x))  # (row n: the empty slots' scratch row)
        self._extra = None if self.ET is None else np.empty((n + 1, self.ET.shape[2]))
        self._base = np.zeros(n, dtype=np.int64)  # each copy's first map index
        self._end = np.zeros(n, dtype=np.int64)  # and its last (distinct) one
        self._dirty = True
        self.assign(np.arange(n))

    def assign(self, idx):
        """Take up the structure and maneuver of the copies ``idx`` (after their reset, or a
        drift's change of structure): a few copies leave their cohorts and make new ones (their
        maps found from their step counters), many make the cohorts be found again at the next
        step."""
        idx = np.asarray(idx, dtype=np.int64)
        blk = self.variant[idx] * self.n_man + self.m_idx[idx]
        self._base[idx] = self._offsets[blk]
        self._end[idx] = self._ends[blk]
        if self._dirty or len(idx) >= GROUP_ROWS:
            self._dirty = True
            return
        n = len(self.k)
        b_of = self._bin_of[idx]
        in_main = b_of == 0
        self._main_live -= int(np.count_nonzero(in_main))  # (the main cohort's GEMM still writes their rows: overwritten)
        if not in_main.all():  # their slots in the binned cohorts: emptied
            for b in np.unique(b_of[~in_main]).tolist():
                j = idx[b_of == b]
                self._bins[b].rows[self._row_of[j], self._col_of[j]] = n
                self._empty += len(j)
        g = np.minimum(self._base[idx] + self.k[idx], self._end[idx])
        if len(idx) > 1:
            order = np.argsort(g, kind="stable")
            idx, g = idx[order], g[order]
        self._add_cohorts(idx, g)
        self._k_seen[idx] = self.k[idx]
        if 4 * self._empty >= n or (self._g0 is not None and 4 * self._main_live < n):
            self._dirty = True  # enough work wasted to find the cohorts again

    def regroup_pending(self):
        """Whether the cohorts will be found again at the next step."""
        return self._dirty

    def regroup(self):
        """Find the cohorts again at the next step (after :meth:`assign` moved every copy, say:
        they may share a map again)."""
        self._dirty = True

    def _add_cohorts(self, copies, g):
        """Make cohorts of ``copies`` (sorted by their map indices ``g``): one per map, each put
        in its bin."""
        n = len(self.k)
        if g[0] == g[-1]:  # one cohort (a reset of a few copies on one maneuver, say)
            b = int(_bins(len(copies)))
            rows = np.full((1, b), n, dtype=np.int64)
            rows[0, : len(copies)] = copies
            self._put(b, rows, copies, np.zeros(len(copies), dtype=np.int64), np.arange(len(copies)), g[:1].copy(),
                      self._end[copies[:1]])
            return
        starts = np.concatenate([[0], np.flatnonzero(g[1:] != g[:-1]) + 1])
        sizes = np.diff(np.append(starts, len(copies)))
        bins = _bins(sizes)
        for b in np.unique(bins).tolist():
            sel = np.flatnonzero(bins == b)
            c_starts, c_sizes = starts[sel], sizes[sel]
            rows = np.full((len(sel), b), n, dtype=np.int64)
            r = np.repeat(np.arange(len(sel)), c_sizes)
            c = np.arange(int(c_sizes.sum())) - np.repeat(np.cumsum(c_sizes) - c_sizes, c_sizes)
            members = copies[np.repeat(c_starts, c_sizes) + c]
            rows[r, c] = members
            self._put(b, rows, members, r, c, g[c_starts], self._end[copies[c_starts]])

    def _put(self, b, rows, members, r, c, g, end):
        """Put cohorts (``rows`` (C, b), their ``members`` at rows ``r`` and columns ``c``, their
        maps now and last ``g``, ``end``) in bin ``b``."""
        bn = self._bins.get(b)
        r0 = 0 if bn is None else len(bn.rows)
        self._bin_of[members], self._row_of[members], self._col_of[members] = b, r0 + r, c
        if bn is None:
            self._bins[b] = _Bin(rows, g, end)
        else:
            bn.add(rows, g, end)

    def _partition(self):
        """Find the cohorts: the main one (``_g0``: its map index, or None) and the bins of the
        others."""
        n = len(self.k)
        g = np.minimum(self._base + self.k, self._end)
        self._k_seen = self.k.copy()
        self._dirty = False
        self._empty = 0
        self._bins = {}
        self._bin_of = np.zeros(n, dtype=np.int64)  # (0: the main cohort)
        self._row_of = np.zeros(n, dtype=np.int64)
        self._col_of = np.zeros(n, dtype=np.int64)
        order = np.argsort(g, kind="stable")
        gs = g[order]
        starts = np.flatnonzero(np.r_[True, gs[1:] != gs[:-1]])
        sizes = np.diff(np.r_[starts, n])
        big = int(np.argmax(sizes))
        self._g0 = None
        self._main_live = 0
        if 2 * sizes[big] >= n:  # the main cohort: a GEMM of the whole batch
            s0 = starts[big]
            main = order[s0 : s0 + sizes[big]]
            self._g0, self._g0_end, self._main_live = int(gs[s0]), int(self._end[main[0]]), int(sizes[big])
            keep = np.ones(n, dtype=bool)
            keep[s0 : s0 + sizes[big]] = False
            order, gs = order[keep], gs[keep]
        if len(order):
            self._add_cohorts(order, gs)
        # cohorts of one maneuver meet on its last distinct map (the laboratory's hold): counted,
        # and found again once GROUP_ROWS more are there
        self._watch_end = self._meets
        self._n_at_end = self._cohorts_at_end() if self._meets else 0

    def _cohorts_at_end(self):
        return sum(int(np.count_nonzero(bn.g == bn.end)) for bn in self._bins.values())

    def layout(self):
        """How the copies are stepped now: ``{"main": bool, "cohorts": int, "bins": {size:
        cohorts}}`` (whether a main cohort's GEMM steps the whole batch, how many cohorts hold a
        copy, and those of each bin: a main cohort and no bins is a batch in lockstep)."""
        n = len(self.k)
        live = {b: int(np.count_nonzero((bn.rows < n).any(axis=1))) for b, bn in self._bins.items()}
        main = self._g0 is not None and self._main_live > 0
        return {"main": main, "cohorts": int(main) + sum(live.values()), "bins": {b: c for b, c in live.items() if c}}

    @property
    def next_state(self):
        """The state that the last :meth:`step` wrote, every copy's row (n_envs, n_x), as one
        contiguous array (the state ``aug[:, 6:]`` is a strided view): this batch's buffer, valid
        until the next step and blind to resets since (whose rows the caller writes in)."""
        return self._next[: len(self.k)]

    @property
    def extra_out(self):
        """The ``extra`` outputs (n_envs, n_e) that the last :meth:`step` gave (this batch's
        buffer, valid until the next step and blind to resets and to changes of structure since),
        or None without them."""
        return None if self._extra is None else self._extra[: len(self.k)]

    def step(self, du):
        """One control interval of every copy with the feedback ``du`` (n_envs, 5)."""
        aug, k, MT = self.aug, self.k, self.MT
        n = len(k)
        nxt = self._next[:n]
        aug[:, 1:6] = du
        if self._dirty or not np.array_equal(k, self._k_seen):  # a reset, or counters set from outside
            self._partition()
        ET = self.ET
        if self._g0 is not None:  # the main cohort (in lockstep: every copy), the whole batch
            np.matmul(aug, MT[self._g0], out=nxt)
            if ET is not None:
                np.matmul(aug, ET[self._g0], out=self._extra[:n])
            self._g0 = min(self._g0 + 1, self._g0_end)
        if self._bins:  # the other cohorts, after it (their rows overwrite its)
            full = self._next
            for bn in self._bins.values():
                rows = bn.rows
                src = np.take(aug, rows, axis=0, mode="clip")  # (an empty slot reads the last copy, writes the scratch row)
                if bn.out is None or bn.out.shape[0] != len(rows):
                    bn.out = np.empty(rows.shape + (self.n_x,))
                    bn.eout = None if ET is None else np.empty(rows.shape + (ET.shape[2],))
                np.matmul(src, MT[bn.g], out=bn.out)
                full[rows] = bn.out
                if ET is not None:
                    np.matmul(src, ET[bn.g], out=bn.eout)
                    self._extra[rows] = bn.eout
                np.minimum(bn.g + 1, bn.end, out=bn.g)
            if self._watch_end and self._cohorts_at_end() - self._n_at_end >= GROUP_ROWS:
                self._dirty = True
        aug[:, 6:] = nxt
        k += 1
        self._k_seen += 1
