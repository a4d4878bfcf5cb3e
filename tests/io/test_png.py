"""io.png: the fast path for 8-bit grayscale PNGs gives OpenCV's pixels bit for bit, and leaves every other
file to OpenCV (which reads it, or reports it broken, as before)."""

from __future__ import annotations

import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from vio_cli.io.images import decode_gray
from vio_cli.io.png import decode_gray8_png

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"


def _opencv(data: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)


def _png(image: np.ndarray, *params: int) -> bytes:
    ok, encoded = cv2.imencode(".png", image, list(params))
    assert ok
    return encoded.tobytes()


def _images(rng) -> list[np.ndarray]:
    """Noise, gradients, flat and one-row / one-column images: every filter type gets used."""
    noise = rng.integers(0, 256, (48, 61), dtype=np.uint8)
    ramp = np.add.outer(np.arange(40) * 3, np.arange(70) * 5).astype(np.uint8)
    photo = cv2.GaussianBlur(noise, (7, 7), 2.0)
    return [noise, ramp, photo, np.full((9, 13), 255, np.uint8), noise[:1], noise[:, :1]]


@pytest.mark.parametrize("strategy", [cv2.IMWRITE_PNG_STRATEGY_DEFAULT, cv2.IMWRITE_PNG_STRATEGY_FILTERED,
                                      cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv2.IMWRITE_PNG_STRATEGY_RLE])
def test_grayscale_pngs_decode_as_opencv_decodes_them(strategy):
    for k, image in enumerate(_images(np.random.default_rng(7))):
        for level in (0, 1, 9):
            data = _png(image, cv2.IMWRITE_PNG_COMPRESSION, level, cv2.IMWRITE_PNG_STRATEGY, strategy)
            got = decode_gray8_png(data)
            assert got is not None, (k, level)
            np.testing.assert_array_equal(got, image)
            np.testing.assert_array_equal(got, _opencv(data))


def test_the_recordings_images_decode_as_opencv_decodes_them():
    paths = sorted((REPO / "sample_data" / "mav0" / "cam0" / "data").glob("*.png"))[:20]
    if SHARED.is_dir():  # real EuRoC frames and a phone's, where ../shared/data is beside the clone
        for name in ("euroc_v1_01_static", "phone_handheld_desk"):
            paths += sorted((SHARED / name / "mav0" / "cam0" / "data").glob("*.png"))[:10]
    assert len(paths) >= 20
    for path in paths:
        data = path.read_bytes()
        np.testing.assert_array_equal(decode_gray(np.frombuffer(data, np.uint8)), _opencv(data), err_msg=str(path))


def test_other_files_are_left_to_opencv():
    rng = np.random.default_rng(1)
    gray = rng.integers(0, 256, (20, 30), dtype=np.uint8)
    colour = _png(rng.integers(0, 256, (20, 30, 3), dtype=np.uint8))
    deep = _png(rng.integers(0, 65535, (20, 30), dtype=np.uint16))
    jpeg = cv2.imencode(".jpg", gray)[1].tobytes()
    good = _png(gray)
    truncated = good[: len(good) // 2]
    # one byte of the compressed pixels changed: the stream no longer inflates (or fails its Adler-32)
    idat = good.index(b"IDAT") + 4
    corrupt = good[:idat + 10] + bytes([good[idat + 10] ^ 0x5A]) + good[idat + 11:]
    # a gamma chunk changes what the pixels mean to a reader that applies it: OpenCV's to decide
    gama = good[:33] + _chunk(b"gAMA", (45455).to_bytes(4, "big")) + good[33:]
    for data in (colour, deep, jpeg, truncated, corrupt, gama, b"", b"\x89PNG\r\n\x1a\n"):
        assert decode_gray8_png(data) is None
    # through decode_gray: OpenCV decodes what it can (the colour image as gray, the gamma one) as before
    np.testing.assert_array_equal(decode_gray(np.frombuffer(colour, np.uint8)), _opencv(colour))
    np.testing.assert_array_equal(decode_gray(np.frombuffer(gama, np.uint8)), _opencv(gama))
    assert decode_gray(np.frombuffer(truncated, np.uint8)) is None


def _chunk(kind: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")
