"""Off-screen 3-D drawing of the aerial manipulator, for ``render_mode="rgb_array"``.

:func:`render_frame` draws, in a 2 m box centred on the base (a fixed perspective view,
``elev = 22°``, ``azim = -58°``):

- the base as a cross of four arms with a rotor circle at each tip, in the body frame
  (``R = Rz(psi) Ry(theta) Rx(phi)``, MODEL.md §1);
- the two links of the arm from the attachment point ``r_0``, along
  ``e_1 = Ry(q1) [0, 0, -1]`` and ``e_2 = Ry(q1 + q2) [0, 0, -1]`` in body axes (MODEL.md §2);
- the desired path as a thin line, the base position as a marker;
- grid lines every 0.5 m with their values (m), and the time in the title.

Speed: matplotlib draws only what never changes (the panes, the box edges, the axis labels),
once per image size. Because the box follows the base, everything that moves is fixed in
box coordinates ``x - p``, so one projection matrix (matplotlib's own, read from that figure)
serves every frame, and the lines, discs and text are rasterised with numpy, anti-aliased by
their distance to each pixel centre, into a copy of that background (about 1 ms a frame at
480x480 against about 20 ms for a full matplotlib draw; ``python -m uam_gym.render --bench``).
Everything drawn is first clipped to the box, so no state, however far out, can put a
primitive off the image or behind the camera. Calls for one image size are serialised by a
lock.
"""

from __future__ import annotations

import argparse
import math
import statistics
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "ARM_LENGTH",
    "HALF_BOX",
    "ROTOR_RADIUS",
    "VIEW_AZIM",
    "VIEW_ELEV",
    "bench",
    "figure_layout",
    "render_frame",
]

#: Length of each of the four base arms drawn, m (drawing only, not a model parameter).
ARM_LENGTH = 0.2
#: Radius of the rotor circles drawn at the arm tips, m.
ROTOR_RADIUS = 0.07
#: Half side of the view box centred on the base, m.
HALF_BOX = 1.0
#: View angles of the 3-D axes, degrees (matplotlib's ``view_init``).
VIEW_ELEV = 22.0
VIEW_AZIM = -58.0

# Geometric defaults: the paper's bodies (MODEL.md §2); kept here so that drawing does not
# need the compiled core.
_GEOMETRY = {"l_1": 0.2, "l_2": 0.2, "r_0": (0.0, 0.0, -0.05)}

_BASE_COLOUR = "#1f3b73"
_ROTOR_COLOUR = "#4f81bd"
_LINK_COLOURS = ("#d62728", "#ff7f0e")
_PATH_COLOUR = "#2ca02c"
_GRID_COLOUR = "#b0b0b0"
_TEXT_COLOUR = "#000000"
_DPI = 100
_PX_PER_PT = _DPI / 72.0
_FONT_SIZE = 10.0
_GRID_STEP = 0.5
_N_CIRCLE = 24
# Rotor circle (closed) in body axes about its hub, and the arm directions ("x" layout).
_THETA = np.linspace(0.0, 2.0 * math.pi, _N_CIRCLE + 1)
_CIRCLE = np.stack([np.cos(_THETA), np.sin(_THETA), np.zeros_like(_THETA)], axis=1)
_ARM_DIRS = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]])
_ARM_DIRS /= np.linalg.norm(_ARM_DIRS, axis=1, keepdims=True)
_TIPS = ARM_LENGTH * _ARM_DIRS
# Body-frame segments of the base: four arms, then the rotor circles (start, end points).
_ARM_SEGS = (np.zeros((4, 3)), _TIPS)
_ROTOR_PTS = _TIPS[:, None, :] + ROTOR_RADIUS * _CIRCLE[None, :, :]
_ROTOR_SEGS = (_ROTOR_PTS[:, :-1].reshape(-1, 3), _ROTOR_PTS[:, 1:].reshape(-1, 3))
# Widths in pixels (matplotlib's points at _DPI) and disc radii of the markers: a marker of
# size ms with a 1-pt edge reaches ms/2 + 0.5 pt from its centre.
_W_PATH, _W_ARMS, _W_ROTORS, _W_LINKS, _W_GRID, _W_TICK = (
    w * _PX_PER_PT for w in (0.9, 2.5, 1.2, 3.5, 0.8, 0.8)
)
_R_JOINT = (1.5 + 0.5) * _PX_PER_PT
_R_MARKER = (2.5 + 0.5) * _PX_PER_PT


