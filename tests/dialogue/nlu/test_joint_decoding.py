"""What the parser takes from the semantic map and from frame-element signatures, and the inner
cross-validation that picks the CRF regularisation."""

from __future__ import annotations

from pathlib import Path

from dialogue.grounding import Entity
from dialogue.nlu import FrameParser
from dialogue.nlu.analysis import analyse
from dialogue.nlu.data import load_annotated
from dialogue.nlu.evaluate import select_config
from dialogue.nlu.features import map_points, predicate_features, spatial_relations
from dialogue.nlu.training import TrainingConfig


def _map(**where: tuple[float, float]) -> list[Entity]:
    return [Entity(id=name, type=name, lexical_references=(name.replace("_", " "),), position_m=(x, y, 0.0))
            for name, (x, y) in where.items()]  # fmt: skip


def test_place_phrases_near_or_far_from_the_object() -> None:
    tokens = analyse("take the cup on the shelf on the sofa")
    entities = _map(cup=(1.0, 1.0), shelf=(1.0, 2.0), sofa=(9.0, 9.0))
    points = map_points(entities)
    assert points["cup"] == [(1.0, 1.0)]
    rel = dict(zip((t.text for t in tokens), spatial_relations(tokens, points), strict=False))
    assert rel["shelf"] == "near" and rel["sofa"] == "far" and rel["cup"] == "" and rel["take"] == ""
    assert spatial_relations(tokens, {}) == [""] * len(tokens)
    # the verb sees the last place phrase of its clause; without a map the feature is absent
    verb = predicate_features(tokens, spatial_relations(tokens, points))[0]
    assert "mapLast=far" in verb and "mapFar" in verb
    assert not [f for f in predicate_features(tokens)[0] if f.startswith("map")]
    compound = analyse("take the mug from the coffee table")
    rels = spatial_relations(compound, map_points(_map(mug=(0.0, 0.0), coffee_table=(0.5, 0.0))))
    assert rels[-1] == "near" and rels[3] == "near"  # "from the coffee table", by its full name


def test_shipped_parser_uses_the_map_and_element_signatures(parser: FrameParser) -> None:
    text = "take the cup on the shelf on the sofa"
    apart = parser.parse(text, _map(cup=(1.0, 1.0), shelf=(1.0, 2.0), sofa=(9.0, 9.0)))
    assert [f.frame for f in apart.frames] == ["Bringing"]
    assert dict(apart.frames[0].items)["Goal"] == "on the sofa"
    together = parser.parse(text, _map(cup=(1.0, 1.0), shelf=(1.0, 2.0), sofa=(1.5, 2.0)))
    assert [f.frame for f in together.frames] == ["Taking"]
    # "take" with a goal is Bringing, without one Taking (HuRIC: 126 of 128 Bringing frames have
    # a Goal or Beneficiary, no Taking frame has)
    assert [f.frame for f in parser.parse("take the red stapler").frames] == ["Taking"]
    assert [f.frame for f in parser.parse("take the red stapler to the office").frames] == ["Bringing"]


def test_inner_cross_validation_picks_from_the_grid(huric_en: Path) -> None:
    commands = load_annotated([huric_en / "Simpleset"])
    grid = (
        TrainingConfig(c1=0.05, c2=0.02, max_iterations=40),
        TrainingConfig(c1=5.0, c2=0.02, max_iterations=40),
    )
    chosen, table = select_config(commands, grid)
    assert chosen == grid[0]  # c1 = 5 zeroes nearly every weight
    assert [(row["c1"], row["c2"]) for row in table] == [(0.05, 0.02), (5.0, 0.02)]
    assert table[0]["acc"] > table[1]["acc"]
