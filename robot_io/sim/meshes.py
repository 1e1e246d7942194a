"""Triangle meshes for the simulated home: boxes, furniture, household objects, people.

Everything is a :class:`TriMesh`: float32 vertices (N, 3) in metres, uint32 triangles (M, 3),
a colour per triangle (M, 3) float32 in [0, 1], and an instance id per triangle (M,) int32
(0 = structure: walls, floor, furniture). Household objects are built from trimesh
primitives or loaded from the decimated YCB models in ``assets/ycb`` (CC BY 4.0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np
import numpy.typing as npt

ASSETS = Path(__file__).resolve().parent / "assets"

F32 = npt.NDArray[np.float32]


@dataclass(frozen=True)
class TriMesh:
    """A coloured, labelled triangle soup (see the module docstring for shapes)."""

    vertices: F32
    triangles: npt.NDArray[np.uint32]
    colors: F32
    instance_ids: npt.NDArray[np.int32]
    texture_uvs: F32 | None = None
    """Optional texture coordinates (M, 3, 2) in [0, 1] per triangle corner: u right, v down."""
    texture_ids: npt.NDArray[np.int16] | None = None
    """Optional texture per triangle (M,): an index into :func:`textures`, -1 = none."""
    corner_normals: F32 | None = None
    """Optional smooth-shading normals (M, 3, 3) per triangle corner (unit, mesh frame);
    the renderer interpolates them and adds a glossy highlight. None = flat shading."""

    @staticmethod
    def of(
        vertices: npt.ArrayLike,
        triangles: npt.ArrayLike,
        color_rgb: tuple[int, int, int] | npt.NDArray[np.float32],
        instance_id: int = 0,
    ) -> TriMesh:
        """A mesh of one colour (0-255 RGB) or per-triangle colours (M, 3) in [0, 1]."""
        v = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.uint32).reshape(-1, 3)
        if isinstance(color_rgb, tuple):
            c = np.tile(np.asarray(color_rgb, np.float32) / 255.0, (len(t), 1))
        else:
            c = np.asarray(color_rgb, np.float32).reshape(len(t), 3)
        return TriMesh(v, t, c, np.full(len(t), instance_id, np.int32))

    @staticmethod
    def concat(meshes: list[TriMesh]) -> TriMesh:
        if not meshes:
            return TriMesh(
                np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32),
                np.zeros((0, 3), np.float32), np.zeros(0, np.int32),
            )  # fmt: skip
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        uvs = tex = cn = None
        if any(m.texture_ids is not None for m in meshes):
            uvs = np.concatenate([m._uvs_or_zeros() for m in meshes])
            tex = np.concatenate([m._tex_or_none() for m in meshes])
        if any(m.corner_normals is not None for m in meshes):
            # flat triangles get NaN rows: the renderer keeps their face normal
            cn = np.concatenate(
                [m.corner_normals if m.corner_normals is not None else np.full((len(m.triangles), 3, 3), np.nan, np.float32)
                 for m in meshes]
            )  # fmt: skip
        return TriMesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.triangles + np.uint32(o) for m, o in zip(meshes, offsets, strict=True)]),
            np.concatenate([m.colors for m in meshes]),
            np.concatenate([m.instance_ids for m in meshes]),
            uvs,
            tex,
            cn,
        )

    def _uvs_or_zeros(self) -> F32:
        if self.texture_uvs is not None:
            return self.texture_uvs
        return np.zeros((len(self.triangles), 3, 2), np.float32)

    def _tex_or_none(self) -> npt.NDArray[np.int16]:
        if self.texture_ids is not None:
            return self.texture_ids
        return np.full(len(self.triangles), -1, np.int16)

    def transformed(self, x_m: float, y_m: float, z_m: float = 0.0, yaw_rad: float = 0.0) -> TriMesh:
        """The mesh rotated by ``yaw_rad`` about z, then translated."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], np.float32)
        v = self.vertices @ rot.T + np.array([x_m, y_m, z_m], np.float32)
        cn = None if self.corner_normals is None else (self.corner_normals @ rot.T).astype(np.float32)
        return replace(self, vertices=v.astype(np.float32), corner_normals=cn)

    def with_instance(self, instance_id: int) -> TriMesh:
        return replace(self, instance_ids=np.full_like(self.instance_ids, instance_id))

    def face_normals(self) -> F32:
        """Unit normals per triangle (M, 3)."""
        v = self.vertices[self.triangles]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return (n / np.maximum(norm, 1e-12)).astype(np.float32)


