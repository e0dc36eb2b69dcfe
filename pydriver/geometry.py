"""Scene geometry: soil points with volumes, and container points.

Atom types written to LAMMPS:
  1 soil
  2 container surface in contact only (bar bed between notches)
  3 container bonded to the soil by adhesion bonds (bar notches, disc base plate)
  4 container walls bonded to the soil (bar end walls, disc ring wall)
Container points are placed only within one horizon of the soil.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

SOIL, BED, ANCHOR, WALL = 1, 2, 3, 4
TYPE_NAMES = {SOIL: "soil", BED: "bed (contact)", ANCHOR: "anchor (adhesion)",
              WALL: "wall (adhesion)"}


@dataclass
class Geometry:
    X: np.ndarray                 # (n, 3) reference positions, m
    V: np.ndarray                 # (n,) volumes, m^3
    types: np.ndarray             # (n,) atom types as above
    box: np.ndarray               # (3, 2) box bounds, m
    info: dict = field(default_factory=dict)

    @property
    def soil(self):
        return self.types == SOIL

    def counts(self):
        return {TYPE_NAMES[t]: int(np.sum(self.types == t)) for t in TYPE_NAMES}


def _grid(lo, hi, n):
    """Cell centres of n equal cells on [lo, hi]."""
    d = (hi - lo) / n
    return lo + (np.arange(n) + 0.5) * d, d


def bar_notch_centres(scene) -> list:
    """x of the bar bed's notch centres (m): L (i + 1/2) / notches."""
    L, c = scene["geometry"]["length"], scene["container"]
    return [L * (i + 0.5) / c["notches"] for i in range(c["notches"])] \
        if c["bed"] and c["notches"] > 0 else []


def bar(scene) -> Geometry:
    """Soil bar on a grid of equal cells; bed below (notches = adhesion strips),
    end walls; only container points within one horizon of the soil."""
    g, c, m = scene["geometry"], scene["container"], scene["material"]
    L, W, T = g["length"], g["width"], g["thickness"]
    nx, ny, nz = g["grid"]
    delta = m["horizon"]
    xs, dx = _grid(0.0, L, nx)
    ys, dy = _grid(0.0, W, ny)
    zs, dz = _grid(0.0, T, nz)
    soil = np.array(np.meshgrid(xs, ys, zs, indexing="ij")).reshape(3, -1).T
    vsoil = np.full(len(soil), L * W * T / (nx * ny * nz))

    h = c["spacing"] or max(dx, dy, dz)
    tsoil = np.full(len(soil), SOIL)
    notch_centres = bar_notch_centres(scene)
    if c["notch_style"] == "ridge":
        # rigid ridges across the width up to notch_height of the thickness: the
        # grid cells they occupy become container points bonded to the soil
        for xc in notch_centres:
            inside = ((np.abs(soil[:, 0] - xc) <= 0.5 * c["notch_width"] + 1e-12)
                      & (soil[:, 2] <= c["notch_height"] * T + 1e-12))
            tsoil[inside] = ANCHOR
    parts = [(soil, vsoil, tsoil)]
    if c["bed"]:
        nxb = max(1, round((L + 2 * delta) / h))
        xb, hx = _grid(-delta, L + delta, nxb)
        nyb = max(1, round(W / h))
        yb, hy = _grid(0.0, W, nyb)
        nzb = max(1, math.ceil(delta / h))
        zb = -(np.arange(nzb) + 0.5) * h
        bed = np.array(np.meshgrid(xb, yb, zb, indexing="ij")).reshape(3, -1).T
        t = np.full(len(bed), BED)
        if c["notches"] > 0:
            for xc in notch_centres:
                t[np.abs(bed[:, 0] - xc) <= 0.5 * c["notch_width"] + 1e-12] = ANCHOR
        parts.append((bed, np.full(len(bed), hx * hy * h), t))
    if c["walls"]:
        nzw = max(1, round(T / h))
        zw, hz = _grid(0.0, T, nzw)
        nyw = max(1, round(W / h))
        yw, hy = _grid(0.0, W, nyw)
        nxw = max(1, math.ceil(delta / h))
        for side in (-1, 1):
            xw = (-(np.arange(nxw) + 0.5) * h) if side < 0 else (L + (np.arange(nxw) + 0.5) * h)
            wall = np.array(np.meshgrid(xw, yw, zw, indexing="ij")).reshape(3, -1).T
            parts.append((wall, np.full(len(wall), h * hy * hz), np.full(len(wall), WALL)))

    X = np.concatenate([p[0] for p in parts])
    V = np.concatenate([p[1] for p in parts])
    types = np.concatenate([p[2] for p in parts]).astype(int)
    X, V, types = _within_horizon(X, V, types, delta)
    box = _box(X, delta)
    info = {"spacing": [dx, dy, dz], "layer": dz, "container_spacing": h, "notch_centres": notch_centres,
            "soil_volume": float(vsoil[tsoil == SOIL].sum()),
            "notch_style": c["notch_style"]}
    return Geometry(X, V, types, box, info)


