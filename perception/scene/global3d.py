"""Global 3D descriptors of a whole cloud: ESF and VFH, numpy versions of PCL's.

- **ESF** (Wohlkinger & Vincze 2011): from random point triples, histograms of the pair
  distance D2, the triangle angle A3 and area D3, each split by whether the connecting
  line lies inside the surface's voxel occupancy ("in"), outside ("out") or both ("mixed"),
  plus the D2 in/out ratio: 10 histograms of 64 bins = 640 values. PCL samples 20,000
  triples on a 64^3 grid; we sample ``triples`` (seeded) on a 32^3 grid.
- **VFH** (Rusu et al. 2010): angles (alpha, phi, theta; 45 bins each) and distance (45) of
  every point's normal relative to the centroid's Darboux frame built on the viewing
  direction, plus a 128-bin histogram of the angle between each normal and the viewing
  direction: 308 values, each histogram normalised.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .local3d import Cloud

ESF_SIZE = 640
VFH_SIZE = 308


def _hist(values: npt.NDArray[np.float64], bins: int, lo: float, hi: float) -> npt.NDArray[np.float64]:
    h, _ = np.histogram(np.clip(values, lo, hi), bins=bins, range=(lo, hi))
    s = h.sum()
    return h / s if s > 0 else h.astype(np.float64)


def esf(cloud: Cloud, *, triples: int = 4000, grid: int = 32, seed: int = 0) -> npt.NDArray[np.float32]:
    """Ensemble of Shape Functions (640,) of the cloud."""
    p = cloud.points
    if len(p) < 3:
        return np.zeros(ESF_SIZE, np.float32)
    rng = np.random.default_rng(seed)
    lo = p.min(axis=0)
    scale = float(np.max(p.max(axis=0) - lo)) or 1.0
    q = (p - lo) / scale  # unit cube
    occ = np.zeros((grid, grid, grid), bool)
    cells = np.minimum((q * grid).astype(np.int64), grid - 1)
    occ[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    idx = rng.integers(0, len(q), size=(triples, 3))
    a, b, c = q[idx[:, 0]], q[idx[:, 1]], q[idx[:, 2]]

    def line_class(
        u: npt.NDArray[np.float64], v: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        t = np.linspace(0.0, 1.0, 12)
        pts = u[:, None, :] + (v - u)[:, None, :] * t[None, :, None]
        cl = np.minimum((pts * grid).astype(np.int64), grid - 1)
        inside = occ[cl[..., 0], cl[..., 1], cl[..., 2]].mean(axis=1)
        kind = np.where(inside >= 0.99, 0, np.where(inside <= 0.01, 1, 2))  # in, out, mixed
        return inside, kind

    d2 = np.linalg.norm(a - b, axis=1)
    ratio, k_ab = line_class(a, b)
    _, k_bc = line_class(b, c)
    _, k_ca = line_class(c, a)
    ab, ac = b - a, c - a
    cos = np.einsum("ij,ij->i", ab, ac) / (np.linalg.norm(ab, axis=1) * np.linalg.norm(ac, axis=1) + 1e-12)
    a3 = np.arccos(np.clip(cos, -1, 1))
    d3 = np.sqrt(0.5 * np.linalg.norm(np.cross(ab, ac), axis=1))
    # a triangle's class: the majority of its three lines
    k_tri = np.array([np.bincount(r, minlength=3).argmax() for r in np.stack([k_ab, k_bc, k_ca], 1)])
    parts = []
    for values, kinds, hi in ((d2, k_ab, np.sqrt(3)), (a3, k_tri, np.pi), (d3, k_tri, 1.0)):
        for k in range(3):
            parts.append(_hist(values[kinds == k], 64, 0.0, float(hi)))
    parts.append(_hist(ratio, 64, 0.0, 1.0))
    return np.concatenate(parts).astype(np.float32)


def vfh(cloud: Cloud) -> npt.NDArray[np.float32]:
    """Viewpoint Feature Histogram (308,) with the viewpoint at the camera origin."""
    p, n = cloud.points, cloud.normals
    if len(p) < 3:
        return np.zeros(VFH_SIZE, np.float32)
    c = p.mean(axis=0)
    view = -c / (np.linalg.norm(c) + 1e-12)  # from the centroid towards the camera
    u = view
    d = p - c
    dist = np.linalg.norm(d, axis=1) + 1e-12
    v = np.cross(d / dist[:, None], u)
    v /= np.linalg.norm(v, axis=1, keepdims=True) + 1e-12
    w = np.cross(u, v)
    alpha = np.einsum("ij,ij->i", v, n)
    phi = (d @ u) / dist
    theta = np.arctan2(np.einsum("ij,ij->i", w, n), n @ u)
    vp = n @ view  # as PCL: the centroid's viewing direction against every normal
    parts = [
        _hist(alpha, 45, -1, 1), _hist(phi, 45, -1, 1), _hist(theta, 45, -np.pi, np.pi),
        _hist(dist / dist.max(), 45, 0, 1), _hist(vp, 128, -1, 1),
    ]  # fmt: skip
    return np.concatenate(parts).astype(np.float32)
