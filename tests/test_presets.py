import numpy as np
import pytest

import graspgym as gg
from graspgym import presets, quality
from graspgym.cli import main


def test_polygon_normals_point_inwards_and_centre_is_the_centroid():
    tri = [(0.0, 0.0), (2.0, 0.0), (1.0, 1.5)]
    g = presets.polygon(tri, [(0, 0.5), (1, 0.25), (2, 0.5)])
    np.testing.assert_allclose(g.center, [1.0, 0.5])
    for c in g.contacts:  # a small step along the normal enters the triangle
        p = c.position + 1e-3 * c.normal
        assert p[1] > 0 and p[1] < 1.5 * (1 - abs(p[0] - 1.0))
    clockwise = presets.polygon(tri[::-1], [(0, 0.5), (1, 0.5)])
    assert clockwise.n == 2


@pytest.mark.parametrize(
    "vertices, placements, match",
    [
        ([(0, 0), (1, 0)], [(0, 0.5), (0, 0.6)], "at least 3 points"),
        ([(0, 0), (2, 0), (1, 0.2), (1, 2)], [(0, 0.5), (1, 0.5)], "convex"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5)], "2 to 8 fingers"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5), (5, 0.5)], "edge must be an index"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5), (1, 1.0)], r"t must be in \(0, 1\)"),
    ],
)
def test_polygon_rejects_bad_input(vertices, placements, match):
    with pytest.raises(ValueError, match=match):
        presets.polygon(vertices, placements)


def test_the_squares_two_three_four_fingers():
    two, three, four = presets.two_finger(), presets.paper(), presets.four_finger()
    assert (two.n, three.n, four.n) == (2, 3, 4)
    # same epsilon and weakest direction for two and three fingers, different graphs
    assert quality.ferrari_canny(two) == pytest.approx(quality.ferrari_canny(three))
    assert quality.min_singular_value(two) == pytest.approx(quality.min_singular_value(three))
    up = (0.0, 1.0, 0.0)
    assert gg.solve_forces(two, up).norm > 1.5 * gg.solve_forces(three, up).norm
    # four fingers: the paper's three plus one underneath never need more force
    W = np.array([[np.cos(t), np.sin(t), 0.0] for t in np.radians(np.arange(0, 360, 5))])
    assert np.all(gg.solve_forces_batch(four, W).norm <= gg.solve_forces_batch(three, W).norm + 1e-9)


def test_compare_cli(tmp_path, capsys):
    argv = [
        "compare",
        "--grasp",
        "two_finger",
        "--grasp",
        "paper",
        "--grasp",
        "four_finger",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Ferrari-Canny" in out and "four_finger" in out
    assert (tmp_path / "compare_norm.png").stat().st_size > 10000
    assert (tmp_path / "compare_norm.md").read_text().count("\n") == 5
