"""Case 3's route planner: A* on a 3-D grid, then visibility shortcuts to a few waypoints.

1. Grid of cubic cells of ``resolution_m`` over the flight space. A cell is
   blocked when its centre lies in a box grown by ``inflation_m`` plus half a
   cell on each axis, so the straight segment between two free neighbouring
   centres always misses the boxes grown by ``inflation_m``.
2. Start and goal join the grid at the nearest free cell they can see.
3. A* (26-connected, Euclidean step costs, the exact free-space grid distance
   as heuristic, ties broken by depth then cell index: deterministic).
4. Shortcut: from each waypoint, jump to the farthest later one the straight
   segment reaches without touching a box grown by ``inflation_m``.
5. Tighten: move each waypoint (pattern search, steps from one cell down to
   1 mm) while the route gets shorter and its segments stay free; this removes
   the grid's slack. Collinear points are dropped.

Every segment of the result misses every box grown by ``inflation_m``, which
keeps a Euclidean clearance > ``inflation_m``.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np

from .obstacles import ObstacleMap


class PlanningError(RuntimeError):
    """No collision-free route exists at this clearance and resolution."""


def plan_waypoints(obstacle_map: ObstacleMap, inflation_m: float, resolution_m: float) -> np.ndarray:
    """(k, 3) waypoints from ``obstacle_map.start_m`` to ``obstacle_map.goal_m``.

    Raises ``PlanningError`` when the goal cannot be reached.
    """
    om = obstacle_map
    res = float(resolution_m)
    extent = om.space_max_m - om.space_min_m
    n = np.maximum(1, np.floor(extent / res + 1e-9).astype(int))
    # Cubic cells, the grid centred in the space; centre of cell i: origin + (i + 0.5)·res.
    origin = om.space_min_m + 0.5 * (extent - n * res)
    # Padded grid (one blocked layer around it) so that neighbours need no bounds check.
    dims = n + 2
    blocked = np.ones(dims, dtype=bool)
    blocked[1:-1, 1:-1, 1:-1] = False
    grow = inflation_m + 0.5 * res
    for box in om.boxes:
        sl = []
        for k in range(3):
            c = origin[k] + (np.arange(n[k]) + 0.5) * res
            inside = np.nonzero((c >= box.min_m[k] - grow) & (c <= box.max_m[k] + grow))[0]
            sl.append(slice(inside[0] + 1, inside[-1] + 2) if len(inside) else slice(0, 0))
        blocked[tuple(sl)] = True
    stride = np.array([dims[1] * dims[2], dims[2], 1])

    def centre(idx: int) -> np.ndarray:
        return origin + (np.array(np.unravel_index(idx, dims)) - 0.5) * res

    def attach(point: np.ndarray) -> int:
        ijk = np.clip(np.floor((point - origin) / res).astype(int), 0, n - 1)
        candidates = []
        for off in itertools.product(range(-3, 4), repeat=3):
            q = ijk + np.array(off)
            if np.any(q < 0) or np.any(q >= n):
                continue
            idx = int(np.dot(q + 1, stride))
            if blocked.flat[idx]:
                continue
            c = origin + (q + 0.5) * res
            candidates.append((float(np.linalg.norm(c - point)), idx, c))
        for _, idx, c in sorted(candidates, key=lambda x: (x[0], x[1])):
            if om.segment_is_free(point, c, inflation_m):
                return idx
        raise PlanningError(f"no free grid cell within 3 cells is visible from {point.tolist()}")

    start_idx = attach(om.start_m)
    goal_idx = attach(om.goal_m)

    # Heuristic: the exact 26-connected grid distance to the goal cell in free space
    # (sorted cell offsets d1 >= d2 >= d3: √3·d3 + √2·(d2 − d3) + (d1 − d2), times res).
    # It is consistent, and far tighter than the Euclidean distance, so A* expands few cells.
    goal_ijk = np.array(np.unravel_index(goal_idx, dims))
    grids = np.meshgrid(*[np.abs(np.arange(dims[k]) - goal_ijk[k]) for k in range(3)], indexing="ij")
    d = np.sort(np.stack(grids), axis=0)  # d[0] <= d[1] <= d[2]
    h = (res * (math.sqrt(3.0) * d[0] + math.sqrt(2.0) * (d[1] - d[0]) + (d[2] - d[1]))).ravel().tolist()
    blocked_flat = blocked.ravel().tolist()
    moves = [(int(np.dot(off, stride)), res * math.sqrt(sum(x * x for x in off)))
             for off in itertools.product((-1, 0, 1), repeat=3) if off != (0, 0, 0)]

    size = int(np.prod(dims))
    g = [math.inf] * size
    parent = [-1] * size
    closed = bytearray(size)
    g[start_idx] = 0.0
    heap = [(h[start_idx], h[start_idx], start_idx)]  # (f, h, cell): ties go deeper, then by index
    while heap:
        _, _, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        if cur == goal_idx:
            break
        closed[cur] = 1
        gc = g[cur]
        for off, cost in moves:
            nb = cur + off
            if blocked_flat[nb] or closed[nb]:
                continue
            ng = gc + cost
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                heapq.heappush(heap, (ng + h[nb], h[nb], nb))
    else:
        raise PlanningError(f"goal {om.goal_m.tolist()} is unreachable from start {om.start_m.tolist()} "
                            f"with clearance {inflation_m:g} m at grid resolution {res:g} m")

    cells = [goal_idx]
    while cells[-1] != start_idx:
        cells.append(parent[cells[-1]])
    cells.reverse()
    raw = [om.start_m] + [centre(c) for c in cells] + [om.goal_m]
    # A last shortcut pass drops any waypoint that tightening made redundant.
    return shortcut(om, tighten(om, shortcut(om, raw, inflation_m), inflation_m, step_m=res), inflation_m)


def shortcut(obstacle_map: ObstacleMap, points, inflation_m: float) -> np.ndarray:
    """Greedy visibility pruning of a free polyline, then removal of collinear points."""
    pts = [np.asarray(p, dtype=float) for p in points]
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not obstacle_map.segment_is_free(pts[i], pts[j], inflation_m):
            j -= 1
        out.append(pts[j])
        i = j
    return _drop_collinear(out)


def tighten(obstacle_map: ObstacleMap, points, inflation_m: float, step_m: float) -> np.ndarray:
    """Shorten the polyline by moving its interior waypoints while their segments stay free.

    Pattern search: each waypoint tries a jump onto the chord of its neighbours,
    a slide of ``step_m`` along either of its segments (which keeps a segment
    resting on a box corner taut) and steps of ``step_m`` along the 26 grid
    directions, keeping any move that shortens the route; the step is halved
    down to 1 mm. This removes the slack of the grid, whatever its resolution,
    and ends at a locally shortest route (waypoints resting on the grown boxes).
    Deterministic.
    """
    pts = [np.asarray(p, dtype=float) for p in points]
    axes = [np.array(off) / math.sqrt(sum(x * x for x in off))
            for off in itertools.product((-1, 0, 1), repeat=3) if off != (0, 0, 0)]
    free = obstacle_map.segment_is_free

    def cost(a, p, b):
        return math.dist(a, p) + math.dist(p, b)

    step = float(step_m)
    for _ in range(200):  # 200 passes is far beyond what any route needs (typically < 30)
        if step < 1e-3:
            break
        improved = False
        for i in range(1, len(pts) - 1):
            a, b = pts[i - 1], pts[i + 1]
            ab = b - a
            lam = min(1.0, max(0.0, float(np.dot(pts[i] - a, ab) / np.dot(ab, ab))))
            slide_a = (a - pts[i]) / np.linalg.norm(a - pts[i])  # along a segment: it stays free
            slide_b = (b - pts[i]) / np.linalg.norm(b - pts[i])
            moves = [a + lam * ab - pts[i], step * slide_a, step * slide_b] + [step * d for d in axes]
            for mv in moves:
                p = pts[i]
                q = p + mv
                if cost(a, q, b) < cost(a, p, b) - 1e-9 and free(a, q, inflation_m) and free(q, b, inflation_m):
                    pts[i] = q
                    improved = True
        pts = list(_drop_collinear(pts))
        if not improved:
            step *= 0.5
    return np.array(pts)


def _drop_collinear(out) -> np.ndarray:
    """Drop repeated and collinear points (a corner of zero angle would be a no-op blend)."""
    clean = [np.asarray(out[0], dtype=float)]
    for p in out[1:]:
        if np.linalg.norm(p - clean[-1]) > 1e-9:
            clean.append(p)
    k = 1
    while k < len(clean) - 1:
        u = clean[k] - clean[k - 1]
        w = clean[k + 1] - clean[k]
        if np.linalg.norm(np.cross(u, w)) <= 1e-9 * np.linalg.norm(u) * np.linalg.norm(w) and np.dot(u, w) > 0:
            del clean[k]
        else:
            k += 1
    return np.array(clean)
