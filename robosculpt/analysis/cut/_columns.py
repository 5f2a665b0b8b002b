"""numba kernels of the column (dexel) model: columns along z_s on an x-y lattice, each a sorted list of z-intervals.

Column ``c = i * ny + j`` stands at ``(x0 + i h, y0 + j h)`` in the access frame. A closed mesh becomes each column's
sorted crossings (ray parity: inside between crossings 2k and 2k + 1); what the burr removed is a fixed-capacity list
of disjoint intervals per column, ``store[:count[c], c]`` (slot-major: the first intervals of neighbouring
columns share a cache line). Nothing here checks its inputs:
:mod:`robosculpt.analysis.cut.simulate` does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: A projected triangle under this area (m^2) is vertical: no column crosses it.
_FLAT = 1e-30


@njit(cache=True, nogil=True, inline="always")
def _edge(px: float, py: float, vertices: np.ndarray, u: int, v: int, orientation: float) -> bool:
    """Whether (px, py) is on the triangle's side of its edge u -> v (``orientation``: the sign of the triangle's
    projected area).

    The edge function (twice the signed area of u, v, p in x-y) is computed from the endpoints in index order, so
    the two triangles sharing an edge see exactly opposite values. A point on the edge (value 0) goes by the
    top-left rule: to the triangle that, turned counter-clockwise, runs the edge downwards (or rightwards when it is
    level): one of two triangles sharing it, one triangle of a fan around a vertex, both or neither at a fold."""
    a, b, sign = (u, v, 1.0) if u < v else (v, u, -1.0)
    ax, ay = vertices[a, 0], vertices[a, 1]
    dx, dy = vertices[b, 0] - ax, vertices[b, 1] - ay
    e = sign * (dx * (py - ay) - dy * (px - ax))
    if e != 0.0:
        return e * orientation > 0.0
    turn = sign * orientation  # the edge's direction in the counter-clockwise triangle
    return turn * dy < 0.0 or (dy == 0.0 and turn * dx > 0.0)


@njit(cache=True, nogil=True)
def rasterise(
    vertices: np.ndarray, faces: np.ndarray, x0: float, y0: float, h: float, nx: int, ny: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each column's crossings of a closed mesh (local frame): ``start`` (nx ny + 1,), ``z`` sorted within each column.

    A column through an edge crosses exactly one of the two triangles sharing it: each edge's function is computed
    once from its endpoints in index order, so its two triangles see exactly opposite values, and ties go by the
    top-left rule (:func:`_edge`): the lattice's irrational offset is not enough where the mesh's own coordinates
    share it, as a mesh built from circles may.
    """
    nc = nx * ny
    count = np.zeros(nc + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for c in range(nc):
                count[c + 1] += count[c]
            fill = count[:nc].copy()
            z = np.empty(count[nc], dtype=np.float64)
        for f in range(faces.shape[0]):
            a, b, d = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay = vertices[a, 0], vertices[a, 1]
            bx, by = vertices[b, 0], vertices[b, 1]
            cx, cy = vertices[d, 0], vertices[d, 1]
            area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
            if abs(area) < _FLAT:
                continue
            orientation = 1.0 if area > 0.0 else -1.0
            i0 = max(int(math.ceil((min(ax, bx, cx) - x0) / h)), 0)
            i1 = min(int(math.floor((max(ax, bx, cx) - x0) / h)), nx - 1)
            j0 = max(int(math.ceil((min(ay, by, cy) - y0) / h)), 0)
            j1 = min(int(math.floor((max(ay, by, cy) - y0) / h)), ny - 1)
            for i in range(i0, i1 + 1):
                px = x0 + i * h
                for j in range(j0, j1 + 1):
                    py = y0 + j * h
                    if not (
                        _edge(px, py, vertices, b, d, orientation)
                        and _edge(px, py, vertices, d, a, orientation)
                        and _edge(px, py, vertices, a, b, orientation)
                    ):
                        continue
                    c = i * ny + j
                    if sweep == 0:
                        count[c + 1] += 1
                    else:
                        w0 = ((bx - px) * (cy - py) - (cx - px) * (by - py)) / area
                        w1 = ((cx - px) * (ay - py) - (ax - px) * (cy - py)) / area
                        z[fill[c]] = w0 * vertices[a, 2] + w1 * vertices[b, 2] + (1.0 - w0 - w1) * vertices[d, 2]
                        fill[c] += 1
    for c in range(nc):  # insertion sort: a column holds a few crossings
        for a in range(count[c] + 1, count[c + 1]):
            v = z[a]
            b = a - 1
            while b >= count[c] and z[b] > v:
                z[b + 1] = z[b]
                b -= 1
            z[b + 1] = v
    return count, z


@njit(cache=True, nogil=True)
def capsule_z(x: float, y: float, p0: np.ndarray, p1: np.ndarray, r: float) -> tuple[float, float]:
    """The interval (lo, hi) of the vertical line through (x, y) inside the capsule of radius r over p0-p1 (lo > hi: none)."""
    return capsule_zs(x, y, p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], r)