_BOX_VERTS = np.array([[x, y, z] for z in (-0.5, 0.5) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], np.float32)
_BOX_TRIS = np.array(
    [
        [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6],  # bottom, top
        [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],  # -y, +y
        [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],  # -x, +x
    ],
    np.uint32,
)  # fmt: skip


def box(
    center: tuple[float, float, float],
    size: tuple[float, float, float],
    color_rgb: tuple[int, int, int],
    *,
    yaw_rad: float = 0.0,
    instance_id: int = 0,
) -> TriMesh:
    """An upright box with centre ``center`` (x, y, z) and extents ``size`` (dx, dy, dz)."""
    local = TriMesh.of(_BOX_VERTS * np.asarray(size, np.float32), _BOX_TRIS, color_rgb, instance_id)
    return local.transformed(*center, yaw_rad=yaw_rad)


def _from_trimesh(mesh: object, color_rgb: tuple[int, int, int], instance_id: int = 0) -> TriMesh:
    return TriMesh.of(mesh.vertices, mesh.faces, color_rgb, instance_id)  # type: ignore[attr-defined]


def _shade_by_height(mesh: TriMesh, bands: list[tuple[float, tuple[int, int, int]]]) -> TriMesh:
    """Recolour triangles by the height of their centroid: ``bands`` of (z_min_m, colour)."""
    z = mesh.vertices[mesh.triangles].mean(axis=1)[:, 2]
    colors = mesh.colors.copy()
    for z_min, rgb in sorted(bands):
        colors[z >= z_min] = np.asarray(rgb, np.float32) / 255.0
    return replace(mesh, colors=colors)


def _smooth(mesh: TriMesh, crease_deg: float = 40.0) -> TriMesh:
    """``mesh`` with smooth-shading corner normals: each corner averages the area-weighted
    normals of the triangles at its vertex that bend less than ``crease_deg`` from its own
    triangle (so a cylinder's side is round and its rim stays sharp)."""
    v = mesh.vertices[mesh.triangles].astype(np.float64)
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])  # length = 2 x area
    unit = cross / np.maximum(np.linalg.norm(cross, axis=1, keepdims=True), 1e-12)
    n_tri = len(mesh.triangles)
    # (corner, triangle at the same vertex) pairs via the vertex -> triangles incidence
    order = np.argsort(mesh.triangles.ravel(), kind="stable")
    verts = mesh.triangles.ravel()[order]
    tri_of = order // 3
    starts = np.searchsorted(verts, np.arange(len(mesh.vertices)))
    ends = np.searchsorted(verts, np.arange(len(mesh.vertices)), side="right")
    corner_v = mesh.triangles.ravel()
    counts = (ends - starts)[corner_v]
    corner = np.repeat(np.arange(3 * n_tri), counts)
    offs = np.arange(len(corner)) - np.repeat(np.cumsum(counts) - counts, counts)
    other = tri_of[np.repeat(starts[corner_v], counts) + offs]
    own = corner // 3
    ok = np.einsum("ij,ij->i", unit[own], unit[other]) >= math.cos(math.radians(crease_deg))
    acc = np.zeros((3 * n_tri, 3))
    np.add.at(acc, corner[ok], cross[other[ok]])
    acc /= np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-12)
    return replace(mesh, corner_normals=acc.reshape(n_tri, 3, 3).astype(np.float32))


@cache
def textures() -> tuple[F32, ...]:
    """Every texture ``texture_ids`` can name: the faces (:data:`FACE_FILES`) first, then the
    household objects' procedural textures (:data:`textures.OBJECT_TEXTURES`)."""
    from .textures import OBJECT_TEXTURES

    return face_textures() + tuple(make() for make in OBJECT_TEXTURES.values())


def texture_id(name: str) -> int:
    """The ``texture_ids`` value of an object texture (a key of ``textures.OBJECT_TEXTURES``)."""
    from .textures import OBJECT_TEXTURES

    return len(FACE_FILES) + list(OBJECT_TEXTURES).index(name)


def _with_texture(
    mesh: TriMesh, mask: npt.NDArray[np.bool_], uv_of: Callable[[F32], F32], texture: str
) -> TriMesh:
    """``mesh`` with the triangles in ``mask`` textured: ``uv_of`` maps corner points (K, 3)
    of the mesh's frame to texture coordinates (K, 2)."""
    uvs = mesh._uvs_or_zeros().copy()
    tex = mesh._tex_or_none().copy()
    corners = mesh.vertices[mesh.triangles[mask]].reshape(-1, 3)
    uvs[mask] = uv_of(corners).reshape(-1, 3, 2)
    tex[mask] = texture_id(texture)
    return replace(mesh, texture_uvs=uvs.astype(np.float32), texture_ids=tex)


