"""Top-level `hri register` (pose of a known model in a scene) and `hri model-acquire`
(merge partial views of one object into a model). Both run SBP registration
(perception.keypoints)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

MESH_SUFFIXES = {".obj", ".stl", ".off", ".glb", ".gltf"}
CLOUD_SUFFIXES = {".ply", ".pcd", ".xyz", ".xyzn", ".pts"}


class CloudFileError(ValueError):
    """A cloud or mesh file is missing, of an unknown format, or holds no points."""


def load_cloud(path: Path, *, mesh_samples: int = 20000, seed: int = 0) -> Any:
    """Points (N, 3) float64 of a PLY / PCD / XYZ cloud or an OBJ / STL / OFF / GLB mesh.

    Meshes (and PLY files that hold faces) are sampled evenly over their surface with
    `mesh_samples` points, so a coarse mesh still gives a dense model; NaN points are dropped.
    Raises CloudFileError with the reason.
    """
    import numpy as np

    from perception.keypoints import finite_points

    path = Path(path)
    if not path.is_file():
        raise CloudFileError(f"no such file: {path}")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES | CLOUD_SUFFIXES:
        raise CloudFileError(f"{path.name}: unknown format {suffix!r} (use PLY, PCD, OBJ, STL, OFF or XYZ)")
    pts = np.zeros((0, 3))
    try:
        if suffix in MESH_SUFFIXES or suffix == ".ply":
            import trimesh

            loaded: Any = trimesh.load(path, force="mesh" if suffix in MESH_SUFFIXES else None)
            faces = getattr(loaded, "faces", None)
            if faces is not None and len(faces) > 0:
                pts = np.asarray(trimesh.sample.sample_surface_even(loaded, mesh_samples, seed=seed)[0])
            elif getattr(loaded, "vertices", None) is not None:
                pts = np.asarray(loaded.vertices, dtype=np.float64)
        if len(pts) == 0 and suffix in CLOUD_SUFFIXES:
            import open3d as o3d

            pts = np.asarray(o3d.io.read_point_cloud(path).points)
    except Exception as exc:  # trimesh / open3d raise many types on corrupt files
        raise CloudFileError(f"{path.name}: cannot read ({exc})") from exc
    pts = finite_points(np.asarray(pts, dtype=np.float64).reshape(-1, 3))
    if len(pts) == 0:
        raise CloudFileError(f"{path.name}: holds no finite points")
    return pts


def _xyz(text: str, option: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise ValueError(f"{option} must be X,Y,Z (three numbers), got {text!r}") from exc
    return x, y, z


def _fail(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(2)


def register(
    model: Annotated[Path, typer.Option(help="Object model: PLY, PCD or OBJ (meshes are surface-sampled).")],
    scene: Annotated[Path, typer.Option(help="Scene cloud: PCD, PLY or OBJ (NaN points are dropped).")],
    voxel_m: Annotated[
        float | None, typer.Option(help="Downsampling voxel in metres (default: from the model).")
    ] = None,
    radius_m: Annotated[
        float | None, typer.Option(help="SBP support radius in metres (default: 8 voxels).")
    ] = None,
    min_fitness: Annotated[
        float, typer.Option(help="Fitness below which no pose is reported as found.")
    ] = 0.3,
    viewpoint: Annotated[
        str | None,
        typer.Option(
            help="X,Y,Z of the sensor in the scene's frame when SCENE is one depth view (0,0,0 for a "
            "cloud in the camera frame): the model is then taken as a whole object, the scene is "
            "split into object-sized segments (planes removed) and each is tried."
        ),
    ] = None,
    up: Annotated[
        str | None,
        typer.Option(
            help="X,Y,Z up direction, when the object stands upright in SCENE as in MODEL's frame: "
            "gravity-aligned LRFs (e.g. 0,0,1 for z-up world and model frames)."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Find the pose of MODEL in SCENE (SBP keypoints + Hamming matches + RANSAC + ICP).

    JSON keys: found, pose (4x4 scene_from_model, metres), fitness, inlier_ratio, inlier_rmse_m,
    ms (total), timing_ms (per stage), keypoints (and segments, with --viewpoint). Exit code 2
    on bad input.
    """
    from perception.keypoints import CloudError, RegistrationConfig, register_model, register_segmented

    segments: int | None = None
    try:
        up_m = None if up is None else _xyz(up, "--up")
        if viewpoint is None:
            cfg = RegistrationConfig(voxel_m=voxel_m, radius_m=radius_m, min_fitness=min_fitness, up_m=up_m)
            result = register_model(load_cloud(model), load_cloud(scene), cfg)
        else:
            x, y, z = _xyz(viewpoint, "--viewpoint")
            cfg = RegistrationConfig.for_view(
                (x, y, z), voxel_m=voxel_m, radius_m=radius_m, min_fitness=min_fitness, up_m=up_m
            )
            result, segments = register_segmented(load_cloud(model), load_cloud(scene), cfg)
    except (CloudFileError, CloudError, ValueError) as exc:
        raise _fail(str(exc)) from exc
    payload = {
        "found": result.found,
        "pose": result.scene_from_model.round(6).tolist(),
        "fitness": round(result.fitness, 4),
        "inlier_ratio": round(result.inlier_ratio, 4),
        "inlier_rmse_m": round(result.inlier_rmse_m, 6),
        "ms": round(result.timing_ms.get("total", 0.0), 1),
        "timing_ms": {k: round(v, 1) for k, v in result.timing_ms.items()},
        "keypoints": {"model": result.n_model_keypoints, "scene": result.n_scene_keypoints},
    }
    if segments is not None:
        payload["segments"] = segments
    if as_json:
        typer.echo(json.dumps(payload))
        return
    typer.echo(
        f"found: {result.found}  fitness: {result.fitness:.3f}  inlier ratio: {result.inlier_ratio:.3f}  "
        f"inlier RMSE: {result.inlier_rmse_m * 1e3:.2f} mm"
    )
    typer.echo("scene_from_model:")
    for row in result.scene_from_model:
        typer.echo("  " + "  ".join(f"{v:9.5f}" for v in row))
    typer.echo(f"time: {payload['ms']:.0f} ms")


