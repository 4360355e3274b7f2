"""The tactile rule (§4.2): a proximity disk whose intensity falls linearly with height, and the
sticker's disk at full intensity. Numbers are the paper's: 6 mm hand, 4 mm sticker, 10 mm range."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import place_hand

from selfprior_mj.body import InfantPhysics, TactileGrid

GRID = TactileGrid(shape=(80, 30), size=(0.080, 0.030), touch_range=0.010)
HAND_R, STICKER_R = 0.006, 0.004
# Hand centres well inside the grid, on and off the taxel lattice.
INSIDE = [(0.040, 0.015), (0.0203, 0.0117), (0.0615, 0.0155), (0.0132, 0.0201)]


@pytest.mark.parametrize("u, v", INSIDE)
def test_hand_at_contact_lights_a_disk_of_about_pi_r2_taxels_at_one(u: float, v: float) -> None:
    frame = GRID.read((u, v, 0.0), HAND_R)
    lit = frame > 0
    assert lit.sum() == pytest.approx(math.pi * 6**2, rel=0.06)  # ≈ 113 taxels at 1 mm pitch
    assert np.all(frame[lit] == 1.0)
    # Exactly the taxels whose centres are within 6 mm of the hand centre.
    centres_u, centres_v = GRID.taxel_centres
    # (boundary included: a taxel centre exactly 6 mm away, up to rounding, is pressed)
    inside = np.hypot(centres_u[:, None] - u, centres_v[None, :] - v) <= HAND_R + 1e-12
    np.testing.assert_array_equal(lit, inside)


@pytest.mark.parametrize(
    "height, intensity", [(0.0, 1.0), (0.0025, 0.75), (0.005, 0.5), (0.0075, 0.25), (0.0099, 0.01)]
)
def test_intensity_falls_linearly_with_height(height: float, intensity: float) -> None:
    frame = GRID.read((0.040, 0.015, height), HAND_R)
    values = np.unique(frame[frame > 0])
    np.testing.assert_allclose(values, [intensity], rtol=1e-5)
    assert (frame > 0).sum() == (GRID.read((0.040, 0.015, 0.0), HAND_R) > 0).sum()


@pytest.mark.parametrize("height", [0.010, 0.012, 0.020])
def test_a_hand_at_or_above_the_touch_range_is_not_felt(height: float) -> None:
    assert not GRID.read((0.040, 0.015, height), HAND_R).any()


@pytest.mark.parametrize(
    "u, v", [(-0.0061, 0.015), (0.0862, 0.015), (0.040, -0.0065), (0.040, 0.0370), (-0.01, -0.01)]
)
def test_a_hand_off_the_grid_is_not_felt(u: float, v: float) -> None:
    assert not GRID.read((u, v, 0.0), HAND_R).any()


def test_a_hand_centred_on_the_edge_presses_the_half_disk_that_covers_the_grid() -> None:
    frame = GRID.read((0.040, 0.0, 0.0), HAND_R)
    assert frame.sum() == pytest.approx(math.pi * 36 / 2, rel=0.1)
    assert frame[:, 6:].sum() == 0


def test_sticker_reads_one_on_a_disk_of_about_pi_r2_taxels() -> None:
    frame = GRID.read((0.0, 0.0, 0.020), HAND_R, sticker=(0.030, 0.010), sticker_radius=STICKER_R)
    assert (frame == 1.0).sum() == pytest.approx(math.pi * 4**2, rel=0.1)  # ≈ 50 taxels
    assert set(np.unique(frame)) == {0.0, 1.0}


def test_hand_and_sticker_combine_by_the_larger_intensity() -> None:
    frame = GRID.read(
        (0.030, 0.010, 0.005), HAND_R, sticker=(0.030, 0.010), sticker_radius=STICKER_R
    )
    sticker_only = GRID.read((0.0, 0.0, 0.02), HAND_R, (0.030, 0.010), STICKER_R)
    hand_only = GRID.read((0.030, 0.010, 0.005), HAND_R)
    np.testing.assert_array_equal(frame, np.maximum(sticker_only, hand_only))
    separate = GRID.read((0.060, 0.020, 0.005), HAND_R, (0.015, 0.010), STICKER_R)
    assert (separate == 1.0).sum() == (sticker_only == 1.0).sum()
    assert (separate == 0.5).sum() == (hand_only == 0.5).sum()


def test_the_physics_reads_touch_from_the_hand_pose(physics: InfantPhysics) -> None:
    """Through the MJCF body: hand placed by joint angles at 0, 5 and 12 mm above the grid."""
    for height, expected in [(0.0, 1.0), (0.005, 0.5), (0.012, None)]:
        place_hand(physics, 0.040, 0.015, height)
        np.testing.assert_allclose(physics.hand_position(), [0.040, 0.015, height], atol=1e-12)
        frame = physics.tactile(sticker_on=False)
        assert frame.shape == (80, 30) and frame.dtype == np.float32
        if expected is None:
            assert not frame.any()
        else:
            assert (frame > 0).sum() == pytest.approx(113, abs=6)
            np.testing.assert_allclose(np.unique(frame[frame > 0]), [expected], rtol=1e-5)


def test_invalid_grids_are_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        TactileGrid(shape=(0, 30), size=(0.08, 0.03), touch_range=0.01)
    with pytest.raises(ValueError, match="size"):
        TactileGrid(shape=(80, 30), size=(0.08, -0.03), touch_range=0.01)
    with pytest.raises(ValueError, match="touch_range"):
        TactileGrid(shape=(80, 30), size=(0.08, 0.03), touch_range=0.0)


def test_the_bounded_rasterisation_equals_a_brute_force_disk_everywhere() -> None:
    """Random hand and sticker placements, on, near and off the grid, against all 2,400 taxels."""
    rng = np.random.default_rng(0)
    centres_u, centres_v = GRID.taxel_centres
    distance = lambda u, v: np.hypot(centres_u[:, None] - u, centres_v[None, :] - v)
    for _ in range(500):
        u, v = rng.uniform(-0.01, 0.09), rng.uniform(-0.01, 0.04)
        u, v = (round(u, 4), round(v, 4)) if rng.random() < 0.5 else (u, v)  # lattice-aligned too
        w = rng.uniform(0.0, 0.012)
        su, sv = rng.uniform(0.004, 0.076), rng.uniform(0.004, 0.026)
        expected = np.maximum(
            np.where(distance(u, v) <= HAND_R + 1e-12, max(0.0, 1 - w / 0.01), 0.0),
            np.where(distance(su, sv) <= STICKER_R + 1e-12, 1.0, 0.0),
        )
        frame = GRID.read((u, v, w), HAND_R, (su, sv), STICKER_R)
        np.testing.assert_allclose(frame, expected, atol=1e-6, err_msg=f"hand {(u, v, w)}")


def test_touches_says_whether_the_frame_would_show_the_hand() -> None:
    """``touches`` (the evaluation's "hand on the arm") agrees with drawing the frame, at the
    rim, just off the edges and around the touch range."""
    rng = np.random.default_rng(0)
    hands = np.column_stack(
        [
            rng.uniform(-0.01, 0.09, 4000),
            rng.uniform(-0.01, 0.04, 4000),
            rng.uniform(0, 0.012, 4000),
        ]
    )
    hands[:10, 2] = GRID.touch_range  # exactly at the range: intensity 0, not felt
    for hand in hands:
        assert GRID.touches(hand, 0.006) == bool(GRID.read(hand, 0.006).any())
    assert GRID.touches((0.04, 0.015, 0.0), 0.006) and not GRID.touches((0.04, -0.007, 0.0), 0.006)
