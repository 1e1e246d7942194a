"""Grounding frame elements on semantic maps (HuRIC's own and hand-made)."""

from __future__ import annotations

from pathlib import Path

from dialogue.frames import CommandFrame
from dialogue.grounding import (
    Entity,
    StaticWorld,
    WorldModel,
    category_of,
    entities_from_huric,
    ground_element,
    ground_frame,
    phrase_head,
    something_to,
)
from dialogue.huric import read_corpus, read_hrc

HOME = [
    Entity("mug_1", "Cup", ("mug", "coffee mug", "cup"), (1.0, 2.0, 0.8)),
    Entity("table_1", "Table", ("table", "dining table"), (1.5, 2.0, 0.0)),
    Entity("table_2", "Table", ("table", "coffee table"), (4.0, 1.0, 0.0)),
    Entity("kitchen", "Kitchen", ("kitchen",), (0.5, 0.5, 0.0)),
    Entity("couch_1", "Sofa", ("sofa",), (4.0, 2.0, 0.0)),
]


def test_grounds_real_huric_map(huric_en: Path) -> None:
    ex = read_hrc(huric_en / "Release1" / "3554.hrc")
    entities = entities_from_huric(ex)
    frame = CommandFrame("Bringing", {"Theme": "the cover", "Goal": "on the bed in the bedroom"})
    theme, goal = ground_frame(frame, entities, heads={"Goal": "bed"})
    assert theme.status == "grounded" and theme.entity is not None and theme.entity.type == "Cover"
    assert goal.entity is not None and goal.entity.type == "Bed" and goal.confidence >= 0.9
    assert theme.entity.position_m == (6.0, 14.0, 0.0)


def test_agrees_with_huric_gold_groundings(huric_en: Path) -> None:
    """On the corpus's gold heads, most lexical groundings are reproduced.

    Pronouns ("it", "them") HuRIC links to the antecedent; we report them unresolved instead.
    """
    ok = total = 0
    for ex in read_corpus(huric_en / "Rockin1"):
        cmd, gold = ex.command, {g.token_id: g.atom for g in ex.groundings}
        entities = entities_from_huric(ex)
        for f in cmd.frames:
            for e in f.elements:
                text = cmd.text_of(e.token_ids)
                if text in ("it", "them", "one", "that", "this"):
                    assert ground_element(e.type, text, entities).status in ("unresolved", "not_a_reference")
                elif e.semantic_head in gold and e.semantic_head in e.token_ids:
                    assert e.semantic_head is not None
                    g = ground_element(
                        e.type, cmd.text_of(e.token_ids), entities, head=cmd.token(e.semantic_head).surface
                    )
                    total += 1
                    ok += g.entity is not None and g.entity.id == gold[e.semantic_head]
    assert total > 100 and ok / total >= 0.85


def test_the_head_of_a_phrase_without_its_parse(huric_en: Path) -> None:
    """What the executor grounds with (its frames carry no parse): the head is the last content
    word before the modifiers, not the last word of the phrase; it agrees with HuRIC's annotated
    semantic heads on almost all of its multi-word elements (the last content word: 83 %)."""
    assert phrase_head("the bottle of water on the table") == "bottle"
    assert phrase_head("the book that is on the shelf") == "book"
    assert phrase_head("to the left side of the table") == "table"  # a relational noun's "of"
    assert phrase_head("to the head of the table") == "table"
    assert phrase_head("straight to the living room") == "room"  # a lead-in is not the head
    assert phrase_head("the beer cans in the kitchen") == "can"
    assert phrase_head("over there") is None
    agree = total = 0
    for ex in read_corpus(huric_en):
        for frame in ex.command.frames:
            for element in frame.elements:
                head = element.semantic_head
                if head is None or head not in element.token_ids or len(element.token_ids) < 2:
                    continue
                total += 1
                gold = ex.command.token(head).surface.lower()
                agree += phrase_head(ex.command.text_of(element.token_ids)) in (gold, gold.rstrip("s"))
    assert total > 700 and agree / total >= 0.94, agree / total
    # grounded on that head: the mug is the thing, the table where it is
    assert ground_element("Theme", "the mug on the table", HOME).entity == HOME[0]


def test_synonyms_modifiers_and_ambiguity() -> None:
    assert ground_element("Theme", "the cup", HOME).entity == HOME[0]
    couch = ground_element("Goal", "on the couch", HOME, head="couch")
    assert couch.status == "grounded" and couch.entity == HOME[4] and couch.confidence < 1.0
    coffee = ground_element("Goal", "on the coffee table", HOME, head="table")
    assert coffee.status == "grounded" and coffee.entity is not None and coffee.entity.id == "table_2"
    anyt = ground_element("Goal", "to the table", HOME, head="table")
    assert anyt.status == "ambiguous" and anyt.entity is None
    assert {e.id for e, _ in anyt.candidates} == {"table_1", "table_2"}


def test_after_relation() -> None:
    from dialogue.grounding import after_relation

    assert after_relation("the head of the table") == "the table"
    assert after_relation("to the left side of the couch") == "the couch"
    assert after_relation("the bottle of wine") == "the bottle of wine"  # "bottle" relates nothing
    assert after_relation("the side table") == "the side table"
    assert (
        after_relation("the box on the left of the desk") == "the box on the left of the desk"
    )  # not leading


