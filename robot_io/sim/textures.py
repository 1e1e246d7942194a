"""Procedural textures for the household objects of the simulated home, drawn with OpenCV.

The objects were flat-coloured boxes and cylinders, which no detector trained on photos
recognises. These images give them what real ones show: a laptop's screen (a desktop with
windows) and keyboard, a book's printed cover, a bottle's wrap-around label, a mug's print.
Everything is generated here at first use (deterministic, no files, no network); images are
float32 RGB (H, W, 3) in [0, 1], row 0 at the top.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]


def _canvas(h: int, w: int, rgb: tuple[int, int, int]) -> npt.NDArray[np.uint8]:
    img = np.empty((h, w, 3), np.uint8)
    img[:] = rgb
    return img


def _finish(img: npt.NDArray[np.uint8]) -> F32:
    import cv2

    # A slight blur: nearest-texel lookup of a crisp image aliases into noise at a distance.
    return (cv2.GaussianBlur(img, (3, 3), 0.6).astype(np.float32) / 255.0).astype(np.float32)


def _text(img: npt.NDArray[np.uint8], s: str, org: tuple[int, int], scale: float,
          rgb: tuple[int, int, int], thick: int = 1) -> None:  # fmt: skip
    import cv2

    cv2.putText(img, s, org, cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, thick, cv2.LINE_AA)


def laptop_screen() -> F32:
    """A desktop: a sky-blue wallpaper with hills, two application windows, a taskbar."""
    import cv2

    h, w = 150, 240
    rows = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    top, bottom = np.array([40, 110, 200], np.float32), np.array([150, 200, 240], np.float32)
    img = np.broadcast_to(top + (bottom - top) * rows, (h, w, 3)).astype(np.uint8).copy()
    hill = np.array([[0, 120], [60, 95], [130, 110], [200, 88], [240, 100], [240, 150], [0, 150]], np.int32)
    cv2.fillPoly(img, [hill], (60, 140, 70))
    # a browser-like window and a text editor, with title bars and lines of "text"
    for x0, y0, x1, y1, bar in ((18, 14, 150, 104, (60, 60, 70)), (120, 40, 226, 124, (30, 90, 160))):
        cv2.rectangle(img, (x0, y0), (x1, y1), (245, 245, 245), -1)
        cv2.rectangle(img, (x0, y0), (x1, y0 + 10), bar, -1)
        for i, c in enumerate(((230, 70, 60), (240, 190, 50), (80, 190, 80))):
            cv2.circle(img, (x1 - 8 - 8 * i, y0 + 5), 2, c, -1)
        for k, y in enumerate(range(y0 + 18, y1 - 6, 8)):
            length = (x1 - x0 - 16) * (0.55 + 0.4 * ((k * 37) % 10) / 10)
            cv2.line(img, (x0 + 8, y), (int(x0 + 8 + length), y), (90, 90, 100), 2)
    cv2.rectangle(img, (36, 34), (92, 70), (200, 120, 60), -1)  # a picture in the browser
    cv2.rectangle(img, (0, h - 12), (w, h), (35, 35, 45), -1)
    for i in range(6):
        cv2.rectangle(img, (20 + 16 * i, h - 10), (31 + 16 * i, h - 2), (90 + 25 * i, 140, 200 - 20 * i), -1)
    return _finish(img)


def laptop_keyboard() -> F32:
    """The base seen from above: rows of light keys on a dark deck and a touchpad; row 0 is
    the hinge side."""
    import cv2

    h, w = 140, 200
    img = _canvas(h, w, (70, 72, 78))
    key_w, gap = 12, 2
    for r in range(5):
        y0 = 8 + r * (key_w + gap)
        x = 10 + (r % 3) * 3
        while x + key_w <= w - 10:
            kw = key_w * (5 if r == 4 and 70 <= x <= 80 else 1)
            cv2.rectangle(img, (x, y0), (min(x + kw, w - 10), y0 + key_w), (30, 30, 34), -1)
            x += kw + gap
    cv2.rectangle(img, (70, 90), (130, 130), (95, 97, 104), -1)
    cv2.rectangle(img, (70, 90), (130, 130), (55, 57, 62), 1)
    return _finish(img)


def laptop_lid() -> F32:
    """The back of the lid: brushed grey with a round logo."""
    import cv2

    h, w = 120, 180
    rng = np.random.default_rng(3)
    grain = rng.normal(0.0, 4.0, (h, 1, 1)).repeat(w, axis=1).repeat(3, axis=2)
    img = np.clip(150 + grain, 0, 255).astype(np.uint8)
    cv2.circle(img, (w // 2, h // 2), 14, (215, 215, 220), -1)
    cv2.circle(img, (w // 2 + 6, h // 2 - 6), 6, (150, 150, 155), -1)
    return _finish(img)


def book_cover() -> F32:
    """A novel's front cover: a coloured jacket, a title, a picture, the author's name."""
    import cv2

    h, w = 220, 150
    img = _canvas(h, w, (30, 90, 160))
    cv2.rectangle(img, (6, 6), (w - 7, h - 7), (235, 200, 90), 2)
    _text(img, "THE", (55, 34), 0.6, (250, 250, 245), 2)
    _text(img, "HOUSE", (24, 64), 0.9, (250, 250, 245), 2)
    cv2.rectangle(img, (20, 80), (130, 170), (230, 215, 180), -1)
    cv2.circle(img, (95, 105), 14, (240, 170, 40), -1)  # a sun over hills
    hills = np.array([[20, 170], [20, 140], [60, 115], [95, 145], [130, 125], [130, 170]], np.int32)
    cv2.fillPoly(img, [hills], (70, 120, 70))
    _text(img, "A. WRITER", (22, 198), 0.55, (235, 200, 90), 1)
    return _finish(img)


def book_pages() -> F32:
    """The page block's edge: thin cream lines."""
    h, w = 64, 64
    img = _canvas(h, w, (235, 228, 205))
    img[::3] = (205, 198, 178)
    return _finish(img)


