"""CPU ray casting of the simulated home with open3d's ``RaycastingScene``.

Static geometry (structure and the objects at rest) lives in one scene that is rebuilt only
when an object is picked or placed; moving geometry (people, a carried object) goes into a
small scene rebuilt per frame, and each ray takes the nearer of the two hits. Colour is the
hit triangle's colour (or its texel, for textured triangles: faces, the objects' labels,
screens and covers) with Lambertian shading (a light from above plus a headlight); depth
is measured along the optical axis, in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..messages import CameraIntrinsics
from .meshes import TriMesh, textures

try:
    import open3d as o3d
except ImportError as exc:  # pragma: no cover - open3d is a required dependency
    raise ImportError("the simulated home needs open3d: pip install open3d") from exc

_LIGHT = (np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])).astype(np.float32)
_BACKGROUND = np.array([0.0, 0.0, 0.0], np.float32)
_CHUNK_RAYS = 76_800  # one 320x240 image
_LAMP_RGB = np.array([1.0, 0.86, 0.62], np.float32)  # a warm (about 3000 K) bulb
_GLOSS = 0.35  # strength of the specular highlight on smooth-shaded (household) objects


class _Scene:
    """One ``RaycastingScene`` plus per-triangle colour, key-light term and instance id.

    The per-triangle tables have one extra last row for "no hit", so a missed ray's index -1
    looks up the background without masking.
    """

    def __init__(self, mesh: TriMesh, light: npt.NDArray[np.float32] = _LIGHT) -> None:
        self.empty = len(mesh.triangles) == 0
        self.scene = o3d.t.geometry.RaycastingScene()
        if not self.empty:
            self.scene.add_triangles(
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.vertices)),
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.triangles)),
            )
        # Two-sided Lambertian term for the key light, precomputed per triangle.
        key = np.abs(mesh.face_normals() @ light)
        self.key = np.append(key, 0.0).astype(np.float32)
        self.colors = np.vstack([mesh.colors, _BACKGROUND]).astype(np.float32)
        self.ids = np.append(mesh.instance_ids, 0).astype(np.int32)
        self.texture_uvs = mesh.texture_uvs
        self.texture_ids = None if mesh.texture_ids is None else np.append(mesh.texture_ids, -1)
        self.corner_normals = mesh.corner_normals
        self.smooth_tri = (
            None if mesh.corner_normals is None else np.append(~np.isnan(mesh.corner_normals[:, 0, 0]), False)
        )
        self.textured = self.texture_ids is not None and bool((self.texture_ids >= 0).any())
        self.needs_barycentric = self.textured or self.smooth_tri is not None

    def cast(
        self, rays: npt.NDArray[np.float32], *, normals: bool = False, barycentric: bool = False
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.int64],
        npt.NDArray[np.float32] | None,
        npt.NDArray[np.float32] | None,
    ]:
        """Hit distance (in units of the ray direction's length; inf = miss), triangle index
        (-1 = miss) and, if asked, the hit triangles' unit normals (N, 3) and the hits'
        barycentric weights (N, 2) of the triangle's second and third vertex (one cast)."""
        shape = rays.shape[:-1]
        if self.empty:
            nrm = np.zeros((*shape, 3), np.float32) if normals else None
            bary = np.zeros((*shape, 2), np.float32) if barycentric else None
            return np.full(shape, np.inf, np.float32), np.full(shape, -1, np.int64), nrm, bary
        flat = rays.reshape(-1, 6)
        n = len(flat)
        t = np.empty(n, np.float32)
        prim = np.empty(n, np.int64)
        nrm = np.empty((n, 3), np.float32) if normals else None
        uvw = np.empty((n, 2), np.float32) if barycentric else None
        # open3d holds the GIL while it casts: chunks let other Python threads (the console's
        # servers, the safety watchdog) run between them.
        for i in range(0, n, _CHUNK_RAYS):
            ans = self.scene.cast_rays(
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(flat[i : i + _CHUNK_RAYS]))
            )
            t[i : i + _CHUNK_RAYS] = ans["t_hit"].numpy()
            # INVALID_ID is 2**32 - 1, which reads as -1 through an int32 view.
            prim[i : i + _CHUNK_RAYS] = ans["primitive_ids"].numpy().view(np.int32)
            if nrm is not None:
                nrm[i : i + _CHUNK_RAYS] = ans["primitive_normals"].numpy()
            if uvw is not None:
                uvw[i : i + _CHUNK_RAYS] = ans["primitive_uvs"].numpy()
        return (
            t.reshape(shape),
            prim.reshape(shape),
            None if nrm is None else nrm.reshape(*shape, 3),
            None if uvw is None else uvw.reshape(*shape, 2),
        )

    def smooth_normals(
        self, prim: npt.NDArray[np.int64], bary: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float32]]:
        """For hits (``prim``, ``bary`` from :meth:`cast`): the indices (K,) of those on
        smooth-shaded triangles and their interpolated unit normals (K, 3). Index arrays, not
        masks: a few hundred of the image's rays hit such triangles."""
        if self.smooth_tri is None or self.corner_normals is None:
            return np.zeros(0, np.int64), np.zeros((0, 3), np.float32)
        sm = np.flatnonzero(self.smooth_tri[prim])
        b = bary[sm]
        w = np.column_stack([1.0 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]]).astype(np.float32)
        n = np.einsum("kc,kcd->kd", w, self.corner_normals[prim[sm]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-6)
        return sm, n.astype(np.float32)

    def texture_colors(
        self, prim: npt.NDArray[np.int64], bary: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float32]]:
        """For hits (``prim`` (N,), barycentric weights ``bary`` (N, 2) from :meth:`cast`):
        the indices (K,) of those on textured triangles and their texel colours (K, 3) in
        [0, 1], nearest texel at the hit's texture coordinates (u past 1 wraps round)."""
        if self.texture_ids is None or self.texture_uvs is None:
            return np.zeros(0, np.int64), np.zeros((0, 3), np.float32)
        tex = self.texture_ids[prim]
        textured = np.flatnonzero(tex >= 0)
        if len(textured) == 0:
            return textured, np.zeros((0, 3), np.float32)
        p = prim[textured]
        b = bary[textured]
        w = np.column_stack([1.0 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]]).astype(np.float32)
        uv = np.einsum("kc,kcd->kd", w, self.texture_uvs[p])
        u = np.where(uv[:, 0] > 1.0, uv[:, 0] - 1.0, uv[:, 0])
        out = np.empty((len(p), 3), np.float32)
        images = textures()
        tex_hit = tex[textured]
        for t_id in np.unique(tex_hit):
            sel = tex_hit == t_id
            img = images[int(t_id)]
            h, wdt = img.shape[:2]
            col = np.clip((u[sel] * wdt).astype(np.int64), 0, wdt - 1)
            row = np.clip((uv[sel, 1] * h).astype(np.int64), 0, h - 1)
            out[sel] = img[row, col]
        return textured, out


