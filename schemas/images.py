"""How the camera's images travel in CameraFrame and foxglove.CompressedImage: base64 JPEG
colour, and depth as a base64 16-bit PNG of millimetres (0: no depth). The sender encodes and
every reader decodes with these, so the two ends cannot drift apart."""

from __future__ import annotations

import base64

import cv2
import numpy as np


def encode_jpeg(rgb: np.ndarray, quality: int) -> str:
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                            [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return base64.b64encode(data.tobytes()).decode()


def encode_depth_png(depth_m: np.ndarray) -> str:
    """16-bit PNG of depth in millimetres (0: no depth)."""
    millimetres = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    # A capture waits for this. Each row as differences from its left neighbour (PNG's Sub
    # filter, not libpng's per-row search over all five) and runs of equal bytes coded (RLE):
    # over 18 of the default orchard's views 15.9 ms and 455 kB, against 25.5 ms and 470 kB
    # with the search and Huffman coding alone (benchmarks/depth_png.py), decoding no slower
    ok, data = cv2.imencode(".png", millimetres, [cv2.IMWRITE_PNG_COMPRESSION, 1,
                                                  cv2.IMWRITE_PNG_STRATEGY,
                                                  cv2.IMWRITE_PNG_STRATEGY_RLE,
                                                  cv2.IMWRITE_PNG_FILTER,
                                                  cv2.IMWRITE_PNG_FILTER_SUB])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return base64.b64encode(data.tobytes()).decode()


class ImageDecodeError(ValueError):
    """A payload that is not the image its field says."""


def decode_jpeg(text: str) -> np.ndarray:
    """RGB pixels of a base64 JPEG; ImageDecodeError when it is none."""
    image = cv2.imdecode(_bytes(text), cv2.IMREAD_COLOR)
    if image is None:
        raise ImageDecodeError("the colour image is not a JPEG")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def decode_depth_png(text: str) -> np.ndarray:
    """Depth in metres of a base64 16-bit millimetre PNG; ImageDecodeError when it is none."""
    image = cv2.imdecode(_bytes(text), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16 or image.ndim != 2:
        raise ImageDecodeError("the depth image is not a 16-bit one-channel PNG")
    return image.astype(float) / 1000.0


def _bytes(text: str) -> np.ndarray:
    try:
        return np.frombuffer(base64.b64decode(text, validate=True), dtype=np.uint8)
    except ValueError as exc:
        raise ImageDecodeError(f"not base64: {exc}") from exc