def _rgb(colour: str) -> np.ndarray:
    return np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)], dtype=np.float32)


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
    l_1, l_2 = float(p["l_1"]), float(p["l_2"])
    if not (math.isfinite(l_1) and math.isfinite(l_2) and np.all(np.isfinite(r_0))):
        raise ValueError("params['l_1'], params['l_2'] and params['r_0'] must be finite")
    return l_1, l_2, r_0


# --- rasterisation: every primitive gives (flat pixel index, coverage in [0, 1]) ---------


def _segments(a, b, half_w, group, reach, shape):
    """Coverage of anti-aliased lines ``a[i] -> b[i]`` (pixel coordinates (N, 2), half
    widths (N,) in px, group labels (N,)): one step per pixel along the major axis of each
    line, visiting the ``2 reach + 1`` pixels across it (:func:`_reach`). ``reach = 1``
    (lines up to ``_THIN`` px wide) takes the overlap of the line's extent across the step
    with each pixel, wider reaches the distance of the pixel centre to the line.
    Returns (flat pixel index, coverage, group) per covered pixel; a pixel may repeat."""
    height, width = shape
    # Pixel centres at integer coordinates; (u, v) = (major, minor) axis of each line.
    x0, y0, x1, y1 = a[:, 0] - 0.5, a[:, 1] - 0.5, b[:, 0] - 0.5, b[:, 1] - 0.5
    xm = np.abs(x1 - x0) >= np.abs(y1 - y0)
    u0, v0 = np.where(xm, x0, y0), np.where(xm, y0, x0)
    du, dv = np.where(xm, x1, y1) - u0, np.where(xm, y1, x1) - v0
    slope = np.divide(dv, du, out=np.zeros_like(du), where=du != 0.0)
    sec = np.sqrt(1.0 + slope * slope)
    n_u, n_v = np.where(xm, width, height), np.where(xm, height, width)
    lo = np.maximum(np.floor(np.minimum(u0, u0 + du) + 0.5), 0.0)
    hi = np.minimum(np.floor(np.maximum(u0, u0 + du) + 0.5), n_u - 1)
    n = np.maximum(hi - lo + 1.0, 0.0).astype(np.int64)
    s = np.repeat(np.arange(len(n)), n)
    u = np.arange(len(s)) - np.repeat(np.cumsum(n) - n - lo, n)
    v = v0[s] + (u - u0[s]) * slope[s]
    minor = np.floor(v + 0.5)[:, None] + np.arange(-reach, reach + 1)
    off = (minor - v[:, None]).astype(np.float32)
    if reach == 1:
        h = (half_w * sec).astype(np.float32)[s][:, None]
        cov = np.minimum(off + 0.5, h) - np.maximum(off - 0.5, -h)
    else:
        cos = (1.0 / sec).astype(np.float32)[s][:, None]
        cov = (half_w.astype(np.float32) + 0.5)[s][:, None] - np.abs(off) * cos
    ok = (cov > 0.0) & (minor >= 0.0) & (minor < n_v[s][:, None])
    major = np.broadcast_to(u[:, None], minor.shape)
    idx = np.where(xm[s][:, None], minor * width + major, major * width + minor)
    grp = np.broadcast_to(group[s][:, None], minor.shape)
    return idx[ok].astype(np.int64), np.minimum(cov[ok], 1.0), grp[ok]


