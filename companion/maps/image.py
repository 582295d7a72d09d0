"""Binary map images in the paper's convention (nonzero / white = obstacle), read and written.

The paper's maps are PNGs with 1 (white) = obstacle at 8 cells per metre. Images come in two flavours and
both are read: masks that store 0/1 directly (every pixel value is 0 or 1) use nonzero = obstacle; any
other image is converted to gray (ITU-R 601 luma for colour, alpha ignored) and thresholded at 50 % of its
full scale, bright = obstacle. ``invert=True`` reads the inverse convention (dark = obstacle).

This module also holds the file checks every loader in :mod:`companion.maps` shares, so each one reports a
missing, empty or unreadable file the same way.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from companion.errors import InputError, MapFormatError
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid

__all__ = ["IMAGE_SUFFIXES", "load_image", "save_image", "read_pixels"]

#: Suffixes :func:`load_image` reads (``load_map`` sends it only PNG and BMP, see ``companion.maps.io``).
IMAGE_SUFFIXES = (".png", ".bmp", ".pgm")


def check_map_file(path: str | Path) -> Path:
    """The path as a ``Path`` once it names a non-empty regular file; MapFormatError otherwise."""
    p = Path(path)
    if not p.exists():
        raise MapFormatError(f"map file {str(p)!r} does not exist")
    if not p.is_file():
        raise MapFormatError(f"map file {str(p)!r} is not a regular file")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise MapFormatError(f"map file {str(p)!r} cannot be read: {exc.strerror}") from exc
    if size == 0:
        raise MapFormatError(f"map file {str(p)!r} is empty")
    return p


def read_pixels(path: str | Path) -> np.ndarray:
    """The pixels of an image file as stored, without conversion.

    Returns
    -------
    ndarray of uint8 or uint16, shape (H, W) for gray or (H, W, C) with C in {2, 3, 4}
        Colour channels in OpenCV's order (B, G, R[, A]). Row 0 is the top of the image.

    Raises
    ------
    MapFormatError
        The file is missing, empty, not an image OpenCV can decode, or not 8/16-bit.
    """
    p = check_map_file(path)
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as exc:
        raise MapFormatError(f"map image {str(p)!r} cannot be read: {exc.strerror}") from exc
    pixels: np.ndarray | None
    if data[:2].tobytes() in (b"P2", b"P5"):
        pixels = _decode_pgm(data.tobytes(), p)
    else:
        pixels = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise MapFormatError(f"map image {str(p)!r} is not a readable image (corrupt or unknown format)")
    if pixels.dtype not in (np.uint8, np.uint16):
        raise MapFormatError(
            f"map image {str(p)!r} has {pixels.dtype} pixels; only 8- and 16-bit images are read"
        )
    if pixels.ndim not in (2, 3) or pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise MapFormatError(f"map image {str(p)!r} has an unusable shape {pixels.shape}")
    if pixels.ndim == 3 and pixels.shape[2] not in (1, 2, 3, 4):
        raise MapFormatError(f"map image {str(p)!r} has {pixels.shape[2]} channels; expected 1 to 4")
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    return pixels


def _decode_pgm(raw: bytes, p: Path) -> np.ndarray:
    """Gray PGM (P5 binary or P2 ASCII) scaled to the full 8/16-bit range, as ImageMagick (and nav2) read it.

    OpenCV scales a P2 file by its maxval but returns a P5 file's samples raw, so a P5 with maxval 100 would
    read as nearly black; this decoder treats both the same way.
    """
    tokens: list[bytes] = []
    pos = 2
    while len(tokens) < 3:
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            pos += 1
        if raw[pos : pos + 1] == b"#":
            while pos < len(raw) and raw[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos : pos + 1].isspace() and raw[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFormatError(f"map image {str(p)!r}: truncated PGM header")
        tokens.append(raw[start:pos])
    if not all(t.isdigit() for t in tokens):
        raise MapFormatError(f"map image {str(p)!r}: bad PGM header {b' '.join(tokens)!r}")
    width, height, maxval = (int(t) for t in tokens)
    if width == 0 or height == 0 or not 1 <= maxval <= 65535:
        raise MapFormatError(f"map image {str(p)!r}: bad PGM size {width}x{height} or maxval {maxval}")
    n = width * height
    if raw[:2] == b"P5":
        body = raw[pos + 1 :]  # exactly one whitespace byte ends the header
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        if len(body) < n * dtype.itemsize:
            raise MapFormatError(
                f"map image {str(p)!r}: PGM data holds {len(body)} bytes, expected {n * dtype.itemsize}"
            )
        values = np.frombuffer(body, dtype=dtype, count=n).astype(np.int64)
    else:
        try:
            values = np.array([int(t) for t in raw[pos:].split()[:n]], dtype=np.int64)
        except ValueError as exc:
            raise MapFormatError(f"map image {str(p)!r}: bad ASCII PGM sample ({exc})") from exc
        if values.size < n:
            raise MapFormatError(f"map image {str(p)!r}: PGM holds {values.size} samples, expected {n}")
    if int(values.max()) > maxval:
        raise MapFormatError(f"map image {str(p)!r}: PGM sample {int(values.max())} exceeds maxval {maxval}")
    out_dtype = np.uint16 if maxval > 255 else np.uint8
    full = int(np.iinfo(out_dtype).max)
    if maxval != full:
        values = (values * full + maxval // 2) // maxval
    return values.astype(out_dtype).reshape(height, width)


def _to_gray(pixels: np.ndarray) -> np.ndarray:
    """Gray (H, W) of the same dtype: luma for colour, alpha dropped."""
    if pixels.ndim == 2:
        return pixels
    channels = pixels.shape[2]
    if channels == 2:  # gray + alpha
        return np.ascontiguousarray(pixels[:, :, 0])
    bgr = np.ascontiguousarray(pixels[:, :, :3])
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)


def obstacle_from_pixels(pixels: np.ndarray, *, invert: bool = False) -> np.ndarray:
    """Obstacle mask, bool (H, W), from raw pixels in the paper's convention (see the module docstring)."""
    gray = _to_gray(pixels)
    if int(gray.max()) <= 1:
        bright = gray != 0  # a 0/1 mask, as the paper's data stores it
    else:
        full_scale = float(np.iinfo(gray.dtype).max)
        bright = gray.astype(np.float64) >= 0.5 * full_scale
    return ~bright if invert else bright


