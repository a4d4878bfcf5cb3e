"""A fast path for a EuRoC camera's images: 8-bit grayscale, non-interlaced PNGs.

OpenCV (libpng) decodes a 752x480 EuRoC frame in 4.6-6 ms, most of it zlib's inflate (2.5 ms) and
libpng's undoing of the row filters (the Paeth filter, on most rows of such images, byte by byte). Here
libdeflate (the `deflate` package) inflates (1.4 ms) and a compiled loop undoes the filters (PNG
specification, 2nd ed., sec. 9.2-9.4: None, Sub, Up, Average, Paeth), 2.4 ms in all: the front end's
reader thread leaves more of a core to tracking and the back end (benchmarks/bench_end_to_end.py). The
pixels are OpenCV's, bit for bit (tests/io/test_png.py).

Anything else returns None and is OpenCV's to decode, and to report if it is broken: another colour
type or bit depth, interlacing, a chunk that changes how pixels read (gamma, transparency, a palette),
a chunk that does not parse, a stream that does not inflate to the image's size (libdeflate checks its
Adler-32).
"""

from __future__ import annotations

import struct

import numba
import numpy as np

try:
    import deflate
except ImportError:  # (a declared dependency; without it, OpenCV decodes every image)
    deflate = None

SIGNATURE = b"\x89PNG\r\n\x1a\n"
# ancillary chunks that leave a grayscale image's pixel values as they are (metadata); any other chunk
# (gAMA, sBIT, tRNS, iCCP, ...) leaves the image to OpenCV
METADATA_CHUNKS = frozenset((b"tEXt", b"zTXt", b"iTXt", b"tIME", b"pHYs"))


def decode_gray8_png(data: bytes | memoryview) -> np.ndarray | None:
    """An 8-bit grayscale non-interlaced PNG's pixels (H, W) uint8; None for any other file."""
    if deflate is None:
        return None
    data = memoryview(data)
    if bytes(data[:8]) != SIGNATURE:
        return None
    pos, size, idat = 8, None, []
    while pos + 8 <= len(data):
        (length,), kind = struct.unpack(">I", data[pos:pos + 4]), bytes(data[pos + 4:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if len(body) != length:
            return None
        pos += 12 + length
        if kind == b"IHDR":
            if length != 13:
                return None
            width, height, depth, colour, compression, filtering, interlace = struct.unpack(">IIBBBBB", body)
            if (depth, colour, compression, filtering, interlace) != (8, 0, 0, 0, 0) or width * height == 0:
                return None
            size = (height, width)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        elif kind not in METADATA_CHUNKS:
            return None
    else:
        return None  # no IEND: truncated
    if size is None or not idat:
        return None
    height, width = size
    try:
        raw = deflate.zlib_decompress(b"".join(idat), height * (width + 1))
    except Exception:  # deflate.DeflateError and kin: not a valid stream of that size
        return None
    raw = np.frombuffer(raw, np.uint8)
    if raw.size != height * (width + 1):
        return None
    image = np.empty(size, np.uint8)
    return image if _unfilter(raw, height, width, image) else None


@numba.njit(cache=True, nogil=True)
def _unfilter(raw, height, width, out):  # pragma: no cover (compiled)
    """Undo PNG's per-row filters of a one-byte-per-pixel image (filter type byte, then the row); False on
    an unknown filter type."""
    stride = width + 1
    for r in range(height):
        kind = raw[r * stride]
        row = r * stride + 1
        if kind == 0:  # None
            for c in range(width):
                out[r, c] = raw[row + c]
        elif kind == 1:  # Sub: + left
            left = 0
            for c in range(width):
                left = (np.int32(raw[row + c]) + left) & 255
                out[r, c] = left
        elif kind == 2:  # Up: + above
            for c in range(width):
                up = np.int32(out[r - 1, c]) if r > 0 else 0
                out[r, c] = (np.int32(raw[row + c]) + up) & 255
        elif kind == 3:  # Average: + floor((left + above) / 2)
            left = 0
            for c in range(width):
                up = np.int32(out[r - 1, c]) if r > 0 else 0
                left = (np.int32(raw[row + c]) + ((left + up) >> 1)) & 255
                out[r, c] = left
        elif kind == 4:  # Paeth: + whichever of left, above, upper left is nearest left + above - upper left
            left, upleft = 0, 0
            for c in range(width):
                up = np.int32(out[r - 1, c]) if r > 0 else 0
                p = left + up - upleft
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - upleft)
                if pa <= pb and pa <= pc:
                    predicted = left
                elif pb <= pc:
                    predicted = up
                else:
                    predicted = upleft
                left = (np.int32(raw[row + c]) + predicted) & 255
                out[r, c] = left
                upleft = up
        else:
            return False
    return True
