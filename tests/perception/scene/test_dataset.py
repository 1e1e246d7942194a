"""Dataset layouts (sim, folder per class, ImageCLEF lists) and bad input naming the file."""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.scene.dataset import SceneDataError, load_dataset, load_frame, resize_frame, write_rgbd
from perception.scene.simdata import AREAS, lighting_for


def test_sim_dataset_layout(tiny_sim: Path) -> None:
    ds = load_dataset(tiny_sim)
    assert len(ds) == 24 and ds.has_depth
    assert set(ds.classes) <= set(AREAS) and len(ds.classes) >= 2
    assert {s.sequence for s in ds.samples} == {"seq00", "seq01", "seq02"}
    assert [s.index for s in ds.samples if s.sequence == "seq01"] == list(range(8))
    frame = load_frame(ds.samples[0], intrinsics=ds.intrinsics)
    assert frame.rgb.shape == (72, 96, 3) and frame.depth_m is not None
    assert frame.intrinsics == ds.intrinsics
    valid = frame.depth_m[frame.depth_m > 0]
    assert valid.size > 0.5 * frame.depth_m.size and valid.min() >= 0.5 and valid.max() <= 4.5
    meta = json.loads((tiny_sim / "dataset.json").read_text())
    assert meta["frames"] == 24 and sum(meta["counts"].values()) == 24
    rows = list(csv.DictReader((tiny_sim / "labels.csv").open()))
    # every label is the area the robot stood in: re-derive it from the recorded pose
    from robot_io.sim.home import floor_plan

    plan = floor_plan()
    assert all(plan.area_at(float(r["x_m"]), float(r["y_m"])) == r["label"] for r in rows)
    # lighting differs between sequences
    intensities = {r["sequence"]: r["light_intensity"] for r in rows}
    assert len(set(intensities.values())) == 3


def test_lighting_is_seeded_and_sequence_zero_is_default() -> None:
    assert lighting_for(0, 5)["light_intensity"] == 1.0
    assert lighting_for(3, 5) == lighting_for(3, 5)
    assert lighting_for(3, 5) != lighting_for(4, 5)


def write_image(path: Path, value: int, size: tuple[int, int] = (40, 30)) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.full((size[1], size[0], 3), value, np.uint8))


def test_class_folders_with_optional_depth(tmp_path: Path) -> None:
    for cls in ("kitchen", "office"):
        for i in range(3):
            write_image(tmp_path / cls / f"{i:03d}.png", 40 * i)
    write_rgbd(tmp_path / "office" / "x.png", tmp_path / "office" / "x_depth.png",
               np.zeros((30, 40, 3), np.uint8), np.full((30, 40), 1.234, np.float32))  # fmt: skip
    ds = load_dataset(tmp_path)
    assert ds.classes == ("kitchen", "office") and len(ds) == 7
    assert not ds.has_depth  # only one image has depth
    x = next(s for s in ds.samples if s.rgb_path.name == "x.png")
    f = load_frame(x)
    assert f.depth_m is not None and f.depth_m[0, 0] == pytest.approx(1.234)
    assert f.intrinsics.width == 40  # default FOV model at the image's size


def test_empty_class_folder_is_named(tmp_path: Path) -> None:
    write_image(tmp_path / "kitchen" / "a.png", 10)
    (tmp_path / "bathroom").mkdir()
    with pytest.raises(SceneDataError, match=r"bathroom.*empty class folder"):
        load_dataset(tmp_path)
    with pytest.raises(SceneDataError, match=r"no class folders"):
        load_dataset(tmp_path / "kitchen")


def test_imageclef_list(tmp_path: Path) -> None:
    for i in range(4):
        write_image(tmp_path / "seq" / f"{i}.jpg", 50 * i)
    lst = tmp_path / "training.txt"
    lst.write_text(
        "seq/0.jpg,Kitchen\nseq/1.jpg,Kitchen\n# comment\nseq/2.jpg,Corridor\nseq/3.jpg,Corridor\n"
    )
    ds = load_dataset(lst)
    assert ds.classes == ("Corridor", "Kitchen")
    assert [s.index for s in ds.samples] == [0, 1, 2, 3] and ds.samples[0].sequence == "training"
    bad = tmp_path / "bad.txt"
    bad.write_text("seq/0.jpg\n")
    with pytest.raises(SceneDataError, match=r"bad.txt: line 1"):
        load_dataset(bad)


def test_unreadable_image_and_wrong_depth_size(tmp_path: Path) -> None:
    (tmp_path / "room").mkdir()
    (tmp_path / "room" / "broken.png").write_bytes(b"not a png")
    ds = load_dataset(tmp_path)
    with pytest.raises(SceneDataError, match=r"broken.png: not a readable image"):
        load_frame(ds.samples[0])
    write_rgbd(tmp_path / "room" / "broken.png", tmp_path / "room" / "broken_depth.png",
               np.zeros((30, 40, 3), np.uint8), np.ones((20, 40), np.float32))  # fmt: skip
    ds = load_dataset(tmp_path)
    with pytest.raises(
        SceneDataError, match=r"broken_depth.png: depth is 40x20 but its colour image is 40x30"
    ):
        load_frame(ds.samples[0])
    cv2.imwrite(str(tmp_path / "room" / "broken_depth.png"), np.zeros((30, 40, 3), np.uint8))
    with pytest.raises(SceneDataError, match=r"broken_depth.png: depth must be a single-channel 16-bit"):
        load_frame(load_dataset(tmp_path).samples[0])
    with pytest.raises(SceneDataError, match=r"no such dataset"):
        load_dataset(tmp_path / "missing")


def test_resize_frame_keeps_the_camera_model(tiny_sim: Path) -> None:
    ds = load_dataset(tiny_sim)
    f = load_frame(ds.samples[0], intrinsics=ds.intrinsics)
    g = resize_frame(f, (192, 144))
    assert g.rgb.shape == (144, 192, 3) and g.depth_m is not None and g.depth_m.shape == (144, 192)
    assert g.intrinsics.fx == pytest.approx(2 * f.intrinsics.fx)
    assert g.intrinsics.cx == pytest.approx((f.intrinsics.cx + 0.5) * 2 - 0.5)
    assert set(np.unique(g.depth_m)) <= set(np.unique(f.depth_m))  # nearest: no mixed depths
