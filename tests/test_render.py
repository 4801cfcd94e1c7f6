"""The off-screen drawing used by ``render_mode="rgb_array"``."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from uam_gym.render import render_frame

T = np.linspace(0.0, 40.0, 4001)
PATH = np.stack([np.sin(np.pi * T / 9.5), np.sin(np.pi * T / 9.5), T], axis=1)
XI = np.array([0.3, 0.3, 1.0, 0.1, -0.1, 0.4, 0.3, -0.4])
LINK1_RGB = (0xD6, 0x27, 0x28)
BASE_RGB = (0x1F, 0x3B, 0x73)


def colour_mask(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    return np.abs(img.astype(int) - np.array(rgb)).sum(axis=2) < tol


def centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([rows.mean(), cols.mean()])


def test_frame_shape_and_dtype():
    img = render_frame(XI, None, PATH, 1.0)
    assert img.shape == (480, 480, 3)
    assert img.dtype == np.uint8
    small = render_frame(XI, {"l_1": 0.3}, PATH, 1.0, width=321, height=203)
    assert small.shape == (203, 321, 3)
    assert small.dtype == np.uint8


def test_frame_is_not_blank():
    img = render_frame(XI, None, PATH, 2.5)
    assert img.std() > 10.0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    # Every part of the vehicle is drawn.
    assert colour_mask(img, LINK1_RGB).sum() > 20
    assert colour_mask(img, BASE_RGB).sum() > 20


def test_arm_pixels_move_with_q1():
    xi_a, xi_b = XI.copy(), XI.copy()
    xi_a[6], xi_b[6] = 0.0, 1.4
    a = render_frame(xi_a, None, PATH, 3.0)
    b = render_frame(xi_b, None, PATH, 3.0)
    mask_a, mask_b = colour_mask(a, LINK1_RGB), colour_mask(b, LINK1_RGB)
    assert mask_a.sum() > 20 and mask_b.sum() > 20
    assert np.linalg.norm(centroid(mask_a) - centroid(mask_b)) > 3.0
    # Nothing else moved: the pixels that changed are all near the vehicle.
    rows, cols = np.nonzero(np.any(a != b, axis=2))
    assert rows.max() - rows.min() < 120 and cols.max() - cols.min() < 120


def test_view_follows_the_base():
    """The box is centred on the base: far away, the vehicle lands on the same pixels."""
    near, far = XI.copy(), XI.copy()
    far[:3] = [12.0, -7.0, 30.0]
    a = render_frame(near, None, PATH, 0.0)
    b = render_frame(far, None, PATH, 0.0)
    for rgb in (LINK1_RGB, BASE_RGB):
        shift = centroid(colour_mask(a, rgb)) - centroid(colour_mask(b, rgb))
        assert np.linalg.norm(shift) < 1.5


def test_frames_are_independent_copies():
    a = render_frame(XI, None, PATH, 0.0)
    a[:] = 0
    b = render_frame(XI, None, PATH, 0.0)
    assert b.std() > 10.0
    assert not np.shares_memory(a, b)


def test_repeated_calls_are_deterministic():
    a = render_frame(XI, None, PATH, 4.0)
    render_frame(XI + 0.3, None, PATH[:10], 9.0)
    b = render_frame(XI, None, PATH, 4.0)
    np.testing.assert_array_equal(a, b)


def test_empty_path_and_global_backend_untouched():
    backend = matplotlib.get_backend()
    img = render_frame(XI, None, np.empty((0, 3)), 0.0)
    assert img.shape == (480, 480, 3)
    assert matplotlib.get_backend() == backend


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"xi": np.zeros(7)}, r"xi must have shape \(8,\)"),
        ({"xi": np.full(8, np.nan)}, "xi must be finite"),
        (
            {"reference_path": np.zeros((5, 2))},
            r"reference_path must have shape \(N, 3\)",
        ),
        ({"width": 4}, "at least 16x16"),
        ({"params": {"r_0": [0.0, 0.0]}}, "r_0"),
    ],
)
def test_bad_input_raises_value_error(kwargs, match):
    args = {"xi": XI, "params": None, "reference_path": PATH, "t": 0.0} | kwargs
    with pytest.raises(ValueError, match=match):
        render_frame(**args)