def bottle_label() -> F32:
    """A water bottle's body (u goes once round it, v from the shoulder down to the base):
    clear blue plastic with moulded rings, and a wrap-around label in the middle."""
    import cv2

    h, w = 120, 220
    img = _canvas(h, w, (165, 210, 235))
    for y in (8, 14, 104, 110):
        img[y : y + 2] = (135, 185, 215)
    y0, y1 = 34, 92
    cv2.rectangle(img, (0, y0), (w, y1), (245, 248, 250), -1)
    cv2.rectangle(img, (0, y0), (w, y0 + 7), (20, 70, 170), -1)
    cv2.rectangle(img, (0, y1 - 7), (w, y1), (20, 70, 170), -1)
    wave = np.array([[x, y0 + 40 + int(5 * np.sin(x / 12.0))] for x in range(0, w + 1, 4)], np.int32)
    cv2.polylines(img, [wave], False, (60, 150, 220), 3, cv2.LINE_AA)
    _text(img, "AQUA", (14, y0 + 30), 0.7, (20, 70, 170), 2)
    _text(img, "AQUA", (124, y0 + 30), 0.7, (20, 70, 170), 2)
    return _finish(img)


def mug_print() -> F32:
    """A mug's side (u goes once round it): glazed red with a white band and a heart."""
    import cv2

    h, w = 64, 200
    img = _canvas(h, w, (200, 40, 40))
    cv2.rectangle(img, (0, 6), (w, 10), (245, 240, 235), -1)
    for cx in (50, 150):
        cv2.circle(img, (cx - 6, 32), 8, (245, 240, 235), -1)
        cv2.circle(img, (cx + 6, 32), 8, (245, 240, 235), -1)
        cv2.fillPoly(img, [np.array([[cx - 14, 35], [cx + 14, 35], [cx, 50]], np.int32)], (245, 240, 235))
    return _finish(img)


OBJECT_TEXTURES: dict[str, Callable[[], F32]] = {
    "laptop_screen": laptop_screen,
    "laptop_keyboard": laptop_keyboard,
    "laptop_lid": laptop_lid,
    "book_cover": book_cover,
    "book_pages": book_pages,
    "bottle_label": bottle_label,
    "mug_print": mug_print,
}
"""Name -> generator, in texture-id order after the face textures (see ``meshes.textures``)."""