@njit(cache=True, nogil=True, inline="always")
def capsule_zs(
    x: float, y: float, ax: float, ay: float, az: float, bx: float, by: float, bz: float, r: float
) -> tuple[float, float]:
    """:func:`capsule_z` of the segment (ax, ay, az)-(bx, by, bz)."""
    lo, hi = math.inf, -math.inf
    r2 = r * r
    d2 = (x - ax) * (x - ax) + (y - ay) * (y - ay)
    if d2 <= r2:
        s = math.sqrt(r2 - d2)
        lo, hi = az - s, az + s
    d2 = (x - bx) * (x - bx) + (y - by) * (y - by)
    if d2 <= r2:
        s = math.sqrt(r2 - d2)
        lo, hi = min(lo, bz - s), max(hi, bz + s)
    a0, a1, a2 = bx - ax, by - ay, bz - az
    length = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if length > 1e-15:
        u0, u1, u2 = a0 / length, a1 / length, a2 / length
        w0, w1, w2 = x - ax, y - ay, -az
        wu = w0 * u0 + w1 * u1 + w2 * u2
        A0, A1, A2 = w0 - wu * u0, w1 - wu * u1, w2 - wu * u2
        bb = 1.0 - u2 * u2
        ab = -u2 * (A0 * u0 + A1 * u1) + A2 * bb
        aa = A0 * A0 + A1 * A1 + A2 * A2
        z1, z2 = math.inf, -math.inf
        if bb > 1e-12:
            disc = ab * ab - bb * (aa - r2)
            if disc >= 0.0:
                s = math.sqrt(disc)
                z1, z2 = (-ab - s) / bb, (-ab + s) / bb
        elif aa <= r2:
            z1, z2 = -math.inf, math.inf
        if abs(u2) > 1e-12:
            za, zb = -wu / u2, (length - wu) / u2
            if za > zb:
                za, zb = zb, za
            z1, z2 = max(z1, za), min(z2, zb)
        elif wu < 0.0 or wu > length:
            z1, z2 = math.inf, -math.inf
        if z1 <= z2:
            lo, hi = min(lo, z1), max(hi, z2)
    return lo, hi


@njit(cache=True, nogil=True, inline="always")
def stadium_y(x: float, ax: float, ay: float, bx: float, by: float, r: float) -> tuple[float, float]:
    """The y-interval at x of the points within r of the segment (ax, ay)-(bx, by) in the plane (lo > hi: none)."""
    lo, hi = math.inf, -math.inf
    g = r * r - (x - ax) * (x - ax)
    if g >= 0.0:
        s = math.sqrt(g)
        lo, hi = ay - s, ay + s
    g = r * r - (x - bx) * (x - bx)
    if g >= 0.0:
        s = math.sqrt(g)
        lo, hi = min(lo, by - s), max(hi, by + s)
    dx, dy = bx - ax, by - ay
    length = math.sqrt(dx * dx + dy * dy)
    if length > 1e-15:
        ex, ey = dx / length, dy / length
        u = x - ax
        z1, z2 = -math.inf, math.inf
        if abs(ex) > 1e-12:  # |u ey - (y - ay) ex| <= r
            a, b = (u * ey - r) / ex, (u * ey + r) / ex
            z1, z2 = max(z1, min(a, b)), min(z2, max(a, b))
        elif abs(u) > r:
            z1, z2 = math.inf, -math.inf
        if abs(ey) > 1e-12:  # 0 <= u ex + (y - ay) ey <= length
            a, b = -u * ex / ey, (length - u * ex) / ey
            z1, z2 = max(z1, min(a, b)), min(z2, max(a, b))
        elif u * ex < 0.0 or u * ex > length:
            z1, z2 = math.inf, -math.inf
        if z1 <= z2:
            lo, hi = min(lo, ay + z1), max(hi, ay + z2)
    return lo, hi


