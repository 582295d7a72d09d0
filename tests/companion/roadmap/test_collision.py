import numpy as np
import pytest

from companion.roadmap import collision
from companion.roadmap.collision import first_free_segment, segments_collide, touched_cells
from tests.companion.roadmap.supercover import supercover, walk_collides


def test_hand_computed_cells():
    # (x, y) endpoints; the diagonal through the corner (0.5, 0.5) touches all four cells around it.
    cases = {
        ((0, 0), (1, 1)): {(0, 0), (0, 1), (1, 0), (1, 1)},
        ((0, 0), (2, 1)): {(0, 0), (0, 1), (1, 1), (1, 2)},
        ((0, 0), (0, 3)): {(0, 0), (1, 0), (2, 0), (3, 0)},
        ((2, 2), (2, 2)): {(2, 2)},
        ((0.5, 0.5), (0.5, 0.5)): {(0, 0), (0, 1), (1, 0), (1, 1)},
    }
    for (p0, p1), want in cases.items():
        got = {tuple(c) for c in touched_cells(np.array([p0]), np.array([p1]))[0].tolist()}
        assert got == want, (p0, p1)
        assert supercover(p0, p1) == want


def test_corner_touch_is_a_collision():
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = True  # the diagonal (0,0)→(1,1) passes the corner this cell shares
    assert segments_collide(blocked, np.array([[0, 0]]), np.array([[1, 1]]))[0]
    # A horizontal segment along row 1 only touches row 1 (its edges with row 0 are half a cell away).
    assert not segments_collide(blocked, np.array([[0, 1]]), np.array([[2, 1]]))[0]
    assert segments_collide(blocked, np.array([[0, 0]]), np.array([[2, 0]]))[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_matches_supercover_walk_on_random_segments(seed):
    rng = np.random.default_rng(seed)
    h, w = 24, 31
    blocked = rng.random((h, w)) < 0.12
    n = 5000
    # Cell centres and half-integer points (corners, edge midpoints), short and long segments.
    p0 = rng.integers(0, 2 * min(h, w) - 1, size=(n, 2)) / 2.0
    p1 = p0 + rng.integers(-12, 13, size=(n, 2)) / 2.0
    long = rng.random(n) < 0.2
    p1[long] = rng.integers(0, 2 * min(h, w) - 1, size=(int(long.sum()), 2)) / 2.0
    p1 = np.clip(p1, 0, min(h, w) - 1)
    fast = segments_collide(blocked, p0, p1)
    ref = np.array([walk_collides(blocked, tuple(a), tuple(b)) for a, b in zip(p0, p1, strict=True)])
    one_by_one = np.array([segments_collide(blocked, a, b)[0] for a, b in zip(p0, p1, strict=True)])
    assert 0.2 < fast.mean() < 0.95  # both outcomes well represented
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(one_by_one, ref)


@pytest.mark.parametrize("density", [0.0, 0.003, 0.03])
def test_the_box_check_of_many_segments_changes_nothing(density, monkeypatch):
    """Many segments on sparse maps, ends on the map's edge and half a cell past it (touching cells off
    the map): with the summed-area table (many segments) and without it (one at a time, or the table
    turned off), the same answers as the supercover walk."""
    rng = np.random.default_rng(int(density * 1000))
    h, w = 37, 29
    blocked = rng.random((h, w)) < density
    n = 4000
    assert n * collision._SEGMENTS_FOR_BOXES >= h * w  # the table is used
    p0 = np.stack([rng.integers(-1, 2 * w, n), rng.integers(-1, 2 * h, n)], axis=1) / 2.0
    p1 = np.clip(p0 + rng.integers(-10, 11, size=(n, 2)) / 2.0, -0.5, [w - 0.5, h - 0.5])
    ref = np.array([walk_collides(blocked, tuple(a), tuple(b)) for a, b in zip(p0, p1, strict=True)])
    assert 0.05 < ref.mean() < 0.95
    np.testing.assert_array_equal(segments_collide(blocked, p0, p1), ref)
    monkeypatch.setattr(collision, "_SEGMENTS_FOR_BOXES", 0)  # never the table
    np.testing.assert_array_equal(segments_collide(blocked, p0, p1), ref)


def test_touched_cells_equal_supercover_sets():
    rng = np.random.default_rng(7)
    p0 = rng.integers(0, 40, size=(300, 2)).astype(float)
    p1 = rng.integers(0, 40, size=(300, 2)).astype(float)
    for a, b, cells in zip(p0, p1, touched_cells(p0, p1), strict=True):
        assert {tuple(c) for c in cells.tolist()} == supercover(tuple(a), tuple(b))


def test_rejects_off_lattice_points():
    with pytest.raises(ValueError, match="half-integer"):
        segments_collide(np.zeros((3, 3), bool), np.array([[0.3, 0]]), np.array([[1, 1]]))


def test_first_free_segment_is_the_first_that_walk_misses():
    """The query join's kernel: the first of the segments from one cell centre that touches no blocked
    cell (the supercover walk's answer), -1 when all do; off-map ends count as blocked."""
    rng = np.random.default_rng(11)
    for _ in range(300):
        h, w = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        blocked = rng.random((h, w)) < rng.uniform(0.0, 0.4)
        start = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        ends = np.stack([rng.integers(-2, w + 2, 6), rng.integers(-2, h + 2, 6)], axis=1)
        hits = [walk_collides(blocked, start, tuple(e)) for e in ends.tolist()]
        want = hits.index(False) if False in hits else -1
        assert first_free_segment(blocked, start, ends) == want
        assert first_free_segment(blocked, start, ends[:0]) == -1
    with pytest.raises(ValueError, match="integer"):
        first_free_segment(np.zeros((2, 2), bool), (0, 0), np.array([[0.5, 1.0]]))


def test_short_segments_between_cell_centres_are_the_walk_s():
    """Segments from cell centre to cell centre up to ``_SHORT_SPAN`` rows and columns long read their
    cells from a table, longer ones are walked: both as the supercover walk, ends off the map included."""
    rng = np.random.default_rng(21)
    span = collision._SHORT_SPAN
    h, w = 33, 27
    blocked = rng.random((h, w)) < 0.08
    n = 6000
    p0 = np.stack([rng.integers(-2, w + 2, n), rng.integers(-2, h + 2, n)], axis=1)
    p1 = p0 + rng.integers(-span - 3, span + 4, size=(n, 2))
    ref = np.array([walk_collides(blocked, tuple(a), tuple(b)) for a, b in zip(p0, p1, strict=True)])
    short = (np.abs(p1 - p0) <= span).all(axis=1)
    assert 0.2 < ref[short].mean() < 0.9 and 0.1 < short.mean() < 0.9
    np.testing.assert_array_equal(segments_collide(blocked, p0, p1), ref)
    np.testing.assert_array_equal(
        [segments_collide(blocked, a, b)[0] for a, b in zip(p0[:300], p1[:300], strict=True)], ref[:300]
    )


def test_cell_segments_are_segments_between_cell_centres():
    rng = np.random.default_rng(4)
    blocked = rng.random((40, 50)) < 0.1
    cells = np.stack([rng.integers(-2, 42, 400), rng.integers(-2, 52, 400)], axis=1)
    a, b = rng.integers(0, 400, 3000), rng.integers(0, 400, 3000)
    want = segments_collide(blocked, cells[a][:, ::-1], cells[b][:, ::-1])
    assert 0.2 < want.mean() < 0.95
    np.testing.assert_array_equal(collision.cell_segments_collide(blocked, cells, a, b), want)


def test_the_short_segment_table_holds_the_walk_s_cells():
    span = collision._SHORT_SPAN
    start, rows, cols = collision._short_walk_table()
    for dr in range(-span, span + 1):
        for dc in range(-span, span + 1):
            t = (dr + span) * (2 * span + 1) + dc + span
            got = set(
                zip(
                    rows[start[t] : start[t + 1]].tolist(),
                    cols[start[t] : start[t + 1]].tolist(),
                    strict=True,
                )
            )
            want = {tuple(c) for c in touched_cells(np.array([[0, 0]]), np.array([[dc, dr]]))[0].tolist()}
            assert got == want == supercover((0, 0), (dc, dr)), (dr, dc)
