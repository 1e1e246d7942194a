"""The household objects' procedural textures (screen, keyboard, cover, labels) in the renders."""

import math

import numpy as np

from robot_io.messages import Pose2D
from robot_io.sim import SimBackend
from robot_io.sim.meshes import FACE_FILES, book, laptop, mug, texture_id, textures, water_bottle
from robot_io.sim.textures import OBJECT_TEXTURES


def test_object_textures_follow_the_faces_and_are_rgb_in_unit_range() -> None:
    tex = textures()
    assert len(tex) == len(FACE_FILES) + len(OBJECT_TEXTURES)
    for name in OBJECT_TEXTURES:
        t = tex[texture_id(name)]
        assert t.ndim == 3 and t.shape[2] == 3 and t.dtype == np.float32
        assert t.min() >= 0.0 and t.max() <= 1.0 and t.std() > 0.02  # a picture, not a flat colour


def test_each_object_mesh_carries_its_textures_on_the_right_faces() -> None:
    screen = texture_id("laptop_screen")
    lap = laptop()
    assert lap.texture_ids is not None and lap.texture_uvs is not None
    front = lap.texture_ids == screen
    # the screen faces +x (towards its user) and its uvs span the image
    assert front.sum() == 2 and np.all(lap.face_normals()[front][:, 0] > 0.9)
    assert np.allclose(sorted({float(u) for u in lap.texture_uvs[front][:, :, 0].ravel()}), [0.0, 1.0])
    for mesh, name in ((book(), "book_cover"), (mug(), "mug_print"), (water_bottle(), "bottle_label")):
        assert mesh.texture_ids is not None and (mesh.texture_ids == texture_id(name)).any()


def test_the_laptop_shows_its_screen_to_the_coffee_table_place() -> None:
    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=2.75, y_m=1.5, yaw_rad=math.pi))
    frame = sim.render_rgbd()
    assert frame.ground_truth is not None
    laptop_id = next(o.id for o in sim.objects() if o.name == "laptop")
    px = frame.rgb[frame.ground_truth.instance_ids == laptop_id].astype(np.float32)
    assert len(px) > 2000
    # the desktop's blue wallpaper and white windows, not one dark flat colour
    assert (px[:, 2] > px[:, 0] + 40).mean() > 0.1 and (px.min(axis=1) > 180).mean() > 0.05
