"""The console's world model: colours of things (console.world_model)."""

import pytest

from console.world_model import COLOUR_TERMS, ConsoleWorldModel, colour_name
from robot_io.sim.backend import SimBackend


@pytest.mark.parametrize(
    ("rgb", "name"),
    [
        ((0, 0, 0), "black"),
        ((45, 45, 50), "black"),
        ((255, 255, 255), "white"),
        ((190, 190, 195), "grey"),
        ((190, 35, 35), "red"),
        ((255, 165, 0), "orange"),
        ((139, 69, 19), "brown"),
        ((250, 220, 60), "yellow"),
        ((0, 160, 0), "green"),
        ((30, 90, 160), "blue"),
        ((128, 0, 128), "purple"),
        ((255, 192, 203), "pink"),
    ],
)
def test_colour_names(rgb, name):
    assert colour_name(rgb) == name
    assert name in COLOUR_TERMS


def test_sim_objects_are_named_by_their_colour_too():
    backend = SimBackend()  # not connected: no thread, the objects as they start
    world = ConsoleWorldModel(backend)
    things = {e.names()[0]: e for e in world.entities() if e.id.startswith("object:")}
    assert "yellow mustard bottle" in things["mustard bottle"].names()
    assert world.colour_of(things["coffee mug"]) == "red"
    assert world.colour_of(things["book"]) == "blue"
    furniture = next(e for e in world.entities() if e.id.startswith("furniture:"))
    assert world.colour_of(furniture) is None  # only objects the backend knows the colour of


def test_a_place_where_a_piece_of_furniture_stands_is_another_name_of_it():
    """The sim's place "table" is where the dining table is reached from: not a place of its
    own (where nothing would ever be "on the table"), a name of the dining table."""
    world = ConsoleWorldModel(SimBackend())
    by_id = {e.id: e for e in world.entities()}
    assert "place:table" not in by_id
    assert "table" in by_id["furniture:dining table"].names()
    assert "table" in by_id["place:dining table"].names()
    assert "table" not in by_id["furniture:coffee table"].names()
    mug = next(e for e in by_id.values() if e.names()[0] == "coffee mug")
    assert world.locate(mug).place.name == "dining table"  # its place, not the alias