@njit(cache=True, nogil=True, inline="always")
def merge(store: np.ndarray, count: np.ndarray, c: int, lo: float, hi: float, overflow: np.ndarray) -> float:
    """Add [lo, hi] to column c's sorted disjoint intervals; the length newly covered (m).

    A column already at capacity joins the new interval to its nearest neighbour (counted in ``overflow[0]``).
    """
    n = count[c]
    k = 0
    while k < n and store[k, c, 1] < lo:
        k += 1
    if k < n and store[k, c, 0] <= lo and store[k, c, 1] >= hi:  # the common case: removed already
        return 0.0
    m = k
    covered = 0.0
    new_lo, new_hi = lo, hi
    while m < n and store[m, c, 0] <= hi:
        covered += min(store[m, c, 1], hi) - max(store[m, c, 0], lo)
        new_lo = min(new_lo, store[m, c, 0])
        new_hi = max(new_hi, store[m, c, 1])
        m += 1
    added = (hi - lo) - covered
    if m > k:  # overlapping intervals k .. m - 1 become one
        store[k, c, 0], store[k, c, 1] = new_lo, new_hi
        shift = m - k - 1
        if shift > 0:
            for q in range(m, n):
                store[q - shift, c, 0], store[q - shift, c, 1] = store[q, c, 0], store[q, c, 1]
            count[c] = n - shift
        return added
    if n == store.shape[0]:  # full: join the nearest neighbour
        overflow[0] += 1
        if k == n or (k > 0 and lo - store[k - 1, c, 1] < store[k, c, 0] - hi):
            added += lo - store[k - 1, c, 1]
            store[k - 1, c, 1] = hi
        else:
            added += store[k, c, 0] - hi
            store[k, c, 0] = lo
        return added
    for q in range(n, k, -1):
        store[q, c, 0], store[q, c, 1] = store[q - 1, c, 0], store[q - 1, c, 1]
    store[k, c, 0], store[k, c, 1] = lo, hi
    count[c] = n + 1
    return added


@njit(cache=True, nogil=True)
def sweep_burr(
    keys: np.ndarray,
    r: float,
    skull: np.ndarray,
    x0: float,
    y0: float,
    h: float,
    nx: int,
    ny: int,
    store: np.ndarray,
    count: np.ndarray,
    overflow: np.ndarray,
) -> np.ndarray:
    """Sweep the ball of radius r along the polyline ``keys`` (m, 3), local; removal clipped to below the skull.

    Returns:
        (m,) the length-sum newly removed (m; x h^2 for m^3): entry 0 the first ball, entry k the segment k-1 .. k.
    """
    m = keys.shape[0]
    added = np.zeros(m)
    for k in range(m):
        q = k - 1 if k > 0 else k
        ax, ay, az = keys[q, 0], keys[q, 1], keys[q, 2]
        bx, by, bz = keys[k, 0], keys[k, 1], keys[k, 2]
        i0 = max(int(math.ceil((min(ax, bx) - r - x0) / h)), 0)
        i1 = min(int(math.floor((max(ax, bx) + r - x0) / h)), nx - 1)
        j0 = max(int(math.ceil((min(ay, by) - r - y0) / h)), 0)
        j1 = min(int(math.floor((max(ay, by) + r - y0) / h)), ny - 1)
        total = 0.0
        sa, sb, sc = skull[0], skull[1], skull[2]
        for i in range(i0, i1 + 1):
            x = x0 + i * h
            ylo, yhi = stadium_y(x, ax, ay, bx, by, r)
            if ylo > yhi:
                continue
            ja = max(j0, int(math.ceil((ylo - y0) / h - 1e-9)))
            jb = min(j1, int(math.floor((yhi - y0) / h + 1e-9)))
            for j in range(ja, jb + 1):
                y = y0 + j * h
                lo, hi = capsule_zs(x, y, ax, ay, az, bx, by, bz, r)
                hi = min(hi, sa * x + sb * y + sc)
                if lo < hi:
                    total += merge(store, count, i * ny + j, lo, hi, overflow)
        added[k] = total
    return added