def load_image(
    path: str | Path,
    *,
    invert: bool = False,
    resolution_m: float = PAPER_RESOLUTION_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> OccupancyGrid:
    """Load a PNG/BMP/PGM map image in the paper's convention (nonzero / white = obstacle).

    Parameters
    ----------
    path
        The image file.
    invert
        Read the inverse convention: dark = obstacle, bright = free.
    resolution_m
        Side of a cell in metres (default: the paper's 0.125 m).
    origin_m
        World (x, y) in metres of the bottom-left corner of the bottom-left cell.

    Returns
    -------
    OccupancyGrid
        ``free`` bool (H, W), row 0 = top row of the image; no unknown cells.

    Raises
    ------
    MapFormatError
        Missing, empty or undecodable file.
    """
    pixels = read_pixels(path)
    obstacle = obstacle_from_pixels(pixels, invert=invert)
    return OccupancyGrid(free=~obstacle, resolution_m=float(resolution_m), origin_m=origin_m)


def save_image(grid: OccupancyGrid, path: str | Path) -> Path:
    """Write ``grid`` as an 8-bit gray PNG/BMP in the paper's convention: 255 (white) = not free, 0 = free.

    Unknown cells are not free, so they are written as obstacles. Resolution and origin are not stored in
    the image: pass them to :func:`load_image` again. Returns the path written.
    """
    p = Path(path)
    if p.suffix.lower() not in (".png", ".bmp", ".pgm"):
        raise InputError(f"save_image writes .png, .bmp or .pgm files, got {str(p)!r}")
    pixels = np.where(grid.free, 0, 255).astype(np.uint8)
    ok, encoded = cv2.imencode(p.suffix.lower(), pixels)
    if not ok:
        raise MapFormatError(f"could not encode map image {str(p)!r}")
    try:
        encoded.tofile(p)
    except OSError as exc:
        raise MapFormatError(f"could not write map image {str(p)!r}: {exc.strerror}") from exc
    return p
