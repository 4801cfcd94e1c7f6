"""The off-screen drawing used by ``render_mode="rgb_array"``."""

from __future__ import annotations

import warnings

import gymnasium as gym
import matplotlib
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MultipleLocator

import uam_gym  # noqa: F401  (registers the ids)
from uam_gym.envs.render import VIEW_AZIM, VIEW_ELEV, render_frame

T = np.linspace(0.0, 40.0, 4001)
PATH = np.stack([np.sin(np.pi * T / 9.5), np.sin(np.pi * T / 9.5), T], axis=1)
XI = np.array([0.3, 0.3, 1.0, 0.1, -0.1, 0.4, 0.3, -0.4])
LINK1_RGB = (0xD6, 0x27, 0x28)
LINK2_RGB = (0xFF, 0x7F, 0x0E)
BASE_RGB = (0x1F, 0x3B, 0x73)
SIZES = [(480, 480), (321, 203), (16, 16), (1000, 90)]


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


# --- against an independent drawing: matplotlib's own 3-D axes ---------------------------


def rotation(phi, theta, psi):
    """Rz(psi) Ry(theta) Rx(phi), written out from the elementary rotations."""
    c, s = np.cos, np.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return rz @ ry @ rx


def arm_points(xi, l_1=0.2, l_2=0.2, r_0=(0.0, 0.0, -0.05)):
    """World positions of the attachment point, the elbow and the end effector:
    e_i = Ry(q) [0, 0, -1] in body axes."""
    rot = rotation(*xi[3:6])
    down = np.array([0.0, 0.0, -1.0])
    e_1 = rotation(0.0, xi[6], 0.0) @ down
    e_2 = rotation(0.0, xi[6] + xi[7], 0.0) @ down
    body = np.array([r_0, r_0 + l_1 * e_1, r_0 + l_1 * e_1 + l_2 * e_2])
    return xi[:3] + body @ rot.T


def mpl_axes(p, width=480, height=480, axis_off=False):
    """A matplotlib 3-D axes with the documented view: 2 m box centred on p, elev/azim of
    uam_gym.envs.render, grid every 0.5 m, the figure layout of the frame."""
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.view_init(elev=VIEW_ELEV, azim=VIEW_AZIM)
    ax.set_xlim(p[0] - 1.0, p[0] + 1.0)
    ax.set_ylim(p[1] - 1.0, p[1] + 1.0)
    ax.set_zlim(p[2] - 1.0, p[2] + 1.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MultipleLocator(0.5))
    if axis_off:
        ax.set_axis_off()
    return fig, ax


def mpl_image(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def mpl_pixel(ax, height, point):
    """(column, row) of a world point, by matplotlib's projection and transforms."""
    h = ax.get_proj() @ np.append(point, 1.0)
    x, y = ax.transData.transform((h[0] / h[3], h[1] / h[3]))
    return np.array([x, height - y])


def mpl_frame(xi, path, t):
    """The whole frame drawn by matplotlib (one artist per part, as the frame shows)."""
    p = xi[:3]
    fig, ax = mpl_axes(p)
    rot = rotation(*xi[3:6])
    ax.plot(*path.T, color="#2ca02c", lw=0.9)
    dirs = np.array([[1, 1, 0], [1, -1, 0], [-1, -1, 0], [-1, 1, 0]]) / np.sqrt(2.0)
    theta = np.linspace(0.0, 2.0 * np.pi, 25)
    circle = np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    for d in dirs:
        ax.plot(*(p + np.stack([0 * d, 0.2 * d]) @ rot.T).T, color="#1f3b73", lw=2.5)
    for d in dirs:
        ax.plot(*(p + (0.2 * d + 0.07 * circle) @ rot.T).T, color="#4f81bd", lw=1.2)
    arm = arm_points(xi)
    for seg, colour in ((arm[:2], "#d62728"), (arm[1:], "#ff7f0e")):
        ax.plot(*seg.T, color=colour, lw=3.5, marker="o", ms=3)
    ax.plot(*p[:, None], ls="", marker="o", ms=5, color="k")
    fig.text(0.5, 0.96, f"t = {t:.2f} s", ha="center", va="top", fontsize=10)
    return mpl_image(fig)


def test_frame_matches_matplotlib_drawing_of_the_same_scene():
    """Panes, grid, tick labels, path, vehicle and title as matplotlib's 3-D axes draws
    them: differences only at anti-aliased edges and glyph placement."""
    # A path wholly inside the box (matplotlib does not clip 3-D lines to the axes).
    s = np.linspace(0.0, 1.0, 60)[:, None]
    path = XI[:3] + (s - 0.5) * np.array([1.2, -0.8, 1.5])
    ours = render_frame(XI, None, path, 2.5).astype(int)
    ref = mpl_frame(XI, path, 2.5).astype(int)
    diff = np.abs(ours - ref).sum(axis=2)
    assert np.abs(ours - ref).mean() < 1.5
    assert (diff > 60).mean() < 0.015
    # Sensitivity: the same comparison with the base shifted by 2 cm fails.
    shifted = XI.copy()
    shifted[:3] += 0.02
    other = render_frame(shifted, None, path + 0.0, 2.5).astype(int)
    assert (np.abs(other - ref).sum(axis=2) > 60).mean() > 0.04


@pytest.mark.parametrize(
    "xi",
    [
        [0.3, 0.3, 1.0, 0.1, -0.1, 0.4, -1.2, -0.5],
        [-2.0, 5.0, 12.0, -0.2, 0.15, 2.5, -0.8, 0.9],
        [0.0, 0.0, 0.0, 0.0, 0.0, -2.0, 1.4, 0.2],
    ],
)
def test_link_pixels_sit_at_the_projected_geometry(xi):
    """The second link (orange) of our frame lies where matplotlib projects the elbow and
    the end effector from the forward kinematics, and covers what matplotlib draws."""
    xi = np.array(xi)
    img = render_frame(xi, None, np.empty((0, 3)), 0.0)
    arm = arm_points(xi)
    fig, ax = mpl_axes(xi[:3], axis_off=True)
    ax.plot(*arm[1:].T, color="#ff7f0e", lw=3.5, marker="o", ms=3)
    ref = mpl_image(fig)
    ours, theirs = colour_mask(img, LINK2_RGB), colour_mask(ref, LINK2_RGB)
    assert ours.sum() > 20
    assert np.linalg.norm(centroid(ours) - centroid(theirs)) < 1.5
    # As wide: about as many solid pixels.
    assert abs(int(ours.sum()) - int(theirs.sum())) < 0.15 * theirs.sum()
    rows, cols = np.nonzero(ours)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=1)
    for point in arm[1:]:
        col, row = mpl_pixel(ax, 480, point)
        assert np.min(np.hypot(*(centres - [col, row]).T)) < 1.5
    # Its far end: the orange pixel farthest from the elbow is by the end effector (within
    # the joint marker's radius, 2.8 px, and anti-aliasing), on a link about 22-25 px long.
    elbow, end = mpl_pixel(ax, 480, arm[1]), mpl_pixel(ax, 480, arm[2])
    far = centres[np.argmax(np.hypot(*(centres - elbow).T))]
    assert np.linalg.norm(far - end) < 5.0


