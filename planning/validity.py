"""Validity of states and straight segments from a clearance function, for the OMPL adapter.

What :mod:`outcrop.planning.ompl_planner` asks while OMPL plans, answered without ``ompl``: is the
clearance d(x) of a state at least m = ``min_clearance_m``, and is it so at every point p_k
of a straight segment (:func:`segment_points`)? The :class:`Oracle` answers OMPL's state and
segment queries and counts them; :func:`path_is_valid` re-checks a finished path in one
batched call.

Speed.  OMPL calls back into Python for every validity query, so the adapter keeps the
number of calls low:

* a Python :class:`ompl.base.MotionValidator` checks a whole segment per call, instead of
  OMPL's discrete validator calling the state checker once per point;
* d is 1-Lipschitz (|d(x) − d(y)| ≤ |x − y| for a true distance), so a point with
  d(p_k) ≥ m proves every grid point within d(p_k) − m of it valid without evaluating it.
  With a fast single-point function the segment is marched from b to a, jumping
  ⌊(d − m) / step⌋ + 1 grid points per evaluation (sphere tracing on the grid); with only
  the vectorised function a coarse pass and one pass over the points it left unproven
  cost two calls per segment.  Both give exactly the answer of checking every p_k;
* repeated segments (the simplifier re-checks its path) are answered from a memo.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ClearanceFn", "Oracle", "PointClearanceFn", "path_is_valid", "segment_points"]

ClearanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]
PointClearanceFn = Callable[[float, float, float], float]


def segment_points(a_W: ArrayLike, b_W: ArrayLike, resolution_m: float) -> NDArray[np.float64]:
    """The points at which a segment is checked.

    Parameters
    ----------
    a_W, b_W : array-like, shape (3,), metres, world ENU
        Segment end points.
    resolution_m : float
        Largest spacing of the points [m].

    Returns
    -------
    (n + 1, 3) float64, metres, world ENU
        p_k = a + (k / n)(b − a) for k = 0 … n with n = max(1, ⌈|b − a| / resolution_m⌉).
    """
    a = np.asarray(a_W, dtype=np.float64)
    b = np.asarray(b_W, dtype=np.float64)
    n = _n_steps(float(np.linalg.norm(b - a)), resolution_m)
    t = np.arange(n + 1, dtype=np.float64) / n
    return a + t[:, None] * (b - a)


def _n_steps(length_m: float, resolution_m: float) -> int:
    """Number of sub-segments n = max(1, ⌈length / resolution⌉) of a checked segment."""
    return max(1, math.ceil(length_m / resolution_m - 1e-9))


class Oracle:
    """Answers OMPL's validity queries and counts them.

    Parameters
    ----------
    clearance_fn : callable, (N, 3) float64 -> (N,) float64
        Signed clearance [m] of points in world ENU.
    point_clearance_fn : callable (x, y, z) -> float, or None
        The same for one point; when given it answers state checks and drives the
        Lipschitz march along segments.
    min_clearance_m : float
        Required clearance m [m].
    resolution_m : float
        Point spacing along segments [m].
    lo_W, hi_W : (3,) float64, metres, world ENU
        Bounds.
    lipschitz : bool
        Use d(p) − m as a proof radius for neighbouring points.
    max_queries : int
        Budget after which :meth:`should_stop` is True.
    deadline_s : float
        ``time.perf_counter()`` value after which :meth:`should_stop` is True.
    coarse_m : float
        Spacing of the first, coarse pass of the vectorised check [m].
    """

    def __init__(
        self,
        clearance_fn: ClearanceFn,
        point_clearance_fn: PointClearanceFn | None,
        min_clearance_m: float,
        resolution_m: float,
        lo_W: NDArray[np.float64],
        hi_W: NDArray[np.float64],
        lipschitz: bool,
        max_queries: int,
        deadline_s: float,
        coarse_m: float = 1.0,
    ) -> None:
        self._fn = clearance_fn
        self._pfn = point_clearance_fn
        self._m = float(min_clearance_m)
        self._res = float(resolution_m)
        self._lo = tuple(float(v) for v in lo_W)
        self._hi = tuple(float(v) for v in hi_W)
        self._lipschitz = lipschitz
        self._max_queries = max_queries
        self._deadline_s = deadline_s
        self._coarse_m = max(coarse_m, resolution_m)
        self._memo: dict[tuple[float, ...], bool] = {}
        self.queries = 0
        """Validity queries answered (states and segments)."""
        self.evaluations = 0
        """Clearance values computed (points not proven by the Lipschitz bound)."""
        self.timed_out = False
        self.error: BaseException | None = None

    # -- termination ------------------------------------------------------------------
    def should_stop(self) -> bool:
        """The planner termination condition: budget spent, deadline passed or an error."""
        if self.queries >= self._max_queries or self.error is not None:
            return True
        if time.perf_counter() > self._deadline_s:
            self.timed_out = True
            return True
        return False

    # -- queries ----------------------------------------------------------------------
    def _inside(self, x: float, y: float, z: float) -> bool:
        lo, hi = self._lo, self._hi
        return lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]

    def is_state_valid(self, state: Any) -> bool:
        """OMPL state validity checker; any exception stops planning and is re-raised."""
        self.queries += 1
        try:
            x, y, z = state[0], state[1], state[2]
            if not self._inside(x, y, z):
                return False
            self.evaluations += 1
            if self._pfn is not None:
                d = float(self._pfn(x, y, z))
            else:
                d = float(self._fn(np.array([[x, y, z]]))[0])
            return d >= self._m
        except BaseException as exc:  # re-raised by plan_ompl once OMPL has returned
            self.error = self.error or exc
            return False

    def is_motion_valid(self, s1: Any, s2: Any) -> bool:
        """OMPL motion validator: is the straight segment s1 → s2 valid at the resolution."""
        self.queries += 1
        try:
            a = (s1[0], s1[1], s1[2])
            b = (s2[0], s2[1], s2[2])
            key = a + b if a <= b else b + a
            known = self._memo.get(key)
            if known is not None:
                return known
            if not (self._inside(*a) and self._inside(*b)):
                valid = False  # the box is convex: end points inside => segment inside
            elif self._pfn is not None and self._lipschitz:
                valid = self._march(a, b)
            else:
                valid = self._batch(a, b)
            self._memo[key] = valid
            return valid
        except BaseException as exc:  # re-raised by plan_ompl once OMPL has returned
            self.error = self.error or exc
            return False

    # -- segment checks ---------------------------------------------------------------
    def _march(self, a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
        """Lipschitz march over the grid points from b back to a with the point function."""
        pfn, m = self._pfn, self._m
        if pfn is None:
            return self._batch(a, b)
        ax, ay, az = a
        ux, uy, uz = b[0] - ax, b[1] - ay, b[2] - az
        length = math.sqrt(ux * ux + uy * uy + uz * uz)
        n = _n_steps(length, self._res)
        step = length / n
        k = n
        evaluations = 0
        valid = True
        while k >= 0:
            t = k / n
            d = float(pfn(ax + t * ux, ay + t * uy, az + t * uz))
            evaluations += 1
            if not d >= m:  # also rejects NaN
                valid = False
                break
            if step == 0.0:
                break
            proven = (d - m) / step  # grid points below k proven valid by |∇d| ≤ 1
            if proven >= k:
                break
            k -= int(proven) + 1
        self.evaluations += evaluations
        return valid

    def _batch(self, a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
        """Vectorised check: a coarse pass, then the grid points it did not prove."""
        fn, m = self._fn, self._m
        a_ = np.array(a)
        ab = np.array(b) - a_
        length = float(np.linalg.norm(ab))
        n = _n_steps(length, self._res)
        if not self._lipschitz:
            k = np.arange(n + 1)
            self.evaluations += n + 1
            return bool(np.all(fn(a_ + (k / n)[:, None] * ab) >= m))
        step = length / n
        stride = max(1, int(self._coarse_m / step)) if step > 0 else n
        coarse = np.arange(0, n + 1, stride)
        if coarse[-1] != n:
            coarse = np.append(coarse, n)
        d = np.asarray(fn(a_ + (coarse / n)[:, None] * ab), dtype=np.float64)
        self.evaluations += coarse.size
        if not np.all(d >= m):
            return False
        if coarse.size == 1 or step == 0.0:
            return True
        # reach[i]: grid points proven on each side of coarse[i]; gaps between coarse
        # points keep the indices (coarse[i] + reach[i], coarse[i+1] - reach[i+1]) open.
        reach = np.floor(np.minimum((d - m) / step, n)).astype(np.int64)
        first = coarse[:-1] + reach[:-1] + 1
        count = np.maximum(coarse[1:] - reach[1:] - first, 0)
        total = int(count.sum())
        if total == 0:
            return True
        offsets = np.cumsum(count) - count
        rest = np.repeat(first - offsets, count) + np.arange(total)
        self.evaluations += total
        return bool(np.all(fn(a_ + (rest / n)[:, None] * ab) >= m))


def path_is_valid(
    path_W: NDArray[np.float64],
    clearance_fn: ClearanceFn,
    min_clearance_m: float,
    resolution_m: float,
    lo_W: NDArray[np.float64],
    hi_W: NDArray[np.float64],
) -> bool:
    """Check every segment point (see :func:`segment_points`) with one batched call."""
    if path_W.shape[0] < 2:
        return False
    pts = np.concatenate(
        [segment_points(a, b, resolution_m) for a, b in zip(path_W[:-1], path_W[1:], strict=True)]
    )
    if np.any(pts < lo_W) or np.any(pts > hi_W):
        return False
    return bool(np.all(np.asarray(clearance_fn(pts)) >= min_clearance_m))
