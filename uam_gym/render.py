"""Off-screen 3-D drawing of the aerial manipulator, for ``render_mode="rgb_array"``.

:func:`render_frame` draws, with matplotlib's Agg canvas (no GUI, and without touching the
global backend):

- the base as a cross of four arms with a rotor circle at each tip, in the body frame
  (``R = Rz(psi) Ry(theta) Rx(phi)``, MODEL.md §1);
- the two links of the arm from the attachment point ``r_0``, along
  ``e_1 = Ry(q1) [0, 0, -1]`` and ``e_2 = Ry(q1 + q2) [0, 0, -1]`` in body axes (MODEL.md §2);
- the desired path as a thin line, the base position as a marker;
- axes in metres, in a 2 m box centred on the base, and the time in the title.

One figure is kept per image size and only its artists are updated between calls, so a
frame costs one Agg draw (see ``tests/test_render.py`` for the timing). Not thread-safe
across threads sharing a size: calls for the same size are serialised by a lock.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MultipleLocator

__all__ = ["ARM_LENGTH", "HALF_BOX", "ROTOR_RADIUS", "render_frame"]

#: Length of each of the four base arms drawn, m (drawing only, not a model parameter).
ARM_LENGTH = 0.2
#: Radius of the rotor circles drawn at the arm tips, m.
ROTOR_RADIUS = 0.07
#: Half side of the view box centred on the base, m.
HALF_BOX = 1.0

# Geometric defaults: the paper's bodies (MODEL.md §2); kept here so that drawing does not
# need the compiled core.
_GEOMETRY = {"l_1": 0.2, "l_2": 0.2, "r_0": (0.0, 0.0, -0.05)}

_BASE_COLOUR = "#1f3b73"
_ROTOR_COLOUR = "#4f81bd"
_LINK_COLOURS = ("#d62728", "#ff7f0e")
_PATH_COLOUR = "#2ca02c"
_DPI = 100
_N_CIRCLE = 24
# Rotor circle (closed) in body axes about its hub, and the arm directions ("x" layout).
_THETA = np.linspace(0.0, 2.0 * math.pi, _N_CIRCLE + 1)
_CIRCLE = np.stack([np.cos(_THETA), np.sin(_THETA), np.zeros_like(_THETA)], axis=1)
_ARM_DIRS = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]])
_ARM_DIRS /= np.linalg.norm(_ARM_DIRS, axis=1, keepdims=True)
_NAN3 = np.full((1, 3), np.nan)


def _rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)``, body to world."""
    cx, sx = math.cos(phi), math.sin(phi)
    cy, sy = math.cos(theta), math.sin(theta)
    cz, sz = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


def _geometry(params: Mapping[str, Any] | None) -> tuple[float, float, np.ndarray]:
    p: dict[str, Any] = dict(_GEOMETRY)
    if params:
        p.update({k: params[k] for k in _GEOMETRY if k in params})
    r_0 = np.asarray(p["r_0"], dtype=np.float64)
    if r_0.shape != (3,):
        raise ValueError(f"params['r_0'] must have 3 components, got shape {r_0.shape}")
    return float(p["l_1"]), float(p["l_2"]), r_0


def _polyline(pieces: list[np.ndarray]) -> np.ndarray:
    """Several polylines as one, separated by NaN rows (one artist, one draw call)."""
    out: list[np.ndarray] = []
    for piece in pieces:
        out.extend((piece, _NAN3))
    return np.concatenate(out[:-1])