def test_a_name_outranks_a_type() -> None:
    """A home whose dining table is called "the table": that one, not the coffee table, which
    is a table only by its type; two things named alike stay ambiguous."""
    home = [
        Entity("furniture:dining table", "table", ("dining table", "table")),
        Entity("furniture:coffee table", "table", ("coffee table",)),
    ]
    table = ground_element("Goal", "to the table", home)
    assert table.status == "grounded" and table.entity == home[0]
    assert ground_element("Goal", "to the coffee table", home).entity == home[1]
    assert ground_element("Goal", "to the table", home[1:]).entity == home[1]  # a type still names
    chairs = [Entity(f"furniture:chair {k}", "chair", (f"chair {k}",)) for k in (1, 2, 3)]
    assert ground_element("Goal", "to the second chair", chairs).entity == chairs[1]  # ordinals
    assert ground_element("Goal", "to the chair", chairs).status == "ambiguous"
    assert ground_element("Theme", "this plate", home).unknown_words == ("plate",)  # not "thi" as well


def test_unknown_words_are_reported_not_guessed() -> None:
    g = ground_element("Theme", "the flux capacitor", HOME, head="capacitor")
    assert g.status == "unresolved" and g.entity is None
    assert set(g.unknown_words) == {"flux", "capacitor"}
    assert ground_element("Theme", "it", HOME).status == "unresolved"  # anaphora
    assert ground_element("Beneficiary", "me", HOME).status == "not_a_reference"
    assert ground_element("Manner", "slowly", HOME).status == "not_a_reference"
    assert ground_element("Operational_state", "on", HOME).status == "not_a_reference"


def test_static_world_is_a_world_model() -> None:
    world = StaticWorld(HOME, people={3: "doctor"})
    assert isinstance(world, WorldModel)
    assert world.where_is("the mug") == HOME[0]
    assert world.where_is("table") is None  # two tables: not guessed
    assert world.who_is(3) == "doctor" and world.who_is(4) is None
    assert ground_element("Theme", "the mug", world.entities()).to_dict()["entity"] == "mug_1"


def test_ground_a_parse(parser) -> None:  # type: ignore[no-untyped-def]
    from dialogue import ground_result

    result = parser.parse("bring the coffee mug to the dining table")
    (frame_groundings,) = ground_result(result, HOME)
    by_type = {g.element: g for g in frame_groundings}
    assert by_type["Theme"].entity == HOME[0]
    assert by_type["Goal"].entity is not None and by_type["Goal"].entity.id == "table_1"


PANTRY = [
    Entity("object:water", "bottle", ("water bottle",)),
    Entity("object:mustard", "mustard bottle", ("mustard bottle",)),
    Entity("object:banana", "banana", ("banana",)),
    Entity("object:soup", "soup can", ("tomato soup can",)),
    Entity("object:coffee", "coffee can", ("coffee can",)),
    Entity("furniture:sink", "sink", ("sink",)),
    Entity("object:book", "book", ("book",)),
]


def test_a_kind_of_thing_grounds_on_the_things_of_that_kind() -> None:
    """ "something to drink" is the one drink (not the mustard bottle, not the coffee tin);
    "something to eat" ties the banana and the soup; "a drink" is not the sink its sound is
    close to; a thing named is grounded by its name as before."""
    drink = ground_element("Theme", "something to drink", PANTRY)
    assert (drink.status, drink.entity and drink.entity.id, drink.category) == (
        "grounded",
        "object:water",
        "drink",
    )
    assert drink.unknown_words == () and drink.to_dict()["category"] == "drink"
    food = ground_element("Theme", "something to eat", PANTRY)
    assert food.status == "ambiguous" and [e.id for e, _ in food.candidates] == [
        "object:banana",
        "object:soup",
    ]
    assert ground_element("Theme", "a drink", PANTRY).entity.id == "object:water"  # type: ignore[union-attr]
    assert ground_element("Theme", "the fruit", PANTRY).entity.id == "object:banana"  # type: ignore[union-attr]
    assert ground_element("Theme", "anything to read", PANTRY).entity.id == "object:book"  # type: ignore[union-attr]
    named = ground_element("Theme", "the water bottle", PANTRY)
    assert named.entity is not None and named.entity.id == "object:water" and named.category is None
    none_such = ground_element("Theme", "a snack", PANTRY[:2])  # no snack in this map
    assert (none_such.status, none_such.unknown_words, none_such.category) == ("unresolved", (), "snack")
    assert ground_element("Goal", "to drink", PANTRY).category is None  # places are not kinds of things
    coco = [
        Entity("obj_3", "bottle"),
        Entity("obj_4", "cake"),
        Entity("obj_5", "cup"),
    ]  # a detector's classes
    assert ground_element("Theme", "a drink", coco).entity == coco[0]
    assert ground_element("Theme", "something to eat", coco).entity == coco[1]


def test_the_phrase_that_asks_for_a_kind() -> None:
    assert something_to("could you bring me something to drink please") == "something to drink"
    assert something_to("is there anything I can eat") == "anything i can eat"
    assert something_to("bring me something") is None
    assert category_of("some food") == "food" and category_of("two cold drinks") == "drink"
    assert category_of("the fruit bowl") is None and category_of("the mug") is None


def test_a_container_the_map_lacks_is_grounded_by_what_it_holds() -> None:
    """ "a glass of water" with no glass: the water bottle, weaker, with "glass" unknown (the
    console asks "Do you mean the water bottle?"); with nothing of it either, unresolved."""
    water = ground_element("Theme", "a glass of water", PANTRY)
    assert (
        water.entity is not None and water.entity.id == "object:water" and water.unknown_words == ("glass",)
    )
    assert water.confidence < ground_element("Theme", "the water", PANTRY).confidence
    assert ground_element("Theme", "a glass of milk", PANTRY).status == "unresolved"