def model_acquire(
    views: Annotated[list[Path], typer.Argument(help="Partial views of one object, in capture order.")],
    out: Annotated[Path, typer.Option(help="Output model cloud (PLY).")],
    voxel_m: Annotated[
        float | None, typer.Option(help="Merge voxel in metres (default: 2x the first view's spacing).")
    ] = None,
    min_fitness: Annotated[float, typer.Option(help="Skip views that register worse than this.")] = 0.5,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Register consecutive partial VIEWS of one object and merge them into OUT (a PLY cloud).

    Views are chained into the first view's frame (each registered to the previous one by SBP,
    or by ICP from the previous step's motion when that fits better, as on a turntable).
    """
    import numpy as np
    import open3d as o3d

    from perception.keypoints import CloudError
    from perception.keypoints.acquisition import AcquisitionConfig, acquire_model

    if out.suffix.lower() != ".ply":
        raise _fail(f"--out must be a .ply file, got {out.name}")
    try:
        clouds = [load_cloud(v) for v in views]
        model = acquire_model(clouds, AcquisitionConfig(voxel_m=voxel_m, min_fitness=min_fitness))
    except (CloudFileError, CloudError, ValueError) as exc:
        raise _fail(str(exc)) from exc
    out.parent.mkdir(parents=True, exist_ok=True)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(model.points_m))
    if not o3d.io.write_point_cloud(out, cloud):
        raise _fail(f"cannot write {out}")
    payload = {
        "out": str(out),
        "points": len(model.points_m),
        "views_used": int(model.used.sum()),
        "views": len(views),
        "fitness": np.round(model.fitness, 4).tolist(),
        "first_from_view": np.round(model.first_from_view, 6).tolist(),
    }
    if as_json:
        typer.echo(json.dumps(payload))
    else:
        typer.echo(
            f"wrote {out}: {payload['points']} points from {payload['views_used']}/{len(views)} views "
            f"(fitness {', '.join(f'{f:.2f}' for f in model.fitness)})"
        )
