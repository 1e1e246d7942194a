"""Developer tool: copy and decimate the YCB meshes the simulated home uses.

Run once from the repository root (it needs ``../shared/data/meshes/ycb``)::

    python -m robot_io.sim._prepare_assets

It writes ``robot_io/sim/assets/ycb/<Name>/model.obj`` (decimated visual mesh, metres,
z up, the models' own frame) and copies the collection's LICENSE and README next to them:
the code is LGPL-2.1, the YCB models are CC BY 4.0 (see the README for attribution).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[3] / "shared/data/meshes/ycb/pybullet_object_models"
TARGET = Path(__file__).resolve().parent / "assets" / "ycb"
NAMES = ("YcbBanana", "YcbCrackerBox", "YcbMustardBottle", "YcbTomatoSoupCan", "YcbMasterChefCan")
TRIANGLES = 1500


def main() -> int:
    import numpy as np
    import open3d as o3d
    import trimesh

    src_root = Path(sys.argv[1]) if len(sys.argv) > 1 else SOURCE
    TARGET.mkdir(parents=True, exist_ok=True)
    for fname in ("LICENSE", "README.md"):
        shutil.copy(src_root.parent / fname, TARGET / fname)
    for name in NAMES:
        mesh = trimesh.load(src_root / "ycb_objects" / name / "textured_simple_reoriented.obj", force="mesh")
        assert isinstance(mesh, trimesh.Trimesh)
        o3d_mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.asarray(mesh.vertices)),
            o3d.utility.Vector3iVector(np.asarray(mesh.faces)),
        )
        o3d_mesh.remove_duplicated_vertices()
        small = o3d_mesh.simplify_quadric_decimation(target_number_of_triangles=TRIANGLES)
        out = trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=True)
        (TARGET / name).mkdir(exist_ok=True)
        out.export(TARGET / name / "model.obj", include_normals=False, include_texture=False)
        print(f"{name}: {len(out.faces)} triangles")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
