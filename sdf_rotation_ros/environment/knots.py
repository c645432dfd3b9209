"""Slow functions of time sampled on a knot grid and interpolated (one formula for all).

``KnotInterpolator(f, knot_s, block_s)``: ``f(t) -> (n, k)`` is evaluated at the knots
``j * knot_s`` one block at a time (one call of ``f`` per ``block_s`` seconds; the last few
blocks are cached), and values between knots come from the 4-point cubic Lagrange
interpolant on the knots ``i-1 .. i+2`` around t. Its error is at most
``3/128 h^4 max|f''''|`` (h = knot_s); at a knot it returns f exactly.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

_STENCIL = np.arange(-1, 3)[None, :]  # the knots i-1 .. i+2 around t

class KnotInterpolator:
    """Cubic interpolation of ``f`` (times [s] -> (n, k)) on knots every ``knot_s`` seconds."""

    def __init__(self, f: Callable[[np.ndarray], np.ndarray], knot_s: float, block_s: float,
                 cache_blocks: int = 4) -> None:
        if not (knot_s > 0.0 and block_s >= knot_s):
            raise ValueError("knot_s must be > 0 and block_s >= knot_s")
        self.f, self.h = f, float(knot_s)
        self.per_block = round(block_s / knot_s)
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_blocks = cache_blocks

    def _block(self, k: int) -> np.ndarray:
        b = self._cache.get(k)
        if b is None:
            # knots j = k*per_block - 1 .. (k+1)*per_block + 2: every stencil stays inside
            j = np.arange(k * self.per_block - 1, (k + 1) * self.per_block + 3)
            b = np.asarray(self.f(j * self.h), float).reshape(j.size, -1)
            self._cache[k] = b
            while len(self._cache) > self._cache_blocks:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(k)
        return b

    def __call__(self, t_s) -> np.ndarray:
        """Interpolated values (n, k) at the times ``t_s`` [s]."""
        t = np.atleast_1d(np.asarray(t_s, float))
        if not np.all(np.isfinite(t)):
            raise ValueError("simulation times must be finite")
        x = t / self.h
        i = np.floor(x).astype(np.int64)          # knot at or before t
        s = x - i                                 # in [0, 1)
        k = np.floor_divide(i, self.per_block)
        w = np.stack([-s * (s - 1.0) * (s - 2.0) / 6.0, (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0,
                      -(s + 1.0) * s * (s - 2.0) / 2.0, (s + 1.0) * s * (s - 1.0) / 6.0], axis=1)
        if k.size and k[0] == k[-1] and (k.size < 3 or k.min() == k.max()):
            # one block (the usual case: a sensor's few times): the loop below's
            # arithmetic for its single block, without the selection
            kb = int(k[0])
            blk = self._block(kb)
            idx = (i - kb * self.per_block + 1)[:, None] + _STENCIL
            return np.einsum("nk,nkc->nc", w, blk[idx])
        out = None
        for kb in np.unique(k):
            sel = k == kb
            blk = self._block(int(kb))
            if out is None:
                out = np.empty((t.size, blk.shape[1]))
            idx = (i[sel] - kb * self.per_block + 1)[:, None] + _STENCIL
            out[sel] = np.einsum("nk,nkc->nc", w[sel], blk[idx])
        return out if out is not None else np.empty((0, 0))
