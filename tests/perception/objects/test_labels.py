"""Label sets shipped with the project and the lexical -> semantic class table (Table 4.1)."""

import json
from pathlib import Path

import pytest

from perception.objects.labels import (
    SEMANTIC_TABLE,
    SemanticTable,
    SemanticTableError,
    coco_names,
    imagenet_labels,
)


def test_label_sets() -> None:
    synsets, names = imagenet_labels()
    assert len(synsets) == len(set(synsets)) == 1000
    assert list(synsets) == sorted(synsets)  # ImageNet-1k class order is sorted WordNet ids
    assert names[504] == "coffee mug" and names[954] == "banana"
    coco = coco_names()
    assert len(coco) == 80 and coco[0] == "person" and coco[41] == "cup"


def test_every_mapped_label_exists_in_its_model() -> None:
    table = SemanticTable.load()
    raw = json.loads(SEMANTIC_TABLE.read_text())["classes"]
    synsets, coco = set(imagenet_labels()[0]), set(coco_names())
    for cls, spec in raw.items():
        assert spec["imagenet"] or spec["coco"], cls
        assert all(s in synsets for s in spec["imagenet"]), cls
        assert all(n in coco for n in spec["coco"]), cls
    assert table.imagenet["n03063599"] == "mug" and table.coco["cup"] == "mug"
    indices = table.imagenet_indices()
    assert 504 in indices["mug"]


def test_sim_classes_are_covered() -> None:
    from robot_io.sim.home import OBJECTS

    table = SemanticTable.load()
    assert {o.semantic_class for o in OBJECTS} <= set(table.classes)


def test_bad_tables(tmp_path: Path) -> None:
    p = tmp_path / "t.json"
    p.write_text(json.dumps({"classes": {"mug": {"imagenet": ["n99999999"], "coco": []}}}))
    with pytest.raises(SemanticTableError, match="n99999999"):
        SemanticTable.load(p)
    p.write_text(json.dumps({"classes": {"a": {"coco": ["cup"]}, "b": {"coco": ["cup"]}}}))
    with pytest.raises(SemanticTableError, match="maps to"):
        SemanticTable.load(p)
    p.write_text("{not json")
    with pytest.raises(SemanticTableError, match="cannot read"):
        SemanticTable.load(p)


def test_the_kinds_of_a_class_are_the_labels_that_end_in_its_name() -> None:
    """The names a map object may be called by besides its class: "coffee mug" is a mug and a
    "wine bottle" a bottle, but the "cup" that votes for the mug, the "sunscreen" that votes for
    the mustard bottle by its look and a "milk can" are no kinds of them."""
    table = SemanticTable.load()
    assert table.kinds("mug") == ("coffee mug",)
    assert set(table.kinds("bottle")) == {"water bottle", "pop bottle", "beer bottle", "wine bottle"}
    assert table.kinds("mustard bottle") == () and table.kinds("soup can") == ()
    assert table.kinds("sofa") == ()  # no such class