class _Scene:
    """A cached figure of one size whose artists are updated in place."""

    def __init__(self, width: int, height: int):
        self.lock = threading.Lock()
        self.size = (width, height)
        self.fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_subplot(projection="3d")
        self.fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_box_aspect((1.0, 1.0, 1.0))
        ax.view_init(elev=22.0, azim=-58.0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MultipleLocator(0.5))
        (self.path,) = ax.plot([], [], [], color=_PATH_COLOUR, lw=0.9, label="desired path")
        (self.arms,) = ax.plot([], [], [], color=_BASE_COLOUR, lw=2.5)
        (self.rotors,) = ax.plot([], [], [], color=_ROTOR_COLOUR, lw=1.2)
        (self.link1,) = ax.plot([], [], [], color=_LINK_COLOURS[0], lw=3.5, marker="o", ms=3)
        (self.link2,) = ax.plot([], [], [], color=_LINK_COLOURS[1], lw=3.5, marker="o", ms=3)
        (self.marker,) = ax.plot([], [], [], ls="", marker="o", ms=5, color="k")
        # A figure text, not the axes title, whose placement pass costs a few ms a frame.
        self.title = self.fig.text(0.5, 0.96, "", ha="center", va="top", fontsize=10)
        self.ax = ax

    def draw(
        self,
        xi: np.ndarray,
        geometry: tuple[float, float, np.ndarray],
        reference_path: np.ndarray,
        t: float,
    ) -> np.ndarray:
        l_1, l_2, r_0 = geometry
        p = xi[:3]
        rot = _rotation(xi[3], xi[4], xi[5])
        # Base: arms from the origin to the tips, rotor circles about the tips.
        tips = ARM_LENGTH * _ARM_DIRS
        arms = _polyline([np.stack([np.zeros(3), tip]) for tip in tips])
        rotors = _polyline([tip + ROTOR_RADIUS * _CIRCLE for tip in tips])
        # Arm: r_0 -> elbow -> end effector, in body axes.
        q1, q12 = xi[6], xi[6] + xi[7]
        elbow = r_0 + l_1 * np.array([-math.sin(q1), 0.0, -math.cos(q1)])
        end = elbow + l_2 * np.array([-math.sin(q12), 0.0, -math.cos(q12)])

        def world(body_points: np.ndarray) -> np.ndarray:
            return body_points @ rot.T + p

        _set3(self.arms, world(arms))
        _set3(self.rotors, world(rotors))
        _set3(self.link1, world(np.stack([r_0, elbow])))
        _set3(self.link2, world(np.stack([elbow, end])))
        _set3(self.marker, p[None, :])
        # The path, cut to the view box (3-D axes do not clip lines themselves).
        if reference_path.size:
            inside = np.all(np.abs(reference_path - p) <= HALF_BOX, axis=1)
            path = np.where(inside[:, None], reference_path, np.nan)
        else:
            path = np.empty((0, 3))
        _set3(self.path, path)
        lo, hi = p - HALF_BOX, p + HALF_BOX
        self.ax.set_xlim(lo[0], hi[0])
        self.ax.set_ylim(lo[1], hi[1])
        self.ax.set_zlim(lo[2], hi[2])
        self.title.set_text(f"t = {t:.2f} s")
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        return _fit(rgba[..., :3], self.size)


def _set3(line, pts: np.ndarray) -> None:
    line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])


def _fit(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A ``(height, width, 3)`` uint8 copy, cropped or edge-padded should Agg round the
    canvas size by a pixel."""
    width, height = size
    out = np.ascontiguousarray(rgb[:height, :width], dtype=np.uint8)
    if out.shape[:2] != (height, width):
        out = np.pad(
            out,
            ((0, height - out.shape[0]), (0, width - out.shape[1]), (0, 0)),
            mode="edge",
        )
    return out


_SCENES: dict[tuple[int, int], _Scene] = {}
_SCENES_LOCK = threading.Lock()


def render_frame(
    xi: np.ndarray,
    params: Mapping[str, Any] | None,
    reference_path: np.ndarray,
    t: float,
    width: int = 480,
    height: int = 480,
) -> np.ndarray:
    """Draws the aerial manipulator at state ``xi`` and returns the image.

    Args:
        xi: generalised coordinates ``[x, y, z, phi, theta, psi, q1, q2]`` (m, rad), shape (8,).
        params: body parameters; only ``l_1``, ``l_2`` and ``r_0`` are used, missing ones take
            the paper's values. ``None`` for the paper's bodies.
        reference_path: desired base positions, shape ``(N, 3)`` (m); ``N = 0`` draws none.
        t: time shown in the title, s.
        width, height: image size in pixels.

    Returns:
        An RGB image, shape ``(height, width, 3)``, dtype ``uint8`` (a new array).
    """
    xi = np.asarray(xi, dtype=np.float64)
    if xi.shape != (8,):
        raise ValueError(f"xi must have shape (8,), got {xi.shape}")
    if not np.all(np.isfinite(xi)):
        raise ValueError("xi must be finite")
    path = np.asarray(reference_path, dtype=np.float64)
    if path.size == 0:
        path = np.empty((0, 3))
    elif path.ndim != 2 or path.shape[1] != 3:
        raise ValueError(f"reference_path must have shape (N, 3), got {path.shape}")
    width, height = int(width), int(height)
    if width < 16 or height < 16:
        raise ValueError(f"image size must be at least 16x16 pixels, got {width}x{height}")
    geometry = _geometry(params)
    with _SCENES_LOCK:
        scene = _SCENES.get((width, height))
        if scene is None:
            scene = _SCENES[(width, height)] = _Scene(width, height)
    with scene.lock:
        return scene.draw(xi, geometry, path, float(t))