def _facing(mesh: TriMesh, direction: tuple[float, float, float]) -> npt.NDArray[np.bool_]:
    return np.asarray(mesh.face_normals() @ np.asarray(direction, np.float32) > 0.9)


def _around(z_bottom_m: float, z_top_m: float) -> Callable[[F32], F32]:
    """Cylindrical coordinates about the z axis: u once round (from -x, anticlockwise seen
    from above), v from ``z_top_m`` (0) down to ``z_bottom_m`` (1)."""

    def uv(p: F32) -> F32:
        u = (np.arctan2(p[:, 1], p[:, 0]) / (2 * math.pi) + 0.5).reshape(-1, 3)
        # A triangle across the seam gets its small u's lifted past 1; the lookup wraps them.
        seam = (u.max(axis=1) - u.min(axis=1)) > 0.5
        u[seam] = np.where(u[seam] < 0.5, u[seam] + 1.0, u[seam])
        v = (z_top_m - p[:, 2]) / (z_top_m - z_bottom_m)
        return np.column_stack([u.ravel(), v]).astype(np.float32)

    return uv


def _planar(origin: tuple[float, float, float], u_axis: tuple[float, float, float],
            v_axis: tuple[float, float, float]) -> Callable[[F32], F32]:  # fmt: skip
    """Planar coordinates: (p - origin) . axis / |axis|^2 for u and v."""
    o, a, b = (np.asarray(x, np.float32) for x in (origin, u_axis, v_axis))

    def uv(p: F32) -> F32:
        d = p - o
        return np.column_stack([d @ a / (a @ a), d @ b / (b @ b)]).astype(np.float32)

    return uv


def _rigid(mesh: TriMesh, matrix: npt.NDArray[np.float64]) -> TriMesh:
    rot = matrix[:3, :3].astype(np.float32)
    v = mesh.vertices @ rot.T + matrix[:3, 3].astype(np.float32)
    cn = None if mesh.corner_normals is None else (mesh.corner_normals @ rot.T).astype(np.float32)
    return replace(mesh, vertices=v.astype(np.float32), corner_normals=cn)


# --- household objects, local frame: centred in x/y, bottom at z = 0 ---------------------------


def mug() -> TriMesh:
    """A coffee mug: 8 cm wide, 10 cm tall, open at the top (a dark inside), a handle on +x,
    a printed glaze round the outside."""
    import trimesh

    wall = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.1, sections=24)
    wall.apply_translation((0, 0, 0.05))
    floor = trimesh.creation.cylinder(radius=0.036, height=0.008, sections=24)
    floor.apply_translation((0, 0, 0.004))
    # the handle: the outer half of a ring in the x-z plane
    ring = trimesh.creation.torus(major_radius=0.026, minor_radius=0.006, major_sections=20, minor_sections=8)
    ring.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
    ring.apply_translation((0.038, 0, 0.05))
    ring.update_faces(ring.triangles_center[:, 0] > 0.038)
    body = _from_trimesh(wall, (200, 40, 40))
    centres = body.vertices[body.triangles].mean(axis=1)
    outward = np.einsum("ij,ij->i", body.face_normals()[:, :2], centres[:, :2]) > 0
    inside = ~outward & (np.abs(body.face_normals()[:, 2]) < 0.5)
    colors = body.colors.copy()
    colors[inside] = np.asarray((120, 30, 30), np.float32) / 255.0
    body = replace(body, colors=colors)
    outside = outward & (np.abs(body.face_normals()[:, 2]) < 0.5)
    body = _with_texture(body, outside, _around(0.0, 0.1), "mug_print")
    return _smooth(
        TriMesh.concat([body, _from_trimesh(floor, (110, 28, 28)), _from_trimesh(ring, (190, 35, 35))])
    )


def _lathe(
    profile: list[tuple[float, float]], color_rgb: tuple[int, int, int], sections: int = 32
) -> TriMesh:
    """A surface of revolution about z of a (radius, z) profile, bottom centre to top centre."""
    import trimesh

    return _from_trimesh(
        trimesh.creation.revolve(np.asarray(profile, np.float64), sections=sections), color_rgb
    )


