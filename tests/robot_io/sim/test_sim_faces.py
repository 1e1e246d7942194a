"""Face textures on the simulated people: UV-mapped texels in the ray caster, recognisable."""

import math

import numpy as np
import pytest

from robot_io.messages import CameraIntrinsics, Pose2D
from robot_io.sim import SimBackend
from robot_io.sim.meshes import FACE_FILES, TriMesh, face_textures, person
from robot_io.sim.render import Renderer


def _quad(texture_id: int) -> TriMesh:
    """A 1 m square in the plane x = 2 facing the origin, texture upright as seen from there."""
    v = np.array([[2, 0.5, 1.5], [2, -0.5, 1.5], [2, -0.5, 0.5], [2, 0.5, 0.5]], np.float32)
    tri = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    uv = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], np.float32)
    base = TriMesh.of(v, tri, (0, 255, 0), instance_id=1001)
    return TriMesh(base.vertices, base.triangles, base.colors, base.instance_ids, uv,
                   np.full(2, texture_id, np.int16))  # fmt: skip


def test_textures_are_the_shipped_public_domain_portraits():
    tex = face_textures()
    assert len(tex) == len(FACE_FILES) == 2
    for t in tex:
        assert t.shape == (128, 128, 3) and t.dtype == np.float32 and t.min() >= 0 and t.max() <= 1
    assert not np.allclose(tex[0], tex[1])


def test_ray_caster_samples_the_texture_at_the_hit_uv():
    k = CameraIntrinsics.from_fov(width=64, height=64, hfov_rad=math.radians(28.0))
    # optical frame at the origin looking along +x (z forward, x right = -y, y down = -z)
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)
    world_from_camera[2, 3] = 1.0
    empty = TriMesh.concat([])
    out = Renderer(empty).render(k, world_from_camera, [_quad(0)])
    tex = face_textures()[0]
    hit = out.instance_ids == 1001
    assert hit.mean() > 0.9  # the quad fills the view
    # the picture is the texture, upright and not mirrored: compare to a resized texture
    import cv2

    expected = cv2.resize(tex, (64, 64), interpolation=cv2.INTER_AREA)
    got = out.rgb.astype(np.float32) / 255.0
    lum = lambda im: im.mean(axis=2)[8:56, 8:56].ravel()  # noqa: E731
    corr = np.corrcoef(lum(got), lum(expected))[0, 1]
    flipped = np.corrcoef(lum(got[:, ::-1]), lum(expected))[0, 1]
    assert corr > 0.8 and corr > flipped + 0.2
    untextured = Renderer(empty).render(k, world_from_camera, [_quad(-1)])
    assert np.all(untextured.rgb[hit][:, 1] >= untextured.rgb[hit][:, 0])  # plain green instead


def test_each_walker_wears_a_face_on_the_front_of_the_head_only():
    mesh = person((200, 60, 60), face=1)
    assert mesh.texture_ids is not None and mesh.texture_uvs is not None
    textured = mesh.texture_ids >= 0
    centroids = mesh.vertices[mesh.triangles].mean(axis=1)
    assert textured.any() and np.all(mesh.texture_ids[textured] == 1)
    assert np.all(centroids[textured, 0] > 0) and np.all(centroids[textured, 2] > 1.45)  # front of head
    assert np.all((mesh.texture_uvs >= 0) & (mesh.texture_uvs <= 1))
    plain = person((200, 60, 60))
    assert plain.texture_ids is None
    # transforms and concatenation keep the textures, aligned with their triangles
    both = TriMesh.concat([plain, mesh.transformed(1.0, 2.0, yaw_rad=0.5).with_instance(7)])
    assert both.texture_ids is not None and (both.texture_ids >= 0).sum() == textured.sum()
    assert np.all(both.texture_ids[: len(plain.triangles)] == -1)


def test_the_sim_face_is_detected_and_recognised_across_distances():
    pytest.importorskip("dlib")
    from perception.people.faces import FaceDetector, FaceEmbedder, FaceRecognizer

    # seed 5: walker 1 waits at (2.2, 2.9) facing +y; a second walker wears the other face
    sim = SimBackend(realtime=False, people=1, seed=5, image_size=(640, 480), camera_pitch_deg=-8.0)
    detector, embedder = FaceDetector.for_robot_camera(), FaceEmbedder()
    embeddings = []
    for distance_m in (1.7, 2.3):
        sim.set_pose(Pose2D(x_m=2.2, y_m=2.9 + distance_m, yaw_rad=-math.pi / 2))
        frame = sim.render_rgbd()
        boxes = detector.detect(frame.rgb)
        assert boxes, f"no face found at {distance_m} m"
        box = max(boxes, key=lambda b: b.u1 - b.u0)
        ids = frame.ground_truth.instance_ids[int((box.v0 + box.v1) / 2), int((box.u0 + box.u1) / 2)]
        assert ids == 1001  # the box lies on the walker's head
        embeddings.append(embedder.embed(frame.rgb, box))
    recognizer = FaceRecognizer({"Eileen": embeddings[:1]}, threshold=0.5)
    assert recognizer.identify(embeddings[1]).name == "Eileen"
