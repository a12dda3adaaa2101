"""The adaptive-level Schmitt trigger as one compiled pass over the samples (numba).

The one implementation of :func:`diagnostics.hysteresis.edges_adaptive`'s pass: run by the
copy compiled ahead of time (:mod:`diagnostics._aot`, kernel ``trigger``; no numba at run
time) or, where there is none, by numba's JIT of this same source (the same numbers).

For each sample the level and half band are formed in float32 as the module's numpy
passes formed them (constant before the first block centre ``c0`` and from the last one
``c_last`` on; ``dlev[k] * ramp[j] + lev[k]`` at ``j`` samples past centre ``k`` between
them, ``ramp[j] = float32(j / block)``, each operation rounded to float32 in that order,
no fused multiply-add), then ``d = float32(x - level)``: the sample's side is ``d >= 0``,
and it reaches its band edge when ``|d| >= band``. Samples of a silent span (``silent[s]``:
span 0 before ``c0``, span ``k + 1`` between centres ``k`` and ``k + 1``, the last from
``c_last`` on) belong to no side. The samples form runs of one code (below, at or above,
silent); the trigger changes state at the start of a run on the other side as soon as one
of its samples reaches the band edge, starting from the side of sample 0: the state
machine stepped sample by sample, the edges bit for bit those of the numpy passes it
replaced (which found runs, strided band checks and repeats in some ten passes, 21 ms of
CPU on a 40 s pickup trace against ~2.3 ms here).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["adaptive_changes"]

#: ``flags`` bits of a change.
RISE = 1
AFTER_SILENT = 2


@numba.njit(cache=True, nogil=True)
def adaptive_changes(x, lev, band, dlev, dband, ramp, silent, c0, c_last, block,
                     starts, flags, before, after):
    """State changes of the adaptive trigger over ``x``; their count (-1: more than ``starts`` holds).

    Parameters
    ----------
    x : float32 or float64 array, shape (n,)
        Samples, V (finite).
    lev, band : float32 arrays, shape (nk,)
        Level and half band at each block centre, V (band 0 where silent).
    dlev, dband : float32 arrays, shape (nk - 1,)
        Their differences from one centre to the next.
    ramp : float32 array, shape (block,)
        ``j / block``.
    silent : int8 array, shape (nk + 1,)
        1 for a silent span.
    c0, c_last : int
        First and last block centre, clipped to ``n``.
    block : int
        Samples per block (> 0).
    starts : int64 array
        Out: the first sample of the run each change happens at.
    flags : int8 array
        Out: :data:`RISE` for a change to high, plus :data:`AFTER_SILENT` when the run
        before that one was silent.
    before, after : float64 arrays
        Out: ``x[s - 1]`` and ``x[s]`` at each change's run start ``s`` (``s >= 1``: the
        first run is the initial state), between which the level is crossed.
    """
    n = x.size
    cap = starts.size
    nk = lev.size
    # a chunk of at most one block at a time, each step a loop of its own (vectorised): the
    # differences d = float32(x - level), the side of each sample, where the side changes;
    # then the run starts are visited eight at a time (a word of change bytes) and the band is
    # checked only on the samples of a run that waits for it (on the other side of the state)
    width = (block + 8) // 8 * 8
    diff = np.empty(width, dtype=np.float32)
    side = np.zeros(width + 1, dtype=np.uint8)
    change = np.zeros(width, dtype=np.uint8)
    words = change.view(np.uint64)
    m = 0
    state = bool(np.float32(x[0] - lev[0]) >= 0)  # the side of the first sample
    run_code = -1  # 0 below, 1 at or above the level, 2 silent; -1 before the first sample
    run_start = 0
    after_silent = False
    pending = False  # the run is on the other side of the state and has not reached its band edge
    for region in range(nk + 1):
        # region 0: before c0; region k + 1 (k < nk - 1): the ramp from centre k; region nk: from c_last
        if region == 0:
            r0, r1 = 0, c0
        elif region < nk:
            r0 = c0 + (region - 1) * block
            r1 = min(n, r0 + block)
        else:
            r0, r1 = c_last, n
        ramped = 0 < region < nk
        k = region - 1 if ramped else (0 if region == 0 else nk - 1)
        l0, b0 = lev[k], band[k]
        dl = dlev[k] if ramped else np.float32(0.0)
        db = dband[k] if ramped else np.float32(0.0)
        for i0 in range(r0, r1, block):
            size = min(r1, i0 + block) - i0
            if silent[region] != 0:  # one silent run
                if run_code != 2:
                    run_code, run_start, pending = 2, i0, False
                continue
            xs = x[i0 : i0 + size]  # indices from 0 by range: no negative-index wrap, so vectorised
            if ramped:
                for j in range(size):
                    diff[j] = np.float32(xs[j] - (dl * ramp[j] + l0))
            else:
                for j in range(size):
                    diff[j] = np.float32(xs[j] - l0)
            # side[j + 1] of sample j; side[0] the run's going in (none after silence or at the start)
            side[0] = run_code if run_code == 0 or run_code == 1 else 2
            for j in range(size):
                side[j + 1] = diff[j] >= 0
            for j in range(size):
                change[j] = side[j + 1] != side[j]
            for j in range(size, width):
                change[j] = 0
            if pending and change[0] == 0:  # a waiting run goes on into this chunk
                for q in range(size):
                    if change[q] != 0:
                        break
                    if abs(diff[q]) >= ((db * ramp[q] + b0) if ramped else b0):
                        pending = False
                        state = run_code == 1
                        if m >= cap:
                            return -1
                        starts[m] = run_start
                        flags[m] = (RISE if state else 0) + (AFTER_SILENT if after_silent else 0)
                        before[m] = x[run_start - 1]
                        after[m] = x[run_start]
                        m += 1
                        break
            for w in range(width // 8):
                if words[w] == 0:
                    continue
                for j in range(8 * w, 8 * w + 8):
                    if change[j] == 0:
                        continue
                    high = side[j + 1] == 1
                    after_silent = run_code == 2
                    run_code, run_start = (1 if high else 0), i0 + j
                    pending = high != state
                    if not pending:
                        continue
                    # the band, over this run's samples until it is reached (or the run ends)
                    for q in range(j, size):
                        if q > j and change[q] != 0:
                            break
                        if abs(diff[q]) >= ((db * ramp[q] + b0) if ramped else b0):
                            pending = False
                            state = high
                            if m >= cap:
                                return -1
                            starts[m] = run_start
                            flags[m] = (RISE if high else 0) + (AFTER_SILENT if after_silent else 0)
                            before[m] = x[run_start - 1]
                            after[m] = x[run_start]
                            m += 1
                            break
    return m
