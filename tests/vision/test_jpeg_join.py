"""The side-by-side JPEG joined from the eyes' JPEGs: the same pixels as the side-by-side image
encoded itself, for libjpeg (cv2.imdecode) and FFmpeg's own decoder (cv2.VideoCapture), and
the Frame's choice between joining and encoding."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from hilbridge.profiles import load_vehicle_profile
from hilbridge.vision.jpeg_join import restart_interval, side_by_side
from hilbridge.vision.mjpeg import Frame
from tests.vision.helpers import renderer

SHIPPED = load_vehicle_profile("adelaide_auv").sensors.stereo_camera
assert SHIPPED is not None
QUALITY = [cv2.IMWRITE_JPEG_QUALITY, 80]


def _pair(binning: int, color: str, k: int) -> tuple[np.ndarray, np.ndarray]:
    r = renderer(replace(SHIPPED, binning=binning, color=color), seed=k)
    return r.render_pair((1.0 + 0.4 * k, 0.3 * k - 0.5, 2.0 + 0.3 * k, 0.1, 0.2 - 0.1 * k, k), k)


def _eye(image: np.ndarray) -> bytes:
    channels = 1 if image.ndim == 2 else 3
    rst = restart_interval(image.shape[1], channels)
    assert rst > 0
    return bytes(cv2.imencode(".jpg", image, [*QUALITY, cv2.IMWRITE_JPEG_RST_INTERVAL, rst])[1])


def _decode(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None
    return image


@pytest.mark.parametrize(("binning", "color"), [(2, "gray"), (2, "rgb"), (1, "gray"), (1, "rgb")])
def test_the_joined_pair_decodes_to_the_encoded_pair(binning: int, color: str) -> None:
    for k in range(3):
        left, right = _pair(binning, color, k)
        joined = side_by_side(_eye(left), _eye(right))
        assert joined is not None
        encoded = bytes(cv2.imencode(".jpg", np.hstack((left, right)), QUALITY)[1])
        assert joined != encoded  # restart markers: it was joined, not encoded
        assert np.array_equal(_decode(joined), _decode(encoded))
        # and an eye with restart markers decodes as one without
        plain = bytes(cv2.imencode(".jpg", left, QUALITY)[1])
        assert np.array_equal(_decode(_eye(left)), _decode(plain))


def test_ffmpeg_reads_joined_pairs_as_it_reads_encoded_ones(tmp_path: Path) -> None:
    """cv2.VideoCapture's FFmpeg (its own JPEG decoder) on an MJPEG file of joined pairs and
    on one of the same pairs encoded: the same frames."""
    files = {name: tmp_path / f"{name}.mjpeg" for name in ("joined", "encoded")}
    with files["joined"].open("wb") as joined, files["encoded"].open("wb") as encoded:
        for k in range(4):
            left, right = _pair(2, "rgb" if k % 2 else "gray", k)
            if k % 2:  # FFmpeg takes one pixel format per file: grey to BGR alike
                left, right = (cv2.cvtColor(cv2.cvtColor(x, cv2.COLOR_BGR2GRAY),
                                            cv2.COLOR_GRAY2BGR) for x in (left, right))  # fmt: skip
            data = side_by_side(_eye(left), _eye(right))
            assert data is not None
            joined.write(data)
            encoded.write(bytes(cv2.imencode(".jpg", np.hstack((left, right)), QUALITY)[1]))
    read = {}
    for name, path in files.items():
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        assert cap.isOpened(), name
        frames = []
        while True:
            ok, image = cap.read()
            if not ok:
                break
            frames.append(image)
        cap.release()
        read[name] = frames
    assert len(read["joined"]) == 4 and read["joined"][0].shape[:2] == (240, 640)
    assert all(np.array_equal(a, b) for a, b in zip(read["joined"], read["encoded"], strict=True))


def test_a_frame_joins_its_pair_when_an_eye_is_encoded_else_encodes_it() -> None:
    left, right = _pair(2, "gray", 1)
    encoded = bytes(cv2.imencode(".jpg", np.hstack((left, right)), QUALITY)[1])
    alone = Frame(1, 0, left, right, 80)
    assert alone.jpeg("pair") == encoded  # no eye made yet: one encoding is cheaper
    with_eye = Frame(1, 0, left, right, 80)
    with_eye.jpeg("right")
    pair = with_eye.jpeg("pair")
    assert pair == side_by_side(with_eye.jpeg("left"), with_eye.jpeg("right"))
    assert np.array_equal(_decode(pair), _decode(encoded))
    plain_left = bytes(cv2.imencode(".jpg", left, QUALITY)[1])
    assert np.array_equal(_decode(with_eye.jpeg("left")), _decode(plain_left))


def test_a_layout_that_does_not_allow_a_join_is_encoded() -> None:
    """An eye 100 px wide is not a whole number of 8 px blocks: no restart interval, no join;
    the frame encodes the pair itself."""
    rng = np.random.default_rng(1)
    left, right = (rng.integers(0, 255, (60, 100), dtype=np.uint8) for _ in range(2))
    assert restart_interval(100, 1) == 0
    plain = [bytes(cv2.imencode(".jpg", x, QUALITY)[1]) for x in (left, right)]
    assert side_by_side(*plain) is None  # no restart interval
    frame = Frame(0, 0, left, right, 80)
    frame.jpeg("left")
    encoded = bytes(cv2.imencode(".jpg", np.hstack((left, right)), QUALITY)[1])
    assert frame.jpeg("pair") == encoded
    # eyes of another size or quality are not joined either
    small = _eye(np.zeros((48, 64), np.uint8))
    assert side_by_side(small, _eye(np.zeros((48, 72), np.uint8))) is None
    other_q = bytes(cv2.imencode(".jpg", np.zeros((48, 64), np.uint8),
                                 [cv2.IMWRITE_JPEG_QUALITY, 50,
                                  cv2.IMWRITE_JPEG_RST_INTERVAL, 8])[1])  # fmt: skip
    assert side_by_side(small, other_q) is None
    assert side_by_side(b"not a jpeg", small) is None
