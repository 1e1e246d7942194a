"""Who a visitor is by what they wear: the colour of the clothes below a face, against uniforms.

RoCKIn@Home's *Welcoming visitors* has the postman and the deli man recognised by their
uniforms, not their faces. Here a uniform is a colour. The clothes' colour is the median of
a torso region under the face box, where the torso of a standing person is in the image. It
is compared to each uniform's colour after dividing each colour by its brightest channel, so
that the room's shading (which darkens the whole shirt) matters little. A brightness term
still tells a white uniform from a black shirt, whose shade is the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .colour import ImageBox
from .types import PeopleInputError

#: how far a match may be (shade distance + brightness term, see :func:`colour_distance`)
MAX_UNIFORM_DISTANCE = 0.35


@dataclass(frozen=True)
class Uniform:
    """A role and the colour (RGB 0-255) of the uniform people in that role wear."""

    role: str
    rgb: tuple[int, int, int]


@dataclass(frozen=True)
class UniformMatch:
    """The clothes' colour (median RGB of the torso region), the nearest uniform's role (None
    when none is within the maximum distance), and its distance."""

    colour_rgb: tuple[int, int, int]
    role: str | None
    distance: float


def torso_region(face: ImageBox, width: int, height: int) -> tuple[int, int, int, int] | None:
    """Pixel box (u0, v0, u1, v1) of the torso under `face`: from half a face below the chin
    to 2.5 faces below it, 0.3 face wider on each side; None when it is out of the image."""
    w = face.u1 - face.u0
    u0, u1 = max(0, int(face.u0 - 0.3 * w)), min(width, int(face.u1 + 0.3 * w))
    v0, v1 = max(0, int(face.v1 + 0.5 * w)), min(height, int(face.v1 + 2.5 * w))
    if u1 - u0 < 4 or v1 - v0 < 4:
        return None
    return u0, v0, u1, v1


def colour_distance(seen: Sequence[float], reference: Sequence[float]) -> float:
    """Distance of two RGB colours: the Euclidean distance of their shades (each divided by its
    brightest channel), plus half the |log| of their brightness ratio beyond a factor of 2
    (a shirt in the room's shade is about 0.65 of its colour)."""
    a, b = np.asarray(seen, float), np.asarray(reference, float)
    va, vb = max(float(a.max()), 1.0), max(float(b.max()), 1.0)
    shade = float(np.linalg.norm(a / va - b / vb))
    ratio = abs(math.log(va / vb))
    return shade + 0.5 * max(0.0, ratio - math.log(2.0))


def match_uniform(
    rgb: npt.NDArray[np.uint8],
    face: ImageBox,
    uniforms: Sequence[Uniform],
    *,
    max_distance: float = MAX_UNIFORM_DISTANCE,
) -> UniformMatch | None:
    """The uniform the person under `face` wears, if any; None when their torso is not in view."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise PeopleInputError(
            f"expected an RGB uint8 (H, W, 3) image, got {getattr(rgb, 'shape', type(rgb))}"
        )
    region = torso_region(face, rgb.shape[1], rgb.shape[0])
    if region is None:
        return None
    u0, v0, u1, v1 = region
    median = np.median(rgb[v0:v1, u0:u1].reshape(-1, 3), axis=0)
    colour = (int(median[0]), int(median[1]), int(median[2]))
    best = min(((colour_distance(median, u.rgb), u.role) for u in uniforms), default=(math.inf, None))
    role = best[1] if best[0] <= max_distance else None
    return UniformMatch(colour, role, float(best[0]))