def poisson_disc(lo, hi, rmin, inside, rng, k=20, target=None):
    """Bridson's Poisson-disc sampling in a box with minimum distance rmin,
    kept where inside(points) is true."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    cell = rmin / math.sqrt(3)
    shape = np.ceil((hi - lo) / cell).astype(int)
    grid = -np.ones(shape, dtype=np.int64)
    cap = int(np.prod(hi - lo) / rmin**3 * 1.5) + 16
    pts = np.empty((cap, 3))
    npts = 0

    def cell_of(p):
        return tuple(np.minimum(((p - lo) / cell).astype(int), shape - 1))

    def ok(p):
        c = np.array(cell_of(p))
        sl = tuple(slice(max(0, c[d] - 2), min(shape[d], c[d] + 3)) for d in range(3))
        near = grid[sl]
        near = near[near >= 0]
        if near.size == 0:
            return True
        return np.min(np.sum((pts[near] - p) ** 2, axis=1)) >= rmin * rmin

    first = lo + rng.random(3) * (hi - lo)
    pts[0] = first
    npts = 1
    grid[cell_of(first)] = 0
    active = [0]
    while active:
        ia = rng.integers(len(active))
        idx = active[ia]
        base = pts[idx]
        placed = False
        # candidates in the spherical shell [rmin, 2 rmin]
        dirs = rng.normal(size=(k, 3))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        radii = rmin * (1 + rng.random(k))
        for cand in base + dirs * radii[:, None]:
            if np.any(cand < lo) or np.any(cand >= hi):
                continue
            if ok(cand):
                if npts == len(pts):
                    pts = np.concatenate([pts, np.empty_like(pts)])
                pts[npts] = cand
                grid[cell_of(cand)] = npts
                active.append(npts)
                npts += 1
                placed = True
                break
        if not placed:
            active[ia] = active[-1]
            active.pop()
    P = pts[:npts]
    return P[inside(P)]


def voronoi_volumes(P, inside, lo, hi, voxel, chunk=2_000_000):
    """Volumes of the Voronoi cells of P clipped to the body, by counting the
    voxels (edge `voxel`) of the body nearest to each point."""
    tree = cKDTree(P)
    counts = np.zeros(len(P))
    axes = [np.arange(lo[d] + 0.5 * voxel, hi[d], voxel) for d in range(3)]
    nz = len(axes[2])
    gx, gy = np.meshgrid(axes[0], axes[1], indexing="ij")
    plane = np.c_[gx.ravel(), gy.ravel()]
    for iz in range(nz):
        q = np.c_[plane, np.full(len(plane), axes[2][iz])]
        q = q[inside(q)]
        for s in range(0, len(q), chunk):
            _, idx = tree.query(q[s:s + chunk])
            counts += np.bincount(idx, minlength=len(P))
    return counts * voxel**3


def disc(scene) -> Geometry:
    """Soil disc of irregular points (Poisson-disc sampling, Voronoi volumes),
    on a base plate (adhesion, or contact only under a frictional base) inside
    a ring wall (adhesion)."""
    g, c, m = scene["geometry"], scene["container"], scene["material"]
    R, T = 0.5 * g["diameter"], g["thickness"]
    delta = m["horizon"]
    rng = np.random.default_rng(scene["scene"]["seed"])

    def inside(p):
        return (p[:, 0] ** 2 + p[:, 1] ** 2 < R * R) & (p[:, 2] >= 0) & (p[:, 2] < T)

    # minimum distance giving about the requested number of points: random
    # close packing of Poisson-disc samples fills ~ 0.6 of space with balls of
    # radius rmin/2 (calibrated: n ~ 0.61 V / rmin^3 in a thin slab)
    vol = math.pi * R * R * T
    rmin = (0.61 * vol / g["points"]) ** (1 / 3)
    rmin = min(max(rmin, 2 * g["radius_min"]), 2 * g["radius_max"])
    P = poisson_disc([-R, -R, 0.0], [R, R, T], rmin, inside, rng)
    voxel = T / math.ceil(T / (rmin / 5))        # whole voxels through the thickness
    Vs = voronoi_volumes(P, inside, [-R, -R, 0.0], [R, R, T], voxel)
    keep = Vs > 0
    P, Vs = P[keep], Vs[keep]
    raw_ratio = float(Vs.sum() / vol)
    Vs *= vol / Vs.sum()          # voxelisation error (< 1 %, tested) spread evenly

    h = c["spacing"] or rmin
    parts = [(P, Vs, np.full(len(P), SOIL))]
    if c["bed"]:
        n = math.ceil((R + delta) / h)
        xy = (np.arange(-n, n) + 0.5) * h
        gx, gy = np.meshgrid(xy, xy, indexing="ij")
        gx, gy = gx.ravel(), gy.ravel()
        sel = gx**2 + gy**2 < (R + delta) ** 2
        nzb = max(1, math.ceil(delta / h))
        base = np.concatenate([np.c_[gx[sel], gy[sel], np.full(sel.sum(), -(k + 0.5) * h)]
                               for k in range(nzb)])
        tbase = ANCHOR if c["base"] == "bonded" else BED    # frictional: contact only
        parts.append((base, np.full(len(base), h**3), np.full(len(base), tbase)))
    if c["walls"]:
        nzw = max(1, round(T / h))
        zw = (np.arange(nzw) + 0.5) * (T / nzw)
        rings = []
        for kr in range(max(1, math.ceil(delta / h))):
            r = R + (kr + 0.5) * h
            nphi = max(6, round(2 * math.pi * r / h))
            phi = np.arange(nphi) * 2 * math.pi / nphi
            for z in zw:
                rings.append(np.c_[r * np.cos(phi), r * np.sin(phi), np.full(nphi, z)])
        ring = np.concatenate(rings)
        parts.append((ring, np.full(len(ring), h * h * (T / nzw)), np.full(len(ring), WALL)))

    X = np.concatenate([p[0] for p in parts])
    V = np.concatenate([p[1] for p in parts])
    types = np.concatenate([p[2] for p in parts]).astype(int)
    X, V, types = _within_horizon(X, V, types, delta)
    eq_r = (3 * Vs / (4 * math.pi)) ** (1 / 3)
    info = {"rmin": rmin, "layer": rmin, "container_spacing": h, "soil_volume": vol,
            "voronoi_volume_ratio": raw_ratio,
            "voxel": voxel, "cell_radius_median": float(np.median(eq_r)),
            "cell_radius_range": [float(eq_r.min()), float(eq_r.max())]}
    return Geometry(X, V, types, _box(X, delta), info)


def _within_horizon(X, V, types, delta):
    soil = types == SOIL
    tree = cKDTree(X[soil])
    d, _ = tree.query(X[~soil])
    keep = soil.copy()
    keep[np.flatnonzero(~soil)[d < delta]] = True
    return X[keep], V[keep], types[keep]


def _box(X, delta):
    lo, hi = X.min(0) - delta, X.max(0) + delta
    return np.c_[lo, hi]


def build(scene) -> Geometry:
    return bar(scene) if scene.kind == "bar" else disc(scene)