@njit(cache=True, nogil=True)
def overlap(a_lo: float, a_hi: float, b_lo: float, b_hi: float) -> float:
    return max(min(a_hi, b_hi) - max(a_lo, b_lo), 0.0)


@njit(cache=True, nogil=True)
def column_measures(
    start: np.ndarray,
    z: np.ndarray,
    store: np.ndarray,
    count: np.ndarray,
    skull: np.ndarray,
    x0: float,
    y0: float,
    h: float,
    nx: int,
    ny: int,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    """(cavity, cavity removed, removed) length sums (m) and per slab [lower, upper) cavity and cavity-removed sums.

    The cavity counts below the skull only (the material).
    """
    L = lower.shape[0]
    cav, both, removed = 0.0, 0.0, 0.0
    slab_cav, slab_both = np.zeros(L), np.zeros(L)
    for i in range(nx):
        x = x0 + i * h
        for j in range(ny):
            c = i * ny + j
            top = skull[0] * x + skull[1] * (y0 + j * h) + skull[2]
            for q in range(count[c]):
                removed += store[q, c, 1] - store[q, c, 0]
            for e in range(start[c], start[c + 1] - 1, 2):
                a, b = z[e], min(z[e + 1], top)
                if b <= a:
                    continue
                cav += b - a
                for s in range(L):
                    slab_cav[s] += overlap(a, b, lower[s], upper[s])
                for q in range(count[c]):
                    lo, hi = max(a, store[q, c, 0]), min(b, store[q, c, 1])
                    if hi <= lo:
                        continue
                    both += hi - lo
                    for s in range(L):
                        slab_both[s] += overlap(lo, hi, lower[s], upper[s])
    return cav, both, removed, slab_cav, slab_both


@njit(cache=True, nogil=True)
def labels(
    start: np.ndarray,
    z: np.ndarray,
    store: np.ndarray,
    count: np.ndarray,
    skull: np.ndarray,
    x0: float,
    y0: float,
    h: float,
    nx: int,
    ny: int,
    origin: np.ndarray,
    pitch: float,
    shape: np.ndarray,
) -> np.ndarray:
    """A coarser grid's labels at its voxel centres ``origin + pitch (a, b, k)`` from the nearest column (uint8 bits):
    1 cavity (below the skull), 2 removed, 4 below the skull, 8 outside the columns' lattice."""
    out = np.zeros((shape[0], shape[1], shape[2]), dtype=np.uint8)
    for a in range(shape[0]):
        x = origin[0] + a * pitch
        i = int(round((x - x0) / h))
        for b in range(shape[1]):
            y = origin[1] + b * pitch
            j = int(round((y - y0) / h))
            top = skull[0] * x + skull[1] * y + skull[2]
            inside = 0 <= i < nx and 0 <= j < ny
            c = i * ny + j
            for k in range(shape[2]):
                zz = origin[2] + k * pitch
                v = 4 if zz <= top else 0
                if not inside:
                    out[a, b, k] = v | 8
                    continue
                if v:
                    for e in range(start[c], start[c + 1] - 1, 2):
                        if z[e] <= zz <= z[e + 1]:
                            v |= 1
                            break
                for q in range(count[c]):
                    if store[q, c, 0] <= zz <= store[q, c, 1]:
                        v |= 2
                        break
                out[a, b, k] = v
    return out