def water_bottle() -> TriMesh:
    """A 0.5 l PET water bottle: 6.8 cm wide, 24 cm tall, a round shoulder into a narrow neck,
    clear blue-tinted plastic with a wrap-around label on the body, a blue cap."""
    import trimesh

    profile = [(0.0, 0.0), (0.033, 0.0), (0.034, 0.004), (0.034, 0.15), (0.032, 0.17), (0.025, 0.19),
               (0.017, 0.205), (0.015, 0.212), (0.015, 0.22), (0.0, 0.22)]  # fmt: skip
    body = _lathe(profile, (210, 225, 235))
    centres = body.vertices[body.triangles].mean(axis=1)
    side = (np.abs(body.face_normals()[:, 2]) < 0.5) & (centres[:, 2] < 0.15)
    body = _with_texture(body, side, _around(0.0, 0.15), "bottle_label")
    cap = trimesh.creation.cylinder(radius=0.017, height=0.02, sections=16)
    cap.apply_translation((0, 0, 0.23))
    return _smooth(TriMesh.concat([body, _from_trimesh(cap, (30, 80, 200))]))


def laptop() -> TriMesh:
    """An open laptop: 33 x 23 cm base with a keyboard, the screen on -x tilted back, showing
    a desktop towards +x (where its user sits)."""
    import trimesh

    base = _from_trimesh(trimesh.creation.box(extents=(0.23, 0.33, 0.02)), (60, 60, 65))
    # keyboard: seen by the user (at +x, facing -x) with the hinge side (-x) at the top
    base = _with_texture(base, _facing(base, (0, 0, 1)), _planar((-0.115, -0.165, 0), (0, 0.33, 0), (0.23, 0, 0)),
                         "laptop_keyboard")  # fmt: skip
    base = _rigid(base, trimesh.transformations.translation_matrix((0, 0, 0.01)))
    screen = _from_trimesh(trimesh.creation.box(extents=(0.01, 0.33, 0.22)), (30, 30, 35))
    screen = _with_texture(screen, _facing(screen, (1, 0, 0)), _planar((0, -0.165, 0.11), (0, 0.33, 0), (0, 0, -0.22)),
                           "laptop_screen")  # fmt: skip
    screen = _with_texture(screen, _facing(screen, (-1, 0, 0)), _planar((0, 0.165, 0.11), (0, -0.33, 0), (0, 0, -0.22)),
                           "laptop_lid")  # fmt: skip
    tilt = trimesh.transformations.rotation_matrix(math.radians(-15), (0, 1, 0))
    screen = _rigid(screen, trimesh.transformations.translation_matrix((-0.125, 0, 0.125)) @ tilt)
    return TriMesh.concat([base, screen])


def book() -> TriMesh:
    """A standing book: 3 cm thick (x), 15 cm deep (y), 22 cm tall, its printed front cover on
    -x, the page block on +y and on top."""
    import trimesh

    cover = _from_trimesh(trimesh.creation.box(extents=(0.03, 0.15, 0.22)), (30, 90, 160))
    cover = _with_texture(cover, _facing(cover, (-1, 0, 0)), _planar((0, 0.075, 0.11), (0, -0.15, 0), (0, 0, -0.22)),
                          "book_cover")  # fmt: skip
    pages = _planar((-0.015, 0, 0.11), (0.03, 0, 0), (0, 0, -0.22))
    cover = _with_texture(cover, _facing(cover, (0, 1, 0)) | _facing(cover, (0, 0, 1)), pages, "book_pages")
    return _rigid(cover, np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.11], [0, 0, 0, 1]], np.float64))


YCB_COLORS: dict[str, list[tuple[float, tuple[int, int, int]]]] = {
    # (z from the bottom in m, colour) bands: the texture maps are not shipped, these are
    # the objects' dominant colours.
    "YcbCrackerBox": [(0.0, (205, 35, 30)), (0.17, (240, 200, 40))],
    "YcbMustardBottle": [(0.0, (240, 205, 20)), (0.16, (225, 60, 30))],
    "YcbTomatoSoupCan": [(0.0, (200, 30, 30)), (0.035, (235, 235, 230)), (0.075, (200, 30, 30))],
    "YcbMasterChefCan": [(0.0, (40, 80, 170)), (0.12, (190, 190, 195))],
}


