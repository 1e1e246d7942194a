"""`hri keypoints ...`: the SBP keypoint benchmark and model-to-scene registration."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Annotated

import typer

REPO = Path(__file__).resolve().parents[2]
BENCH_SCRIPT = REPO / "benchmarks" / "keypoints.py"

app = typer.Typer(
    help="Shape Binary Patterns (SBP): 3D keypoints, binary descriptors, object registration.",
    no_args_is_help=True,
)


def _bench_module() -> ModuleType:
    if not BENCH_SCRIPT.is_file():
        raise typer.BadParameter(f"benchmark script not found at {BENCH_SCRIPT}")
    spec = importlib.util.spec_from_file_location("hri_bench_keypoints", BENCH_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@app.command()
def bench(
    quick: Annotated[
        bool, typer.Option(help="Small configuration (3 models, 2 scales), < 2 minutes.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option(help="Output folder (default benchmarks/results/keypoints/).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the scenes, poses and noise.")] = 0,
) -> None:
    """Repeatability (SBP, SBP without LRF, ISS), time per point, and SBP vs FPFH precision-recall.

    Scenes are built from the real meshes in ../shared/data/meshes (or $HRI_SHARED_DATA);
    writes report.json, report.md and PNG plots.
    """
    bench_mod = _bench_module()
    try:
        bench_mod.shared_data_dir()
    except FileNotFoundError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from exc
    cfg = bench_mod.BenchConfig.quick() if quick else bench_mod.BenchConfig()
    report = bench_mod.run(dataclasses.replace(cfg, seed=seed), out or bench_mod.DEFAULT_OUT, log=typer.echo)
    typer.echo(json.dumps({"ratios": report["ratios"], "targets": report["targets"]}, indent=1))


def _load_cloud(path: Path) -> object:
    """Points (N, 3) of a PLY / PCD / OBJ / XYZ file; meshes give their vertices. NaNs dropped."""
    import numpy as np
    import open3d as o3d

    from perception.keypoints import finite_points

    if not path.is_file():
        raise typer.BadParameter(f"no such file: {path}")
    if path.suffix.lower() in {".obj", ".stl", ".off", ".glb"}:
        import trimesh

        mesh = trimesh.load(path, force="mesh")
        pts = np.asarray(mesh.vertices, dtype=np.float64)  # type: ignore[attr-defined]
    else:
        pts = np.asarray(o3d.io.read_point_cloud(path).points)
        if len(pts) == 0:
            mesh3 = o3d.io.read_triangle_mesh(path)
            pts = np.asarray(mesh3.vertices)
    return finite_points(pts)


@app.command()
def register(
    model: Annotated[Path, typer.Option(help="Object model: PLY, PCD or OBJ (mesh vertices are used).")],
    scene: Annotated[Path, typer.Option(help="Scene cloud: PCD or PLY (NaN points are dropped).")],
    voxel_m: Annotated[
        float | None, typer.Option(help="Downsampling voxel in metres (default: from the model).")
    ] = None,
    radius_m: Annotated[
        float | None, typer.Option(help="SBP support radius in metres (default: 8 voxels).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Find the pose of MODEL in SCENE: prints scene_from_model (4x4), fitness, inlier RMSE, timing.

    Example: hri keypoints register --model ../shared/data/clouds/pcl/milk.pcd
    --scene ../shared/data/clouds/pcl/milk_cartoon_all_small_clorox.pcd
    """
    from perception.keypoints import CloudError, RegistrationConfig, register_model

    try:
        result = register_model(
            _load_cloud(model), _load_cloud(scene), RegistrationConfig(voxel_m=voxel_m, radius_m=radius_m)
        )
    except CloudError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    payload = {
        "found": result.found,
        "pose": result.scene_from_model.round(6).tolist(),
        "fitness": round(result.fitness, 4),
        "inlier_rmse_m": round(result.inlier_rmse_m, 6),
        "inlier_ratio": round(result.inlier_ratio, 4),
        "keypoints": {"model": result.n_model_keypoints, "scene": result.n_scene_keypoints},
        "ms": {k: round(v, 1) for k, v in result.timing_ms.items()},
    }
    if as_json:
        typer.echo(json.dumps(payload))
        return
    typer.echo(
        f"found: {result.found}  fitness: {result.fitness:.3f}  inlier RMSE: {result.inlier_rmse_m * 1e3:.2f} mm"
    )
    typer.echo("scene_from_model:")
    for row in result.scene_from_model:
        typer.echo("  " + "  ".join(f"{v:9.5f}" for v in row))
    typer.echo(f"time: {result.timing_ms['total']:.0f} ms")
