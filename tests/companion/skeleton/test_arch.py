"""SkelUnet architectures without torch: the paper's layer shapes (shared/DESIGN.md), the registry."""

from __future__ import annotations

import subprocess
import sys

import pytest

from companion.errors import InputError
from companion.skeleton.arch import ARCHITECTURES, get_arch, layer_shapes

PAPER = ARCHITECTURES["skelunet-paper"]


def test_paper_has_1462_parameters() -> None:
    assert PAPER.n_parameters == 1462


def test_paper_layer_shapes_match_design_arithmetic() -> None:
    # shared/DESIGN.md: 104² in; 2 ch at 100²; 4 ch at 46²; 6 ch at 19²; up 3 ch 38², cat 7; 4 ch 34²;
    # up 2 ch 68², cat 4; 2 ch 64²; 1×1 → 1 ch 64².
    assert layer_shapes(PAPER, 64) == {
        "in": (1, 104),
        "e1": (2, 100),
        "e2": (4, 46),
        "e3": (6, 19),
        "u2": (3, 38),
        "cat2": (7, 38),
        "d2": (4, 34),
        "u1": (2, 68),
        "cat1": (4, 68),
        "out": (1, 64),
    }
    assert PAPER.padding_for(64) == (20, 20)


def test_unknown_arch() -> None:
    with pytest.raises(InputError, match="unknown SkelUnet architecture"):
        get_arch("skelunet-huge")


def test_the_skeleton_package_imports_neither_torch_nor_learning() -> None:
    code = (
        "import sys, companion.skeleton, companion.skeleton.arch, companion.skeleton.skelunet\n"
        "bad = [m for m in sys.modules if m == 'torch' or m.startswith('companion.learning')]\n"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