@cache
def ycb(name: str) -> TriMesh:
    """A decimated YCB model (e.g. "YcbBanana") centred in x/y with its bottom at z = 0."""
    import trimesh

    path = ASSETS / "ycb" / name / "model.obj"
    mesh = trimesh.load(path, force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    v = np.asarray(mesh.vertices, np.float32)
    lo, hi = v.min(axis=0), v.max(axis=0)
    v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]], np.float32)
    out = TriMesh.of(v, mesh.faces, (200, 200, 200))
    if name == "YcbBanana":
        return _smooth(_banana_colours(out))
    return _smooth(_shade_by_height(out, YCB_COLORS.get(name, [(0.0, (200, 200, 200))])))


def _banana_colours(mesh: TriMesh) -> TriMesh:
    """A ripe banana: bright yellow peel, the stem and the flower end (6 % of its length at
    each end, along its long axis) brown."""
    xy = mesh.vertices[:, :2] - mesh.vertices[:, :2].mean(axis=0)
    axis = np.linalg.eigh(xy.T @ xy)[1][:, -1]
    t = mesh.vertices[mesh.triangles].mean(axis=1)[:, :2] @ axis
    f = (t - t.min()) / max(float(np.ptp(t)), 1e-9)
    colors = np.tile(np.asarray((250, 220, 60), np.float32) / 255.0, (len(f), 1))
    colors[(f < 0.06) | (f > 0.94)] = np.asarray((110, 80, 30), np.float32) / 255.0
    return replace(mesh, colors=colors)


# --- people -------------------------------------------------------------------------------------


FACE_FILES: tuple[str, ...] = ("eileen_collins.jpg", "grace_hopper.jpg")
"""Face textures in ``assets/faces`` (public-domain portraits, see its NOTICE.md)."""


@cache
def face_textures() -> tuple[F32, ...]:
    """The face textures as float32 RGB (H, W, 3) in [0, 1], indexed by ``texture_ids``."""
    import cv2

    out = []
    for name in FACE_FILES:
        bgr = cv2.imread(str(ASSETS / "faces" / name), cv2.IMREAD_COLOR)
        if bgr is None:
            raise FileNotFoundError(f"missing simulator face texture {ASSETS / 'faces' / name}")
        out.append((bgr[:, :, ::-1] / 255.0).astype(np.float32))
    return tuple(out)


def _face_head(
    radius_m: float, centre_z_m: float, skin_rgb: tuple[int, int, int], face: int | None
) -> TriMesh:
    """A head sphere; with ``face``, the front half (+x) carries that face texture, projected
    along x so that the face looks right when seen from the front."""
    import trimesh

    head = trimesh.creation.icosphere(subdivisions=1 if face is None else 3, radius=radius_m)
    head.apply_translation((0, 0, centre_z_m))
    mesh = _from_trimesh(head, skin_rgb)
    if face is None:
        return mesh
    corners = mesh.vertices[mesh.triangles]  # (M, 3, 3)
    front = corners[:, :, 0].mean(axis=1) > 0.0
    uvs = np.stack(
        [
            0.5 + corners[:, :, 1] / (2 * radius_m),  # +y (the person's left) is image right
            0.5 - (corners[:, :, 2] - centre_z_m) / (2 * radius_m),
        ],
        axis=-1,
    )
    tex = np.where(front, face % len(FACE_FILES), -1).astype(np.int16)
    return TriMesh(
        mesh.vertices, mesh.triangles, mesh.colors, mesh.instance_ids,
        np.clip(uvs, 0.0, 1.0).astype(np.float32), tex,
    )  # fmt: skip


@cache
def person(
    shirt_rgb: tuple[int, int, int],
    trousers_rgb: tuple[int, int, int] = (40, 45, 70),
    face: int | None = None,
) -> TriMesh:
    """A 1.72 m person in the local frame (feet at z = 0, facing +x): two legs, torso, head.

    The legs are two 0.13 m wide cylinders 0.2 m apart, so a laser at knee height sees two
    leg-sized arcs as it does on real people. ``face`` (0, 1, ...) paints face texture
    ``face % len(FACE_FILES)`` on the front of the head; None keeps a plain head.
    """
    import trimesh

    legs = []
    for side in (-1.0, 1.0):
        leg = trimesh.creation.cylinder(radius=0.065, height=0.85, sections=12)
        leg.apply_translation((0, 0.1 * side, 0.425))
        legs.append(_from_trimesh(leg, trousers_rgb))
    torso = trimesh.creation.cylinder(radius=0.2, height=0.6, sections=12)
    torso.apply_scale((0.8, 1.0, 1.0))
    torso.apply_translation((0, 0, 1.15))
    return TriMesh.concat(
        [*legs, _from_trimesh(torso, shirt_rgb), _face_head(0.11, 1.61, (225, 180, 150), face)]
    )
