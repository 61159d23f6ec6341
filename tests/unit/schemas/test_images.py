"""The camera's image codecs: depth survives its PNG to the millimetre, and bad payloads are
rejected with a reason."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest

from schemas.images import (
    ImageDecodeError,
    decode_depth_png,
    decode_jpeg,
    encode_depth_png,
    encode_jpeg,
)

RNG = np.random.default_rng(3)


def test_depth_comes_back_rounded_to_the_millimetre() -> None:
    depth = RNG.uniform(0.1, 3.0, size=(48, 64))
    depth[:5] = 0.0  # no reading
    back = decode_depth_png(encode_depth_png(depth))
    assert back.shape == depth.shape
    assert np.array_equal(back, np.round(depth * 1000.0) / 1000.0)


def test_the_depth_png_is_a_16_bit_png_any_reader_opens() -> None:
    depth = np.full((4, 6), 1.234)
    png = np.frombuffer(base64.b64decode(encode_depth_png(depth)), np.uint8)
    image = cv2.imdecode(png, cv2.IMREAD_UNCHANGED)
    assert image.dtype == np.uint16 and (image == 1234).all()


def test_colour_comes_back_close() -> None:
    rgb = np.zeros((32, 32, 3), np.uint8)
    rgb[:, :16] = (200, 30, 40)
    back = decode_jpeg(encode_jpeg(rgb, 95))
    assert back.shape == rgb.shape and np.abs(back.astype(int) - rgb).mean() < 3


@pytest.mark.parametrize("text", ["not base64!", base64.b64encode(b"not an image").decode()])
def test_a_payload_that_is_no_image_is_rejected(text: str) -> None:
    with pytest.raises(ImageDecodeError):
        decode_depth_png(text)
    with pytest.raises(ImageDecodeError):
        decode_jpeg(text)