@dataclass(frozen=True)
class RenderResult:
    """rgb uint8 (H, W, 3); depth_m float32 (H, W) along the optical axis, inf = no hit;
    instance_ids int32 (H, W), 0 = structure or nothing."""

    rgb: npt.NDArray[np.uint8]
    depth_m: npt.NDArray[np.float32]
    instance_ids: npt.NDArray[np.int32]


class Renderer:
    """Renders RGB-D images and laser scans of a static scene plus per-frame moving meshes.

    ``light_intensity`` scales the room light (ambient + key light, not the headlight),
    ``light_color_rgb`` tints it per channel and ``light_direction`` points towards the key
    light in the world frame; the defaults give the original shading exactly. Lamps switched
    on (:meth:`set_lamps`) add warm point lights: Lambertian, falling off with distance, no
    shadows.
    """

    def __init__(
        self,
        static: TriMesh,
        *,
        light_intensity: float = 1.0,
        light_color_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0),
        light_direction: tuple[float, float, float] | None = None,
    ) -> None:
        light = _LIGHT
        if light_direction is not None:
            d = np.asarray(light_direction, np.float64)
            light = (d / np.linalg.norm(d)).astype(np.float32)
        self._light = light
        self._room_light = float(light_intensity)
        self._tint = np.asarray(light_color_rgb, np.float32)
        self._static = _Scene(static, light)
        self._lamps: list[tuple[npt.NDArray[np.float32], float]] = []
        self._dirs_cache: dict[CameraIntrinsics, tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]] = {}
        self._cols_cache: dict[
            CameraIntrinsics, tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float32]]
        ] = {}

    def set_static(self, static: TriMesh) -> None:
        """Replace the static scene (after an object moved)."""
        self._static = _Scene(static, self._light)

    def set_lamps(self, lamps: Sequence[tuple[tuple[float, float, float], float]]) -> None:
        """The point lights that are on: (world position, strength at 1 m); () for none."""
        self._lamps = [(np.asarray(pos, np.float32), float(strength)) for pos, strength in lamps]

    def _lamp_light(
        self, rays: npt.NDArray[np.float32], t: npt.NDArray[np.float32], nrm: npt.NDArray[np.float32]
    ) -> npt.NDArray[np.float32]:
        """The lamps' light at each ray's hit, (N,): two-sided Lambertian, strength / (1 + d^2).
        Column by column on contiguous arrays (no (N, 3) temporaries per lamp): for three lamps
        at 640x480, 19.7 ms against 33.9 ms for the same sums by einsum."""
        hit = np.isfinite(t)
        depth = np.where(hit, t, np.float32(0.0))
        points = [rays[:, i] + depth * rays[:, 3 + i] for i in range(3)]
        normals = [np.ascontiguousarray(nrm[:, i]) for i in range(3)]
        light = np.zeros(len(t), np.float32)
        d2 = np.empty(len(t), np.float32)
        dot = np.empty(len(t), np.float32)
        v = np.empty(len(t), np.float32)
        for pos, strength in self._lamps:
            d2.fill(1e-6)
            dot.fill(0.0)
            for i in range(3):
                np.subtract(pos[i], points[i], out=v)
                dot += normals[i] * v
                v *= v
                d2 += v
            np.abs(dot, out=dot)
            dot /= np.sqrt(d2) * (np.float32(1.0) + d2)
            light += np.float32(strength) * dot
        light[~hit] = 0.0
        return light

    def _dirs_columns(
        self, k: CameraIntrinsics
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        d = self._camera_dirs(k)[0]
        if k not in self._cols_cache:
            self._cols_cache[k] = (
                np.ascontiguousarray(d[:, 0]), np.ascontiguousarray(d[:, 1]), np.ascontiguousarray(d[:, 2])
            )  # fmt: skip
        return self._cols_cache[k]

    def _camera_dirs(self, k: CameraIntrinsics) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Per-pixel ray directions in the optical frame with z = 1, and their inverse lengths."""
        if k not in self._dirs_cache:
            u, v = np.meshgrid(np.arange(k.width, dtype=np.float32), np.arange(k.height, dtype=np.float32))
            d = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
            self._dirs_cache[k] = (d.astype(np.float32), (1.0 / np.linalg.norm(d, axis=1)).astype(np.float32))
        return self._dirs_cache[k]

    def render(
        self,
        intrinsics: CameraIntrinsics,
        world_from_camera: npt.NDArray[np.float64],
        moving: Sequence[TriMesh] = (),
    ) -> RenderResult:
        """Render the camera at ``world_from_camera`` (optical frame, 4x4) with the static scene
        and the ``moving`` meshes (world frame; cast only where they can appear)."""
        _, inv_len = self._camera_dirs(intrinsics)
        rot = world_from_camera[:3, :3].astype(np.float32)
        n = len(inv_len)
        rays = np.empty((n, 6), np.float32)
        rays[:, :3] = world_from_camera[:3, 3]
        # Column by column: a BLAS matmul of (N, 3) x (3, 3) spins up threads that cost
        # milliseconds on a busy machine; this is 0.5 ms for 320x240.
        dx, dy, dz = self._dirs_columns(intrinsics)
        for i in range(3):
            rays[:, 3 + i] = dx * rot[i, 0] + dy * rot[i, 1] + dz * rot[i, 2]
        scene = self._static
        t, prim, nrm, bary = scene.cast(rays, normals=True, barycentric=scene.needs_barycentric)
        assert nrm is not None
        colors = np.take(scene.colors, prim, axis=0)
        key = np.take(scene.key, prim)
        ids = np.take(scene.ids, prim)
        glossy = np.zeros(n, bool)
        if bary is not None:  # the household objects' labels, screens, covers; round shapes
            textured, texels = scene.texture_colors(prim, bary)
            colors[textured] = texels
            smooth, sn = scene.smooth_normals(prim, bary)
            if len(smooth):
                nrm[smooth] = sn
                key[smooth] = np.abs(sn @ self._light)
                glossy[smooth] = True
        roi = self._moving_roi(intrinsics, world_from_camera, moving)
        if roi is not None:
            dyn = _Scene(TriMesh.concat(list(moving)), self._light)
            sel = np.flatnonzero(roi)
            t2, prim2, nrm2, bary2 = dyn.cast(np.ascontiguousarray(rays[sel]), normals=True,
                                              barycentric=dyn.needs_barycentric)  # fmt: skip
            assert nrm2 is not None
            near = t2 < t[sel]
            if near.any():
                idx, p2 = sel[near], prim2[near]
                t[idx] = t2[near]
                colors[idx] = dyn.colors[p2]
                if bary2 is not None:  # people's faces, a carried object's label
                    textured, texels = dyn.texture_colors(p2, bary2[near])
                    colors[idx[textured]] = texels
                key[idx] = dyn.key[p2]
                ids[idx] = dyn.ids[p2]
                nrm[idx] = nrm2[near]
                glossy[idx] = False
                if bary2 is not None:  # a carried object stays round
                    smooth, sn = dyn.smooth_normals(p2, bary2[near])
                    if len(smooth):
                        nrm[idx[smooth]] = sn
                        key[idx[smooth]] = np.abs(sn @ self._light)
                        glossy[idx[smooth]] = True
        head = np.abs(np.einsum("ij,ij->i", nrm, rays[:, 3:])) * inv_len
        if self._lamps:  # warm light from the lamps that are on, on top of the room's
            room = (0.25 + 0.45 * key) * np.float32(self._room_light)
            lamp = self._lamp_light(rays, t, nrm)
            if np.all(self._tint == 1.0):  # untinted room light: one (N, 3) sum, not three
                lit = (room + 0.35 * head)[:, None] + lamp[:, None] * _LAMP_RGB
            else:
                lit = room[:, None] * self._tint + lamp[:, None] * _LAMP_RGB + (0.35 * head)[:, None]
            np.minimum(lit, 1.0, out=lit)
            lit *= colors
            lit *= 255.0
            rgb = lit.astype(np.uint8)
        elif self._room_light == 1.0 and np.all(self._tint == 1.0):
            shade = np.minimum(0.25 + 0.45 * key + 0.35 * head, 1.0) * 255.0
            rgb = (colors * shade[:, None]).astype(np.uint8)
        else:
            room = (0.25 + 0.45 * key) * np.float32(self._room_light)
            lit = room[:, None] * self._tint + (0.35 * head)[:, None]
            rgb = (colors * np.minimum(lit, 1.0) * 255.0).astype(np.uint8)
        shiny = np.flatnonzero(glossy)
        if len(shiny):  # a highlight of the headlight on glazed and plastic surfaces
            spec = (np.float32(_GLOSS) * head[shiny] ** 24 * 255.0)[:, None]
            rgb[shiny] = np.minimum(rgb[shiny].astype(np.float32) + spec, 255.0).astype(np.uint8)
        h, w = intrinsics.height, intrinsics.width
        # Directions have z = 1 in the optical frame, so t_hit is already depth along z.
        return RenderResult(rgb.reshape(h, w, 3), t.reshape(h, w), ids.reshape(h, w))

    @staticmethod
    def _moving_roi(
        k: CameraIntrinsics, world_from_camera: npt.NDArray[np.float64], moving: Sequence[TriMesh]
    ) -> npt.NDArray[np.bool_] | None:
        """Pixels (H*W,) the moving meshes may cover: the union of their projected bounding
        rectangles (the whole image for a mesh that straddles the camera plane); None if none."""
        mask = np.zeros((k.height, k.width), bool)
        camera_from_world = np.linalg.inv(world_from_camera)
        any_roi = False
        for mesh in moving:
            if not len(mesh.triangles):
                continue
            p = mesh.vertices.astype(np.float64) @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
            z = p[:, 2]
            if z.max() <= 1e-3:
                continue  # behind the camera
            if z.min() <= 1e-3:
                mask[:] = True
                return mask.ravel()
            u, v = k.fx * p[:, 0] / z + k.cx, k.fy * p[:, 1] / z + k.cy
            u0, u1 = max(int(np.floor(u.min())), 0), min(int(np.ceil(u.max())) + 1, k.width)
            v0, v1 = max(int(np.floor(v.min())), 0), min(int(np.ceil(v.max())) + 1, k.height)
            if u0 < u1 and v0 < v1:
                mask[v0:v1, u0:u1] = True
                any_roi = True
        return mask.ravel() if any_roi else None

    def cast_planar(
        self,
        origin_m: npt.ArrayLike,
        angles_world_rad: npt.ArrayLike,
        moving: Sequence[TriMesh] = (),
    ) -> npt.NDArray[np.float32]:
        """Horizontal ray lengths (inf = no hit) from ``origin_m`` at the given world yaw angles."""
        angles = np.asarray(angles_world_rad, np.float64)
        n = len(angles)
        rays = np.zeros((n, 6), np.float32)
        rays[:, :3] = np.asarray(origin_m, np.float32)
        rays[:, 3] = np.cos(angles)
        rays[:, 4] = np.sin(angles)
        t = self._static.cast(rays)[0]
        if any(len(m.triangles) for m in moving):
            t = np.minimum(t, _Scene(TriMesh.concat(list(moving))).cast(rays)[0])
        return t.astype(np.float32)