def test_frame_changes_with_state_and_time():
    base = render_frame(XI, None, PATH, 1.0)
    for i in range(8):
        xi = XI.copy()
        xi[i] += 0.05
        assert not np.array_equal(render_frame(xi, None, PATH, 1.0), base), i
    later = render_frame(XI, None, PATH, 1.5)
    rows = np.nonzero(np.any(later != base, axis=(1, 2)))[0]
    # Only the title changed.
    assert rows.size and rows.max() < 0.1 * 480


def test_identical_states_give_identical_frames_across_sizes():
    frames = [render_frame(XI, None, PATH, 3.0, width=w, height=h) for w, h in SIZES]
    again = [render_frame(XI, None, PATH, 3.0, width=w, height=h) for w, h in SIZES[::-1]]
    for a, b in zip(frames, again[::-1], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("xi", "params", "t"),
    [
        ([1e300, -1e300, 1e300, 1e10, -1e10, 1e12, 1e8, -1e8], None, 1e300),
        ([1e15, 3.0, -7e12, 0.1, 0.2, 0.3, 0.4, 0.5], None, -5.0),
        ([1.7e308, 1.7e308, -1.7e308, 0.0, 0.0, 0.0, 0.0, 0.0], None, 0.0),
        ([0.0] * 8, {"l_1": 1e9, "l_2": 1e12, "r_0": [1e6, -1e6, 1e6]}, 0.0),
    ],
)
def test_extreme_states_draw_without_error(xi, params, t):
    """Diverged but finite states: the view follows the base, the parts outside the box
    are cut, the grid and labels of axes beyond float resolution are left out."""
    path = np.concatenate([PATH, [[1e308, -1e308, 1e308], [-1e308, 0.0, 0.0]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for w, h in SIZES:
            img = render_frame(np.array(xi), params, path, t, width=w, height=h)
            assert img.shape == (h, w, 3)
            assert img.dtype == np.uint8
    # The base is still drawn, at the centre of the box.
    assert colour_mask(render_frame(np.array(xi), params, path, t), BASE_RGB).sum() > 20


def test_non_finite_params_raise():
    with pytest.raises(ValueError, match="l_1"):
        render_frame(XI, {"l_1": np.inf}, PATH, 0.0)


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("uam_gym/UAMResidual-v0", render_mode="rgb_array", max_episode_steps=50)
    folder = tmp_path / "videos"
    env = RecordVideo(env, str(folder), episode_trigger=lambda _: True, disable_logger=True)
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(8, np.float32))
        steps += 1
        done = terminated or truncated
    env.close()
    assert steps == 50
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1
    from moviepy import VideoFileClip

    with VideoFileClip(str(videos[0])) as clip:
        assert clip.size == [480, 480]
        # 51 frames (the reset one and one per step) at the env's render_fps.
        assert clip.duration == pytest.approx(51 / env.metadata["render_fps"], abs=0.05)
        assert clip.get_frame(0.0).std() > 10.0
