"""Support polygons: the stability margin (docs/metrics.md) and CoM targets for a static crawl."""
from __future__ import annotations

import math

import numpy as np


def _hull_tuples(points) -> list:
    """Counter-clockwise hull of 2-D points as tuples (monotone chain), in plain Python: for the
    handful of points of a support polygon numpy's per-call overhead costs more than the work."""
    pts = sorted((float(p[0]), float(p[1])) for p in points)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of 2-D points (monotone chain); fine for a handful of feet."""
    return np.array(_hull_tuples(np.asarray(points, dtype=float)[:, :2].tolist() if len(points) else []))


def stability_margin(point: np.ndarray, support: np.ndarray) -> float:
    """Signed distance from `point` (x, y) to the nearest edge of the convex hull of `support`
    (n x 2 or n x 3), positive inside. Needs 3 or more non-collinear points. Runs every control
    tick in the metrics, hence plain Python."""
    hull = _hull_tuples(np.asarray(support, dtype=float).tolist())
    if len(hull) < 3:
        return -np.inf
    px, py = float(point[0]), float(point[1])
    best = np.inf
    for (ax, ay), (bx, by) in zip(hull, hull[1:] + hull[:1]):
        ex, ey = bx - ax, by - ay
        # distance along the inward normal (-ey, ex) / |e| of a CCW hull
        best = min(best, (-ey * (px - ax) + ex * (py - ay)) / math.hypot(ex, ey))
    return best


def inset_polygon(support: np.ndarray, margin: float) -> np.ndarray | None:
    """Vertices (CCW) of the support hull with every edge moved inward by `margin`, or None if
    that leaves nothing."""
    hull = convex_hull_2d(np.asarray(support)[:, :2])
    if len(hull) < 3:
        return None
    lines = []
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        edge = b - a
        n = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        lines.append((n, float(n @ a) + margin))
    verts = []
    for (n1, c1), (n2, c2) in zip(lines, lines[1:] + lines[:1]):
        M = np.array([n1, n2])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        verts.append(np.linalg.solve(M, [c1, c2]))
    verts = np.array(verts)
    ok = all(np.all(verts @ n - c >= -1e-9) for n, c in lines)
    return verts if ok and len(verts) >= 3 else None


def inset_polygon_projection(point: np.ndarray, support: np.ndarray, margin: float) -> np.ndarray:
    """The point of the support hull shrunk by `margin` closest to `point` (x, y).

    Used by the static crawl: before a leg lifts, the CoM goes to the nearest place that keeps at
    least `margin` inside the triangle of the other three feet, which keeps the shifts short.
    If the margin cannot be had, the hull's centroid is returned.
    """
    p = np.asarray(point[:2], dtype=float)
    verts = inset_polygon(support, margin)
    if verts is None:
        return convex_hull_2d(np.asarray(support)[:, :2]).mean(axis=0)
    if stability_margin(p, verts) >= 0:
        return p
    best, best_d = None, np.inf
    for a, b in zip(verts, np.roll(verts, -1, axis=0)):
        ab = b - a
        t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        q = a + t * ab
        d = np.linalg.norm(p - q)
        if d < best_d:
            best, best_d = q, d
    return best