def _reach(width: float) -> int:
    """Pixels to visit either side of the step for lines up to ``width`` px wide: those
    within ``width / 2 + 0.5`` of a line at up to 45 degrees, from the nearest row."""
    return math.floor((0.5 * width + 0.5) * math.sqrt(2.0) + 0.5)


def _discs(centres, radius, group, shape):
    """Coverage of anti-aliased filled discs (pixel coordinates (N, 2), radii (N,) in px,
    group labels (N,)). Returns (flat pixel index, coverage, group) per covered pixel."""
    height, width = shape
    reach = math.ceil(float(radius.max()) + 0.5)
    off = np.arange(-reach, reach + 1)
    x, y = centres[:, 0] - 0.5, centres[:, 1] - 0.5
    cols = np.floor(x + 0.5).astype(np.int64)[:, None, None] + off[None, None, :]
    rows = np.floor(y + 0.5).astype(np.int64)[:, None, None] + off[None, :, None]
    dist = np.hypot(cols - x[:, None, None], rows - y[:, None, None])
    cov = (radius + 0.5)[:, None, None] - dist
    ok = (cov > 0.0) & (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    rows, cols, grp = np.broadcast_arrays(rows, cols, group[:, None, None])
    return rows[ok] * width + cols[ok], np.minimum(cov[ok], 1.0).astype(np.float32), grp[ok]


def _clip_to_box(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts inside ``[-HALF_BOX, HALF_BOX]^3`` of the segments ``a[i] -> b[i]``
    (Liang-Barsky), and the indices of the segments kept; segments with a non-finite end
    or wholly outside are dropped."""
    d = b - a
    # Per segment, the six slab conditions p t <= q.
    p = np.concatenate([-d, d], axis=1)
    q = np.concatenate([a + HALF_BOX, HALF_BOX - a], axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = q / p
    t0 = np.max(np.where(p < 0, r, 0.0), axis=1, initial=0.0)
    t1 = np.min(np.where(p > 0, r, 1.0), axis=1, initial=1.0)
    parallel_out = np.any((p == 0) & (q < 0), axis=1)
    finite = np.all(np.isfinite(d), axis=1)
    keep = np.flatnonzero(finite & ~parallel_out & (t0 <= t1))
    a, d, t0, t1 = a[keep], d[keep], t0[keep, None], t1[keep, None]
    return a + t0 * d, a + t1 * d, keep


# --- text: glyphs rendered once by matplotlib, then placed by their advances -------------


class _Font:
    """Alpha bitmaps of strings at ``_FONT_SIZE`` pt, composed from single glyphs that
    matplotlib's Agg canvas draws on first use (no kerning between glyphs; digits have
    none). Strings are cached (cleared past a bound)."""

    _CELL = 40
    _MAX_STRINGS = 2048

    def __init__(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self._lock = threading.Lock()
        self._glyphs: dict[str, tuple[np.ndarray, int, int, float]] = {}
        self._strings: dict[str, tuple[np.ndarray, int, int, float]] = {}
        cell = self._CELL
        self._fig = Figure(figsize=(cell / _DPI, cell / _DPI), dpi=_DPI)
        self._canvas = FigureCanvasAgg(self._fig)
        self._text = self._fig.text(
            0.25, 0.4, "", fontsize=_FONT_SIZE, color="k", ha="left", va="baseline"
        )
        # Pen position (column, baseline row) in the cell image.
        self._pen = (round(cell * 0.25), round(cell * 0.6))
        h, d = self._extent("lp")[1:]
        #: Distance from the top of a line of text to its baseline, px (matplotlib's layout).
        self.ascent = h - d
        #: Height of a line of text, px.
        self.height = h

    def _extent(self, s: str) -> tuple[float, float, float]:
        from matplotlib.font_manager import FontProperties

        renderer = self._canvas.get_renderer()
        prop = FontProperties(size=_FONT_SIZE)
        return renderer.get_text_width_height_descent(s, prop, ismath=False)

    def _glyph(self, ch: str) -> tuple[np.ndarray, int, int, float]:
        """(alpha, left, top, advance): ink bitmap, its offset from the pen and baseline."""
        got = self._glyphs.get(ch)
        if got is None:
            self._text.set_text(ch)
            self._canvas.draw()
            alpha = 1.0 - np.asarray(self._canvas.buffer_rgba())[..., 0] / 255.0
            rows, cols = np.nonzero(alpha)
            if rows.size == 0:
                rows = cols = np.array([0])
            r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
            # The advance, kerning included, is what a second copy adds to the width.
            advance = self._extent(ch * 2)[0] - self._extent(ch)[0]
            got = (alpha[r0:r1, c0:c1], c0 - self._pen[0], r0 - self._pen[1], advance)
            self._glyphs[ch] = got
        return got

    def string(self, s: str) -> tuple[np.ndarray, int, int, float]:
        """(alpha, left, top, advance) of a whole string, as for a glyph."""
        with self._lock:
            got = self._strings.get(s)
            if got is None:
                glyphs = [self._glyph(ch) for ch in s] or [self._glyph(" ")]
                pens, pen = [], 0.0
                for g in glyphs:
                    pens.append(round(pen))
                    pen += g[3]
                lefts = [p + g[1] for p, g in zip(pens, glyphs, strict=True)]
                tops = [g[2] for g in glyphs]
                left, top = min(lefts), min(tops)
                right = max(x + g[0].shape[1] for x, g in zip(lefts, glyphs, strict=True))
                bottom = max(t + g[0].shape[0] for t, g in zip(tops, glyphs, strict=True))
                alpha = np.zeros((bottom - top, right - left))
                for x, g in zip(lefts, glyphs, strict=True):
                    h, w = g[0].shape
                    block = alpha[g[2] - top : g[2] - top + h, x - left : x - left + w]
                    np.maximum(block, g[0], out=block)
                if len(self._strings) >= self._MAX_STRINGS:
                    self._strings.clear()
                # Stored as the fraction of the background kept, ready to multiply.
                keep = (1.0 - alpha)[:, :, None].astype(np.float32)
                got = self._strings[s] = (keep, left, top, pen)
            return got

    def draw(self, img: np.ndarray, s: str, x: float, y: float, ha: str, va: str) -> None:
        """Blends ``s`` in black into ``img`` with its anchor at pixel ``(x, y)``
        (matplotlib's ``ha`` in left/center/right, ``va`` in top/center/bottom/baseline)."""
        keep, left, top, width = self.string(s)
        pen = x - {"left": 0.0, "center": 0.5, "right": 1.0}[ha] * width
        line_top = y - {"top": 0.0, "center": 0.5, "bottom": 1.0, "baseline": 0.0}[va] * (
            self.height
        )
        baseline = y if va == "baseline" else line_top + self.ascent
        row0, col0 = round(baseline) + top, round(pen) + left
        height, w_img = img.shape[:2]
        r0, c0 = max(row0, 0), max(col0, 0)
        r1, c1 = min(row0 + keep.shape[0], height), min(col0 + keep.shape[1], w_img)
        if r0 < r1 and c0 < c1:
            region = img[r0:r1, c0:c1]
            k = keep[r0 - row0 : r1 - row0, c0 - col0 : c1 - col0]
            region[...] = region * k + 0.5


_FONT: _Font | None = None
_FONT_LOCK = threading.Lock()


def _font() -> _Font:
    global _FONT
    with _FONT_LOCK:
        if _FONT is None:
            _FONT = _Font()
        return _FONT


# --- the scene -------------------------------------------------------------------------


def figure_layout(width: int, height: int):
    """The matplotlib figure and 3-D axes whose view :func:`render_frame` reproduces, with
    limits ``[-HALF_BOX, HALF_BOX]`` on every axis (box coordinates ``x - p``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.view_init(elev=VIEW_ELEV, azim=VIEW_AZIM)
    ax.set_xlim(-HALF_BOX, HALF_BOX)
    ax.set_ylim(-HALF_BOX, HALF_BOX)
    ax.set_zlim(-HALF_BOX, HALF_BOX)
    return fig, ax


def _unproject(m: np.ndarray, xy: np.ndarray, k: int) -> np.ndarray:
    """The 3-D point with component ``k`` zero that ``m`` projects to 2-D point ``xy``."""
    free = [i for i in range(3) if i != k]
    rows = np.array([m[0] - xy[0] * m[3], m[1] - xy[1] * m[3]])
    sol = np.linalg.solve(rows[:, free], -rows[:, 3])
    out = np.zeros(3)
    out[free] = sol
    return out


# Drawing order (matplotlib's: axes, then the lines in the order they were added), with
# colour and width (px) of lines or radius (px) of discs.
# A link and its joint markers share a group: same colour, drawn one after the other.
_GRID, _TICKS, _PATH, _ARMS, _ROTORS, _LINK1, _LINK2, _MARKER = range(8)
_COLOURS = np.array(
    [
        _rgb(c)
        for c in (
            _GRID_COLOUR,
            _TEXT_COLOUR,
            _PATH_COLOUR,
            _BASE_COLOUR,
            _ROTOR_COLOUR,
            _LINK_COLOURS[0],
            _LINK_COLOURS[1],
            _TEXT_COLOUR,
        )
    ]
)
_SIZES = np.array([_W_GRID, _W_TICK, _W_PATH, _W_ARMS, _W_ROTORS, _W_LINKS, _W_LINKS, 0.0])
_RADII = np.array([0.0, 0.0, 0.0, 0.0, 0.0, _R_JOINT, _R_JOINT, _R_MARKER])
# Lines up to this width go through the narrow (cheaper) rasteriser pass.
# The narrow pass visits 3 pixels per step, enough for the vertical extent (width times sec
# <= 1.41) of lines up to 1.7 px; wider ones up to 45 degrees lose a sliver of their edges.
_THIN = 1.7
_REACH_THICK = _reach(max(_W_ARMS, _W_LINKS))


class _Scene:
    """The static background of one image size and the projection of box coordinates."""

    def __init__(self, width: int, height: int):
        self.lock = threading.Lock()
        self.size = (width, height)
        self.shape = (height, width)
        fig, ax = figure_layout(width, height)
        # Read the tick geometry matplotlib would draw: for each axis, a tick at 0 gives the
        # label anchor and the tick line in box coordinates; mplot3d shifts both along the
        # axis for other values.
        axes = (ax.xaxis, ax.yaxis, ax.zaxis)
        for axis in axes:
            axis.set_ticks([0.0])
        fig.canvas.draw()
        m = ax.get_proj()
        self._m = m
        self._aff = ax.transData.get_affine().get_matrix()
        self.ticks = []
        for k, axis in enumerate(axes):
            tick = axis.get_major_ticks()[0]
            tx, ty = tick.tick1line.get_data()
            line = np.array([_unproject(m, np.array([tx[i], ty[i]]), k) for i in range(2)])
            label = tick.label1
            anchor = _unproject(m, np.asarray(label.get_position(), dtype=float), k)
            self.ticks.append((anchor, line, label.get_ha(), label.get_va()))
        # mplot3d's grid line of axis k at value v runs over the two visible (far) panes
        # that contain axis k: from the edge of the pane across axis k-2, to the corner
        # where the three far panes meet, to the edge across axis k-1.
        ce, se = math.cos(math.radians(VIEW_ELEV)), math.sin(math.radians(VIEW_ELEV))
        eye = np.array(
            [ce * math.cos(math.radians(VIEW_AZIM)), ce * math.sin(math.radians(VIEW_AZIM)), se]
        )
        self._corner = np.where(eye < 0.0, HALF_BOX, -HALF_BOX)
        # The background: matplotlib's panes, box edges and axis labels, without ticks.
        for axis in axes:
            axis.set_ticks([])
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        self.background = _fit(rgba[..., :3], self.size)
        self._cov = np.zeros(width * height, dtype=np.float32)

    def project(self, pts: np.ndarray) -> np.ndarray:
        """Box coordinates (N, 3) -> pixel coordinates (N, 2): column and row, with the
        centre of pixel ``[r, c]`` at ``(c + 0.5, r + 0.5)``."""
        h = pts @ self._m[:, :3].T + self._m[:, 3]
        xy = h[:, :2] / h[:, 3:4]
        disp = xy @ self._aff[:2, :2].T + self._aff[:2, 2]
        disp[:, 1] = self.shape[0] - disp[:, 1]
        return disp

    def _grid(self, p: np.ndarray):
        """Grid segments and tick segments (box coordinates) and tick labels
        ``(text, anchor, ha, va)`` for the base at ``p``."""
        starts, ends, ticks, labels = [], [], [], []
        for k in range(3):
            # Multiples of the step inside [p - h, p + h]; far out (|p| > 1e12) the step is
            # below float resolution, and the grid of that axis is left out.
            if abs(p[k]) > 1e12:
                continue
            first = math.ceil((p[k] - HALF_BOX) / _GRID_STEP)
            last = math.floor((p[k] + HALF_BOX) / _GRID_STEP)
            values = np.arange(first, last + 1) * _GRID_STEP
            rel = values - p[k]
            corner = np.tile(self._corner, (len(rel), 1))
            corner[:, k] = rel
            for j in (k - 2, k - 1):
                edge = corner.copy()
                edge[:, j] = -self._corner[j]
                starts.append(edge)
                ends.append(corner)
            anchor, line, ha, va = self.ticks[k]
            shift = np.zeros((len(rel), 3))
            shift[:, k] = rel
            ticks.append(line[None, :, :] + shift[:, None, :])
            labels.extend(
                (_tick_label(v), anchor + s, ha, va) for v, s in zip(values, shift, strict=True)
            )
        if not starts:
            return np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 2, 3)), labels
        return np.concatenate(starts), np.concatenate(ends), np.concatenate(ticks), labels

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
        # Arm: r_0 -> elbow -> end effector, in body axes.
        q1, q12 = xi[6], xi[6] + xi[7]
        elbow = r_0 + l_1 * np.array([-math.sin(q1), 0.0, -math.cos(q1)])
        end = elbow + l_2 * np.array([-math.sin(q12), 0.0, -math.cos(q12)])
        arm = np.stack([r_0, elbow, end]) @ rot.T
        grid_a, grid_b, tick_ends, labels = self._grid(p)
        path = reference_path - p
        # Every line in box coordinates (the box is centred on the base), with its group.
        parts = [
            (_GRID, grid_a, grid_b),
            (_PATH, path[:-1], path[1:]),
            (_ARMS, _ARM_SEGS[0] @ rot.T, _ARM_SEGS[1] @ rot.T),
            (_ROTORS, _ROTOR_SEGS[0] @ rot.T, _ROTOR_SEGS[1] @ rot.T),
            (_LINK1, arm[:1], arm[1:2]),
            (_LINK2, arm[1:2], arm[2:]),
        ]
        a = np.concatenate([q[1] for q in parts])
        b = np.concatenate([q[2] for q in parts])
        group = np.repeat([q[0] for q in parts], [len(q[1]) for q in parts])
        a, b, kept = _clip_to_box(a, b)
        group = group[kept]
        # Tick lines stick out of the box: not clipped (fixed, finite, before the camera).
        a = np.concatenate([a, tick_ends[:, 0]])
        b = np.concatenate([b, tick_ends[:, 1]])
        group = np.concatenate([group, np.full(len(tick_ends), _TICKS)])
        dots = np.concatenate([arm[:2], arm[1:], np.zeros((1, 3))])
        dot_group = np.array([_LINK1, _LINK1, _LINK2, _LINK2, _MARKER])
        inside = np.all(np.abs(dots) <= HALF_BOX, axis=1)
        dots, dot_group = dots[inside], dot_group[inside]
        pix = self.project(np.concatenate([a, b, dots]))
        n = len(a)
        pa, pb, pd = pix[:n], pix[n : 2 * n], pix[2 * n :]
        # Coverage of every primitive, then blended group by group in drawing order.
        half = 0.5 * _SIZES[group]
        idx, cov, grp = [], [], []
        for thin, reach in ((True, 1), (False, _REACH_THICK)):
            sel = (half <= 0.5 * _THIN) == thin
            i, c, g = _segments(pa[sel], pb[sel], half[sel], group[sel], reach, self.shape)
            idx.append(i)
            cov.append(c)
            grp.append(g)
        if len(pd):
            i, c, g = _discs(pd, _RADII[dot_group], dot_group, self.shape)
            idx.append(i)
            cov.append(c)
            grp.append(g)
        idx, grp = np.concatenate(idx), np.concatenate(grp)
        # float32 like the buffer: ufunc.at is only fast for matching types.
        cov = np.concatenate(cov).astype(np.float32, copy=False)
        order = np.argsort(grp, kind="stable")
        idx, cov = idx[order], cov[order]
        bounds = np.searchsorted(grp[order], np.arange(len(_COLOURS) + 1))
        img = self.background.copy()
        flat = img.reshape(-1, 3)
        font = _font()
        for g in range(len(_COLOURS)):
            i, c = idx[bounds[g] : bounds[g + 1]], cov[bounds[g] : bounds[g + 1]]
            if i.size:
                # The strongest coverage of a pixel wins, so overlaps do not darken joints;
                # repeated indices then write the same value (all read before the write).
                np.maximum.at(self._cov, i, c)
                alpha = self._cov[i][:, None]
                src = flat[i]
                flat[i] = src + (_COLOURS[g] - src) * alpha + 0.5
                self._cov[i] = 0.0
            if g == _TICKS and labels:
                anchors = self.project(np.array([lab[1] for lab in labels]))
                for (text, _, ha, va), (x, y) in zip(labels, anchors, strict=True):
                    font.draw(img, text, x, y, ha, va)
        font.draw(img, f"t = {t:.2f} s", 0.5 * self.size[0], 0.04 * self.size[1], "center",
                  "top")
        return img


def _tick_label(v: float) -> str:
    """matplotlib's look: one decimal, a real minus sign, no negative zero."""
    text = f"{v + 0.0:.1f}" if abs(v) < 1e6 else f"{v:.3g}"
    return text.replace("-", "\u2212")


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
            Only its part inside the view box is drawn.
        t: time shown in the title, s.
        width, height: image size in pixels.

    Returns:
        An RGB image, shape ``(height, width, 3)``, dtype ``uint8`` (a new array); the same
        arguments give the same image.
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


def bench(
    frames: int = 200,
    env_id: str = "uam_gym/UAMResidual-v0",
    seed: int = 0,
    save: str | None = None,
) -> float:
    """Median wall time of ``env.render()``, ms per frame, over ``frames`` steps of a real
    episode (zero action) after one warm-up frame; ``save`` writes the last frame as PNG."""
    import gymnasium as gym

    import uam_gym  # noqa: F401  (registers the ids)

    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    env.render()
    times = []
    img = None
    for _ in range(frames):
        env.step(action)
        t0 = time.perf_counter()
        img = env.render()
        times.append(time.perf_counter() - t0)
    env.close()
    if save is not None and img is not None:
        import matplotlib.image

        matplotlib.image.imsave(save, img)
    return 1e3 * statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uam_gym.render", description=__doc__)
    parser.add_argument("--bench", action="store_true", help="time env.render()")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--env-id", default="uam_gym/UAMResidual-v0")
    parser.add_argument("--save", default=None, help="write the last frame to this PNG")
    args = parser.parse_args(argv)
    if not args.bench:
        parser.print_help()
        return 0
    ms = bench(args.frames, args.env_id, save=args.save)
    print(f"render: median {ms:.2f} ms/frame over {args.frames} frames of {args.env_id}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
