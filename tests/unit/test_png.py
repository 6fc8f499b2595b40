"""The PNG encoder against Pillow's reader: pixels, size, text and pixel density read back exactly."""

import io

import numpy as np
import pytest
from PIL import Image

from splinesynth.io.png import png_bytes, write_png


def _random_canvas(height: int, width: int, seed: int = 3) -> np.ndarray:
    rgba = np.random.default_rng(seed).integers(0, 256, (height, width, 4), dtype=np.uint8)
    rgba[:, :, 3] = 255
    return rgba


@pytest.mark.parametrize("shape", [(1, 1), (7, 13), (64, 3)])
def test_pixels_read_back_by_pillow(shape):
    rgba = _random_canvas(*shape)
    image = Image.open(io.BytesIO(png_bytes(rgba)))
    assert image.mode == "RGB" and image.size == (shape[1], shape[0])
    assert np.array_equal(np.asarray(image), rgba[:, :, :3])


def test_text_and_density_read_back(tmp_path):
    path = tmp_path / "x.png"
    write_png(path, _random_canvas(5, 6), {"Title": "part.dxf: cost 1.2", "Software": "splinesynth"}, dpi=150)
    image = Image.open(path)
    assert image.text == {"Title": "part.dxf: cost 1.2", "Software": "splinesynth"}
    assert image.info["dpi"] == pytest.approx((150, 150), abs=0.02)  # stored per metre, rounded


def test_non_latin_title_kept_as_utf8():
    image = Image.open(io.BytesIO(png_bytes(_random_canvas(2, 2), {"Title": "Halter – Ø12 ≥ 3 mm"})))
    assert image.text["Title"] == "Halter – Ø12 ≥ 3 mm"


def test_rgb_input_and_open_file():
    rgb = _random_canvas(4, 4)[:, :, :3]
    buffer = io.BytesIO()
    write_png(buffer, rgb)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(buffer.getvalue()))), rgb)


def test_bad_pixels_refused():
    with pytest.raises(ValueError, match="uint8"):
        png_bytes(np.zeros((3, 3, 4)))
