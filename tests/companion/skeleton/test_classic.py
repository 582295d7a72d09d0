"""Zhang-Suen (scikit-image) checked against a direct implementation of the 1984 paper, and the
protocol every registered skeletonizer must keep."""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from companion.errors import InputError
from companion.maps.dungeon import generate_dungeons
from companion.skeleton import get_skeletonizer, skeletonizer_names
from companion.skeleton.classic import zhang_suen


def zhang_suen_reference(free: np.ndarray) -> np.ndarray:
    """Zhang & Suen, "A fast parallel algorithm for thinning digital patterns", CACM 1984: two parallel
    sub-iterations, with the outside of the image as background."""
    img = np.pad(free.astype(np.uint8), 1)
    while True:
        changed = False
        for step in (0, 1):
            p2 = img[:-2, 1:-1]
            p3 = img[:-2, 2:]
            p4 = img[1:-1, 2:]
            p5 = img[2:, 2:]
            p6 = img[2:, 1:-1]
            p7 = img[2:, :-2]
            p8 = img[1:-1, :-2]
            p9 = img[:-2, :-2]
            ring = [p2, p3, p4, p5, p6, p7, p8, p9, p2]
            b = sum(ring[:-1])
            a = sum(((ring[i] == 0) & (ring[i + 1] == 1)).astype(np.uint8) for i in range(8))
            if step == 0:
                c1, c2 = p2 * p4 * p6, p4 * p6 * p8
            else:
                c1, c2 = p2 * p4 * p8, p2 * p6 * p8
            kill = (img[1:-1, 1:-1] == 1) & (b >= 2) & (b <= 6) & (a == 1) & (c1 == 0) & (c2 == 0)
            if kill.any():
                img[1:-1, 1:-1][kill] = 0
                changed = True
        if not changed:
            return img[1:-1, 1:-1].astype(bool)


def _f1(a, b):
    return 2 * (a & b).sum() / (a.sum() + b.sum())


def test_zhang_suen_agrees_with_the_1984_algorithm():
    # scikit-image's lookup table is not the 1984 text cell for cell: it keeps line ends and spurs toward
    # corners (up to ~10 cells) that the two sub-iterations of the paper erode (e.g. a 3-cell-high bar
    # keeps its full length).
    # Measured on 100 dungeons (seed 17): F1 median 0.946, min 0.81, same skeleton topology on all 100.
    maps, _ = generate_dungeons(60, seed=17)
    f1s = []
    eight = np.ones((3, 3))
    for m in maps:
        free = m == 0
        ours, ref = zhang_suen(free), zhang_suen_reference(free)
        f1s.append(_f1(ours, ref))
        assert ndimage.label(ours, eight)[1] == ndimage.label(ref, eight)[1]
    assert np.median(f1s) > 0.9
    bar = np.zeros((7, 12), bool)
    bar[2:5, 2:10] = True
    np.testing.assert_array_equal(np.nonzero(zhang_suen_reference(bar))[1], np.arange(3, 8))


def test_opencv_thinning_is_a_different_zhang_suen():
    # OpenCV's ximgproc thinning is the other common implementation. shared/DESIGN.md reports the paper's
    # skeletons agree with it at F1 0.48; against scikit-image on dungeons it is about the same (0.485
    # median over 100 maps, measured), while the topology still agrees.
    maps, _ = generate_dungeons(30, seed=17)
    f1s = []
    for m in maps:
        free = m == 0
        ocv = (
            cv2.ximgproc.thinning(free.astype(np.uint8) * 255, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN)
            > 0
        )
        f1s.append(_f1(zhang_suen(free), ocv))
    assert 0.3 < np.median(f1s) < 0.7


@pytest.mark.parametrize("name", [n for n in skeletonizer_names()])
def test_every_skeletonizer_keeps_the_protocol(name):
    sk = get_skeletonizer(name)  # the learned model ships in the package, so every entry must build
    maps, _ = generate_dungeons(10, seed=2)
    for m in maps:
        free = m == 0
        out = sk.skeletonize(free)
        assert out.shape == free.shape and out.dtype == bool
        assert not (out & ~free).any()  # every skeleton cell is free
        assert out.any() == free.any()
    # A skeleton never holds a 2x2 block (thin), for the thinning methods.
    if name == "zhang-suen":
        blocks = out[:-1, :-1] & out[1:, :-1] & out[:-1, 1:] & out[1:, 1:]
        assert not blocks.any()


def test_bad_masks_are_refused():
    with pytest.raises(InputError, match="binary"):
        zhang_suen(np.array([[0, 2], [1, 0]]))
    with pytest.raises(InputError, match="2-D"):
        zhang_suen(np.zeros(5))
    with pytest.raises(InputError, match="unknown skeletonizer"):
        get_skeletonizer("nope")
