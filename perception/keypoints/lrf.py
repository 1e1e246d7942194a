"""Local reference frames (LRF) from the weighted covariance of a radius neighbourhood.

The frame follows SHOT (Tombari, Salti & Di Stefano, ECCV 2010): the covariance is taken
about the query point p (not the centroid) with weights (r - d), x is the eigenvector of the
largest eigenvalue, z of the smallest, each sign chosen so that most neighbours lie on its
positive side, and y = z x x. All of it runs on flat neighbour-pair arrays with np.bincount
and a batched np.linalg.eigh: no Python loop per point.

`z_toward` replaces the majority rule for z by a known orientation (z . z_toward >= 0): the
direction to the sensor for a depth view (visible surfaces face the camera), outwards for a
closed object model. On partial views the majority rule flips z at about a quarter of the
points of a small smooth object relative to the same points of its full model (sim mustard
bottle: 24%); oriented, 2%.

`up` (3,) replaces the largest-eigenvector x by the up direction projected onto the tangent
plane, where the surface is not near horizontal (the projection is at least 0.3 long): a
gravity-aligned frame, for objects that stand upright in both clouds. On smooth patches the
eigenvector x is ill-defined (on the sim mustard bottle's view against its mesh it was within
20 deg at only 29% of the points); with `up` the view's descriptor finds its true counterpart
on the mesh first 24% of the time instead of 7% (the true LRF gives 54%).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._cloud import FloatArray, IntArray, Neighbours


@dataclass(frozen=True)
class LocalFrames:
    """Per-query local reference frames.

    rotation: (N, 3, 3), columns are the frame's x, y, z axes expressed in the cloud frame, so
    `(q - p) @ rotation[i]` gives a neighbour's coordinates in frame i (metres).
    eigenvalues: (N, 3) ascending (m^2); counts: (N,) neighbours used; valid: (N,) at least
    `min_neighbours` neighbours (invalid frames are the identity).
    """

    rotation: FloatArray
    eigenvalues: FloatArray
    counts: IntArray
    valid: np.ndarray

    @property
    def surface_variation(self) -> FloatArray:
        """lambda_min / sum(lambda) in [0, 1/3]: 0 on a plane, larger on edges and corners."""
        total = self.eigenvalues.sum(axis=1)
        return np.where(total > 0, self.eigenvalues[:, 0] / np.maximum(total, 1e-300), 0.0)


def local_frames(
    queries_m: FloatArray,
    support_m: FloatArray,
    nb: Neighbours,
    radius_m: float,
    *,
    min_neighbours: int = 5,
    diff: FloatArray | None = None,
    z_toward: FloatArray | None = None,
    up: FloatArray | None = None,
) -> LocalFrames:
    """SHOT-style LRF of every query point from its radius neighbours in `support_m`.

    `diff` may pass the precomputed (P, 3) offsets support - query of the pairs in `nb`.
    `z_toward` (N, 3): per query, a direction that z must not point against (module doc).
    `up` (3,): gravity-aligned x where the surface is not near horizontal (module doc).
    """
    n = nb.n_query
    if diff is None:
        diff = neighbour_offsets(queries_m, support_m, nb)
    w = np.maximum(radius_m - nb.dist_m, 0.0)
    wsum = np.bincount(nb.query, weights=w, minlength=n)
    counts = np.bincount(nb.query, minlength=n).astype(np.int64)
    cov = np.empty((n, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            s = np.bincount(nb.query, weights=w * diff[:, a] * diff[:, b], minlength=n)
            cov[:, a, b] = s
            cov[:, b, a] = s
    valid = (counts >= min_neighbours) & (wsum > 0)
    # Scale to O(1) (divide by r^2) so the closed-form solver works at any unit.
    cov[valid] /= (wsum[valid] * radius_m**2)[:, None, None]
    cov[~valid] = np.eye(3)
    eigenvalues, x, z = symmetric_eig3(cov)
    eigenvalues *= radius_m**2
    # Sign disambiguation: point each axis towards the (r - d)-weighted majority of the
    # neighbours; the continuous weights make exact ties, where the sign would be arbitrary, rare.
    sx = np.bincount(nb.query, weights=w * np.sign(np.einsum("pk,pk->p", diff, x[nb.query])), minlength=n)
    sz = np.bincount(nb.query, weights=w * np.sign(np.einsum("pk,pk->p", diff, z[nb.query])), minlength=n)
    x = np.where((sx < 0)[:, None], -x, x)
    if z_toward is not None:
        toward = np.asarray(z_toward, dtype=np.float64)
        if toward.shape != (n, 3):
            raise ValueError(f"z_toward must be ({n}, 3), got {toward.shape}")
        sz = np.einsum("nk,nk->n", z, toward)
    z = np.where((sz < 0)[:, None], -z, z)
    if up is not None:
        u = np.asarray(up, dtype=np.float64).reshape(3)
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        tangent = u[None] - (z @ u)[:, None] * z
        length = np.linalg.norm(tangent, axis=1)
        tilted = length >= 0.3
        x = np.where(tilted[:, None], tangent / np.maximum(length, 1e-12)[:, None], x)
    y = np.cross(z, x)
    rotation = np.stack([x, y, z], axis=2)
    rotation[~valid] = np.eye(3)
    eigenvalues[~valid] = 0.0
    return LocalFrames(rotation, eigenvalues, counts, valid)


def _null_vector(m: FloatArray) -> FloatArray:
    """Unit vector most orthogonal to the rows of each (N, 3, 3) matrix (its near-null direction)."""
    c = np.stack([np.cross(m[:, 0], m[:, 1]), np.cross(m[:, 0], m[:, 2]), np.cross(m[:, 1], m[:, 2])], axis=1)
    norms = np.linalg.norm(c, axis=2)
    best = np.argmax(norms, axis=1)
    rows = np.arange(len(m))
    v = c[rows, best]
    n = norms[rows, best]
    fallback = n <= 1e-30
    v[fallback] = (1.0, 0.0, 0.0)
    n[fallback] = 1.0
    return v / n[:, None]


def symmetric_eig3(a: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closed-form eigen-decomposition of symmetric (N, 3, 3) matrices.

    Returns ascending eigenvalues (N, 3), the unit eigenvector of the largest eigenvalue and
    that of the smallest (N, 3) each; the largest is re-orthogonalised against the smallest.
    Uses the trigonometric solution (Smith 1961) and cross products of the rows of A - lambda I,
    about 20x faster than a stacked np.linalg.eigh on many small matrices.
    """
    q = np.trace(a, axis1=1, axis2=2) / 3.0
    p1 = a[:, 0, 1] ** 2 + a[:, 0, 2] ** 2 + a[:, 1, 2] ** 2
    p2 = (a[:, 0, 0] - q) ** 2 + (a[:, 1, 1] - q) ** 2 + (a[:, 2, 2] - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    eye = np.eye(3)[None]
    safe_p = np.where(p > 0, p, 1.0)
    b = (a - q[:, None, None] * eye) / safe_p[:, None, None]
    half_det = np.clip(np.linalg.det(b) / 2.0, -1.0, 1.0)
    phi = np.arccos(half_det) / 3.0
    largest = q + 2.0 * p * np.cos(phi)
    smallest = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    middle = 3.0 * q - largest - smallest
    values = np.stack([smallest, middle, largest], axis=1)
    z = _null_vector(a - smallest[:, None, None] * eye)
    x = _null_vector(a - largest[:, None, None] * eye)
    x = x - np.einsum("nk,nk->n", x, z)[:, None] * z
    xn = np.linalg.norm(x, axis=1)
    degenerate = xn <= 1e-12
    # Isotropic or degenerate: any unit vector orthogonal to z.
    alt = np.cross(z, np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    x[degenerate] = alt[degenerate]
    x /= np.linalg.norm(x, axis=1)[:, None]
    return values, x, z


def neighbour_offsets(queries_m: FloatArray, support_m: FloatArray, nb: Neighbours) -> FloatArray:
    """Offsets (P, 3) support - query of each neighbour pair, in the cloud's axes (metres)."""
    return support_m[nb.support] - queries_m[nb.query]


def to_local(diff: FloatArray, nb: Neighbours, rotation: FloatArray) -> FloatArray:
    """Neighbour offsets `diff` (P, 3) expressed in each query's LRF (metres)."""
    out = np.empty_like(diff)
    for k in range(3):
        out[:, k] = np.einsum("pj,pj->p", diff, rotation[nb.query, :, k])
    return out
