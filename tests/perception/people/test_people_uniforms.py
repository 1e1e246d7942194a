"""Uniforms by the colour under a face: shading-tolerant, brightness-aware, clear errors."""

import numpy as np
import pytest

from perception.people.colour import ImageBox
from perception.people.types import PeopleInputError
from perception.people.uniforms import Uniform, colour_distance, match_uniform, torso_region

UNIFORMS = (Uniform("postman", (220, 170, 50)), Uniform("deli man", (240, 240, 240)))
FACE = ImageBox(u0=100, v0=40, u1=140, v1=80, score=1.0, label="face")


def _person(shirt: tuple[int, int, int]) -> np.ndarray:
    img = np.full((240, 320, 3), 120, np.uint8)  # a grey wall
    u0, v0, u1, v1 = torso_region(FACE, 320, 240)
    img[v0:v1, u0:u1] = shirt
    return img


def test_a_shirt_in_the_rooms_shade_matches_its_uniform():
    # the simulator renders these uniforms at about 0.64 of their colour
    assert match_uniform(_person((141, 110, 32)), FACE, UNIFORMS).role == "postman"
    assert match_uniform(_person((154, 154, 154)), FACE, UNIFORMS).role == "deli man"
    # other shirts wear no uniform: blue, red, and black (the shade of white, but far darker)
    for shirt in ((38, 77, 129), (129, 38, 38), (25, 25, 25)):
        match = match_uniform(_person(shirt), FACE, UNIFORMS)
        assert match is not None and match.role is None and match.colour_rgb == shirt
    assert colour_distance((25, 25, 25), (240, 240, 240)) > 0.7
    assert colour_distance((141, 110, 32), (220, 170, 50)) < 0.05


def test_a_torso_out_of_view_or_a_bad_image_is_said():
    low = ImageBox(u0=100, v0=200, u1=140, v1=238, score=1.0, label="face")
    assert torso_region(low, 320, 240) is None
    assert match_uniform(_person((141, 110, 32)), low, UNIFORMS) is None
    with pytest.raises(PeopleInputError, match="RGB uint8"):
        match_uniform(np.zeros((240, 320), np.uint8), FACE, UNIFORMS)
    with pytest.raises(PeopleInputError, match="RGB uint8"):
        match_uniform(np.zeros((240, 320, 3), np.float32), FACE, UNIFORMS)
    assert match_uniform(_person((141, 110, 32)), FACE, ()).role is None  # no uniforms known
