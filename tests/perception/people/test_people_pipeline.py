"""The console's entry point: detect, fuse, track and attach identities."""

from dataclasses import dataclass

import numpy as np

from perception.geometry import project_points
from perception.people.colour import ImageBox
from perception.people.depth import DepthPeopleDetector
from perception.people.pipeline import PeoplePipeline, PipelineConfig
from perception.people.types import Identity
from tests.perception.people.conftest import make_scan
from tests.perception.people.synthetic import WORLD_FROM_CAMERA, K, person_boxes, render


@dataclass(frozen=True)
class _Face:
    box: ImageBox
    identity: Identity


class _FakeFaces:
    """Stands in for FacePipeline: 'recognises' the face at the head of the synthetic person."""

    def __init__(self, box: ImageBox, name: str) -> None:
        self.box, self.name, self.calls = box, name, 0

    def recognise(self, rgb: np.ndarray, *, stamp_s: float = 0.0) -> list[_Face]:
        self.calls += 1
        return [_Face(self.box, Identity(name=self.name, confidence=0.9, distance=0.3, stamp_s=stamp_s))]


def _head_box(x: float, y: float, top: float) -> ImageBox:
    corners = np.array([[x - 0.1, y + 0.09, top], [x - 0.1, y - 0.09, top - 0.22]])
    cam = (np.linalg.inv(WORLD_FROM_CAMERA) @ np.c_[corners, np.ones(2)].T).T[:, :3]
    uv, ok = project_points(cam, K)
    assert ok.all()
    return ImageBox(u0=uv[0, 0], v0=uv[0, 1], u1=uv[1, 0], v1=uv[1, 1], score=1.0, label="face")


def test_pipeline_tracks_a_person_and_attaches_the_recognised_face() -> None:
    faces = _FakeFaces(_head_box(2.5, 0.4, 1.75), "doctor")
    pipe = PeoplePipeline(
        frame_detectors=[DepthPeopleDetector()], faces=faces, config=PipelineConfig(face_every_n_frames=2)
    )
    tracks = []
    for k in range(4):
        frame = render(person_boxes(2.5, 0.4), stamp_s=0.1 * k)
        tracks = pipe.step(0.1 * k, frame=frame, scan=make_scan(np.full(50, np.nan)))
    (track,) = tracks
    assert track.confirmed and abs(track.x_m - 2.5) < 0.15 and abs(track.y_m - 0.4) < 0.1
    assert track.identity is not None and track.identity.name == "doctor"
    assert faces.calls == 1  # due on frames 1 and 3; skipped on 1, when nobody was tracked yet
    assert pipe.last_detections[0].sources == ("depth",)


def test_default_pipeline_runs_on_empty_inputs() -> None:
    pipe = PeoplePipeline.default()
    assert pipe.step(0.0, scan=make_scan(np.full(100, np.inf))) == []
    assert pipe.step(0.1, frame=render([])) == []
    assert pipe.step(0.2) == []
