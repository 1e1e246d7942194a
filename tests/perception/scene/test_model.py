"""Training, prediction, DLC/CLC, the npz model file and its version check."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from perception.scene.dataset import load_dataset, load_frame
from perception.scene.descriptors import DescriptorError, DescriptorSpec, ExtractParams, FrameView
from perception.scene.model import FORMAT_VERSION, ModelFileError, SceneModel, evaluate_model, train_model


def specs(*names: str) -> list[DescriptorSpec]:
    return [DescriptorSpec.parse(n) for n in names]


def test_descriptor_names_round_trip_and_errors() -> None:
    for name in (
        "rgb-dsift-D100-L2-xy",
        "depth-orb-D10-L0-x",
        "cloud-fpfh-iss-D50-L1-xyz",
        "cloud-esf",
        "rgb-cnn",
        "rgb-cnn160",
    ):
        assert DescriptorSpec.parse(name).name == name
    for name, px in (("rgb-cnn", 224), ("rgb-cnn160", 160), ("rgb-cnn96", 96), ("rgb-dsift-D10-L0-xy", 0)):
        spec = DescriptorSpec.parse(name)
        assert spec.cnn_input_px == px and spec.is_global == (px > 0)
        assert spec.size == (1280 if px else 10) and spec.needs_depth is False
    assert DescriptorSpec.parse("rgb-sift-D50-L2-xy").size == 50 * (1 + 4 + 16)
    assert DescriptorSpec.parse("cloud-spin-dense-D10-L1-xyz").size == 10 * 9
    for bad, msg in (("rgb-hog-D10-L0-xy", "unknown rgb feature"), ("rgb-sift-D10-L0-xyz", "scheme"),
                     ("rgb-sift-D1-L0-xy", "dictionary size"), ("nonsense", "not a descriptor"),
                     ("rgb-cnn100", "multiple of 32"), ("rgb-cnn512", "multiple of 32"),
                     ("depth-cnn", "unknown depth feature")):  # fmt: skip
        with pytest.raises(DescriptorError, match=msg):
            DescriptorSpec.parse(bad)


@pytest.fixture(scope="module")
def trained(tiny_sim: Path) -> tuple[SceneModel, SceneModel]:
    ds = load_dataset(tiny_sim)
    dlc = train_model(
        ds, specs("rgb-dsift-D10-L1-xy", "cloud-fpfh-dense-D10-L1-xyz", "cloud-vfh"), combination="dlc"
    )
    clc = train_model(ds, specs("rgb-dsift-D10-L1-xy", "depth-orb-D10-L0-xy"), combination="clc")
    return dlc, clc


def test_training_fits_the_training_set(tiny_sim: Path, trained: tuple[SceneModel, SceneModel]) -> None:
    ds = load_dataset(tiny_sim)
    truth = np.array([ds.classes.index(s.label) for s in ds.samples])
    frames = [load_frame(s, intrinsics=ds.intrinsics) for s in ds.samples]
    for model in trained:
        report = evaluate_model(model, ds)
        conf = np.array(report["confusion"])
        assert report["n"] == 24 and conf.sum() == 24 and conf.shape == (len(ds.classes),) * 2
        assert report["accuracy"] == pytest.approx(np.trace(conf) / 24)
        # the SVMs separate the training frames; calibration (fitted out of fold on only three
        # 8-frame sequences here) may flatten that, so check the raw decision values
        vecs = [np.stack(v) for v in zip(*(model.vectors(f) for f in frames), strict=True)]
        x = np.hstack(vecs) if model.combination == "dlc" else vecs[0]
        raw = np.argmax(model.classifiers[0].scores(x), axis=1)
        assert np.mean(raw == truth) >= 0.9
        p = model.proba_from_vectors(vecs)
        assert p.shape == (24, len(ds.classes)) and np.allclose(p.sum(axis=1), 1.0)
    assert trained[0].name.startswith("dlc(") and trained[1].name.startswith("clc(")
    assert len(trained[1].classifiers) == 2 and len(trained[0].classifiers) == 1


def test_save_load_gives_the_same_predictions(
    tmp_path: Path, tiny_sim: Path, trained: tuple[SceneModel, SceneModel]
) -> None:
    ds = load_dataset(tiny_sim)
    frames = [load_frame(s, intrinsics=ds.intrinsics) for s in ds.samples[:5]]
    for model in trained:
        path = model.save(tmp_path / "m.npz")
        with zipfile.ZipFile(path) as z:  # plain arrays only: loadable without pickle
            assert all(n.endswith(".npy") for n in z.namelist())
        loaded = SceneModel.load(path)
        assert loaded.name == model.name and loaded.classes == model.classes
        for f in frames:
            a, b = model.predict(f), loaded.predict(f)
            assert a.label == b.label
            assert a.probabilities == pytest.approx(b.probabilities, abs=1e-5)
            assert sum(a.probabilities.values()) == pytest.approx(1.0)


def rewrite_header(src: Path, dst: Path, **changes: object) -> None:
    with np.load(src) as z:
        data = {k: z[k] for k in z.files}
    header = json.loads(data["header"].tobytes().decode())
    header.update(changes)
    data["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    np.savez(dst, **data)


def test_model_file_errors_name_the_file(tmp_path: Path, trained: tuple[SceneModel, SceneModel]) -> None:
    good = trained[1].save(tmp_path / "good.npz")
    old = tmp_path / "old.npz"
    rewrite_header(good, old, version=FORMAT_VERSION + 1)
    with pytest.raises(ModelFileError, match=rf"old.npz: scene model format version {FORMAT_VERSION + 1}"):
        SceneModel.load(old)
    other = tmp_path / "other.npz"
    rewrite_header(good, other, format="something-else")
    with pytest.raises(ModelFileError, match=r"other.npz: not a scene model"):
        SceneModel.load(other)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00" * 50)
    with pytest.raises(ModelFileError, match=r"junk.npz: not a scene model"):
        SceneModel.load(junk)
    with pytest.raises(ModelFileError, match=r"missing.npz: model file not found"):
        SceneModel.load(tmp_path / "missing.npz")


def test_colour_only_dataset(tmp_path: Path, tiny_sim: Path) -> None:
    import shutil

    ds = load_dataset(tiny_sim)
    for s in ds.samples:  # a folder per class, colour only
        (tmp_path / s.label).mkdir(exist_ok=True)
        shutil.copy(s.rgb_path, tmp_path / s.label / f"{s.sequence}_{s.index:03d}.png")
    colour = load_dataset(tmp_path)
    assert not colour.has_depth
    model = train_model(colour, specs("rgb-dsift-D10-L1-x", "rgb-orb-D10-L0-xy"), combination="dlc")
    assert not model.needs_depth
    report = evaluate_model(model, colour)
    assert report["n"] == 24 and set(report["per_class"]) == set(colour.classes)


def test_depth_options_reach_the_features_and_the_model_file(
    tmp_path: Path, tiny_sim: Path, trained: tuple[SceneModel, SceneModel]
) -> None:
    ds = load_dataset(tiny_sim)
    frame = load_frame(ds.samples[2], intrinsics=ds.intrinsics)
    spec = DescriptorSpec.parse("depth-dsift-D10-L0-xy")
    new = FrameView(frame, ExtractParams())
    assert (new.params.depth_encoding, new.params.depth_size_px) == ("log", 32.0)
    old = FrameView(frame, ExtractParams(depth_encoding="linear", depth_size_px=16.0))
    assert not np.array_equal(new.depth_image, old.depth_image)
    # 32 px patches (four 8 px cells) need a wider border than 16 px ones: fewer of them
    assert len(new.local(spec).descriptors) < len(old.local(spec).descriptors)
    with pytest.raises(DescriptorError, match="depth encoding"):
        ExtractParams(depth_encoding="sqrt")  # type: ignore[arg-type]
    # saved and loaded with the model
    model = trained[1]
    assert model.params == ExtractParams()
    path = model.save(tmp_path / "new.npz")
    assert SceneModel.load(path).params == model.params
    # a file written before the options existed reads as what it was made with
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    header = json.loads(data["header"].tobytes().decode())
    del header["params"]["depth_size_px"], header["params"]["depth_encoding"], header["params"]["sift_scale"]
    data["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    np.savez(tmp_path / "legacy.npz", **data)
    legacy = SceneModel.load(tmp_path / "legacy.npz")
    assert (legacy.params.depth_encoding, legacy.params.depth_size_px) == ("linear", model.params.size_px)
    assert legacy.params.sift_scale == 1.0 and model.params.sift_scale == pytest.approx(1 / 6)


def test_the_shipped_liblinear_model_still_loads_and_scores() -> None:
    """sim_home.npz was fitted by liblinear before the exact solver: same file format, same use."""
    from perception.scene.shipped import default_model_path

    model = SceneModel.load(default_model_path())
    (clf,) = model.classifiers
    assert clf.kind == "svm" and clf.arrays["coef"].shape == (len(model.classes), 2280)
    p = clf.predict_proba(np.zeros((2, 2280)))
    assert p.shape == (2, 3) and np.allclose(p.sum(axis=1), 1.0)
