"""Off-screen 3-D drawing of the aerial manipulator, for ``render_mode="rgb_array"``.

:func:`render_frame` draws, in a 2 m box centred on the base (a fixed perspective view,
``elev = 22°``, ``azim = -58°``):

- the base as a cross of four arms with a rotor circle at each tip, in the body frame
  (``R = Rz(psi) Ry(theta) Rx(phi)``, docs/model.md §1);
- the two links of the arm from the attachment point ``r_0``, along
  ``e_1 = Ry(q1) [0, 0, -1]`` and ``e_2 = Ry(q1 + q2) [0, 0, -1]`` in body axes (docs/model.md §2);
- the desired path as a thin line, the base position as a marker;
- grid lines every 0.5 m with their values (m), and the time in the title.

Speed: matplotlib draws only what never changes (the panes, the box edges, the axis labels),
once per image size. Because the box follows the base, everything that moves is fixed in
box coordinates ``x - p``, so one projection matrix (matplotlib's own, read from that figure)
serves every frame. The lines, discs and text (glyphs drawn once by matplotlib) are
rasterised with numpy into a copy of that background, anti-aliased by their coverage of
each pixel: about 2 ms a frame at 480x480 where a full matplotlib draw took about 22 ms
(``uam-gym bench-render``). The path and the arm are clipped to the box, so no
state, however far out, can put a primitive off the image or behind the camera; far out
(``|p| > 1e12`` m) the grid and tick labels of that axis are left out. Same arguments, same
image. Calls for one image size are serialised by a lock.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = [
    "ARM_LENGTH",
    "HALF_BOX",
    "ROTOR_RADIUS",
    "VIEW_AZIM",
    "VIEW_ELEV",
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

# Geometric defaults: the paper's bodies (docs/model.md §2); kept here so that drawing does not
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


# --- rasterisation: every primitive gives (flat pixel index, coverage in [0, 1], group) ---
# Per-pixel arrays are built flat with ``repeat``: broadcasting is slower at these sizes.


def _segments(a, b, half_w, group, shape):
    """Coverage of anti-aliased lines ``a[i] -> b[i]`` (pixel coordinates (N, 2), half
    widths (N,) in px, at least 0.5, group labels (N,)). One step per pixel along the major
    axis of each line (ends extended by ``half_w``: matplotlib's projecting caps); in a
    step, a pixel is covered by the overlap of the line's extent across the step,
    ``h = half_w * sec`` either side of its centre, with the pixel (a box filter), which
    for ``h >= 0.5`` is ``min(1, h + 0.5 - |offset of the pixel centre|)``.
    Returns (flat pixel index, coverage, group) per covered pixel; a pixel may repeat."""
    height, width = shape
    # matplotlib's "projecting" caps: each end extended by half the width.
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    ext = d * np.divide(half_w, length, out=np.zeros_like(length), where=length > 0)[:, None]
    a, b = a - ext, b + ext
    # Pixel centres at integer coordinates; (u, v) = (major, minor) axis of each line.
    x0, y0, x1, y1 = a[:, 0] - 0.5, a[:, 1] - 0.5, b[:, 0] - 0.5, b[:, 1] - 0.5
    xm = np.abs(x1 - x0) >= np.abs(y1 - y0)
    u0, v0 = np.where(xm, x0, y0), np.where(xm, y0, x0)
    du, dv = np.where(xm, x1, y1) - u0, np.where(xm, y1, x1) - v0
    slope = np.divide(dv, du, out=np.zeros_like(du), where=du != 0.0)
    h = half_w * np.sqrt(1.0 + slope * slope)
    n_u, n_v = np.where(xm, width, height), np.where(xm, height, width)
    lo = np.maximum(np.floor(np.minimum(u0, u0 + du) + 0.5), 0.0)
    hi = np.minimum(np.floor(np.maximum(u0, u0 + du) + 0.5), n_u - 1)
    n = np.maximum(hi - lo + 1.0, 0.0).astype(np.intp)
    # Pixels within h + 0.5 of the centre line: up to `reach` either side of the nearest.
    reach = np.floor(h + 1.0).astype(np.intp)
    k = 2 * reach + 1
    nk = n * k
    # Strides of the minor and the major axis in the flat image.
    s_v = np.where(xm, width, 1)
    s_u = width + 1 - s_v
    # Per step: major coordinate u, the centre line's minor coordinate v, nearest pixel vr.
    u = np.arange(int(n.sum()), dtype=np.float64) - np.repeat(np.cumsum(n) - n - lo, n)
    v = np.repeat(v0 - u0 * slope, n) + u * np.repeat(slope, n)
    vr = np.floor(v + 0.5)
    k_step = np.repeat(k, n)
    # Per pixel visited (k_step per step): its offset o from vr, -reach..reach.
    first = np.cumsum(k_step) - k_step
    o = np.arange(int(k_step.sum()), dtype=np.float32)
    o -= np.repeat((first + k_step // 2).astype(np.float32), k_step)
    cov = np.repeat((h + 0.5).astype(np.float32), nk)
    cov -= np.abs(o + np.repeat((vr - v).astype(np.float32), k_step))
    ok = cov > 0.0
    r_step = np.repeat(reach, n)
    if np.any(vr - r_step < 0) or np.any(vr + r_step >= np.repeat(n_v, n)):
        minor = o + np.repeat(vr, k_step)
        ok &= (minor >= 0.0) & (minor < np.repeat(n_v, nk))
    base = u * np.repeat(s_u, n) + vr * np.repeat(s_v, n)
    idx = np.repeat(base, k_step) + o * np.repeat(s_v, nk)
    return idx[ok].astype(np.intp), np.minimum(cov[ok], 1.0), np.repeat(group, nk)[ok]


def _discs(centres, radius, group, shape):
    """Coverage of anti-aliased filled discs (pixel coordinates (N, 2), radii (N,) in px,
    group labels (N,)). Returns (flat pixel index, coverage, group) per covered pixel."""
    height, width = shape
    reach = math.ceil(float(radius.max()) + 0.5)
    off = np.arange(-reach, reach + 1)
    x, y = centres[:, 0] - 0.5, centres[:, 1] - 0.5
    cols = np.floor(x + 0.5).astype(np.intp)[:, None, None] + off[None, None, :]
    rows = np.floor(y + 0.5).astype(np.intp)[:, None, None] + off[None, :, None]
    dist = np.hypot(cols - x[:, None, None], rows - y[:, None, None])
    cov = (radius + 0.5)[:, None, None] - dist
    ok = (cov > 0.0) & (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    rows, cols, grp = np.broadcast_arrays(rows, cols, group[:, None, None])
    return rows[ok] * width + cols[ok], np.minimum(cov[ok], 1.0).astype(np.float32), grp[ok]


def _clip_to_box(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts inside ``[-HALF_BOX, HALF_BOX]^3`` of the segments ``a[i] -> b[i]``
    (Liang-Barsky), and the indices of the segments kept; segments with a non-finite end
    or wholly outside are dropped."""
    # Far-out paths may overflow to inf or nan here: such segments are dropped below.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d = b - a
        # Per segment, the six slab conditions p t <= q.
        p = np.concatenate([-d, d], axis=1)
        q = np.concatenate([a + HALF_BOX, HALF_BOX - a], axis=1)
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
    """Glyphs at ``_FONT_SIZE`` pt, drawn by matplotlib's Agg canvas on first use and kept
    as their inked pixels; strings are laid out by the glyph advances (no kerning between
    glyphs; digits have none)."""

    _CELL = 40

    def __init__(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self._lock = threading.Lock()
        # Per character: rows and columns of the inked pixels from the pen on the baseline,
        # their coverage, and the advance (px).
        self._glyphs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
        self._strings: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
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

    def _glyph(self, ch: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        got = self._glyphs.get(ch)
        if got is None:
            self._text.set_text(ch)
            self._canvas.draw()
            alpha = 1.0 - np.asarray(self._canvas.buffer_rgba())[..., 0] / 255.0
            rows, cols = np.nonzero(alpha > 0.0)
            # The advance, kerning included, is what a second copy adds to the width.
            advance = self._extent(ch * 2)[0] - self._extent(ch)[0]
            got = (
                rows - self._pen[1],
                cols - self._pen[0],
                alpha[rows, cols].astype(np.float32),
                advance,
            )
            self._glyphs[ch] = got
        return got

    def _string(self, text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(rows, columns, coverage, width) of a string's inked pixels from the pen on the
        baseline, glyphs placed at whole pixels; cached (cleared past a bound)."""
        got = self._strings.get(text)
        if got is None:
            line = [self._glyph(ch) for ch in text]
            pens = np.round(np.cumsum([0.0] + [g[3] for g in line[:-1]])).astype(np.intp)
            counts = [len(g[0]) for g in line]
            got = (
                np.concatenate([g[0] for g in line] + [np.empty(0, np.intp)]),
                np.concatenate([g[1] for g in line] + [np.empty(0, np.intp)])
                + np.repeat(pens[: len(line)], counts),
                np.concatenate([g[2] for g in line] + [np.empty(0, np.float32)]),
                sum(g[3] for g in line),
            )
            if len(self._strings) >= 4096:
                self._strings.clear()
            self._strings[text] = got
        return got

    def layout(self, texts: list[tuple[str, float, float, str, str]], shape, group: int):
        """Coverage of strings ``(text, x, y, ha, va)``, each anchored at pixel ``(x, y)``
        with matplotlib's alignments (``ha`` left/center/right, ``va``
        top/center/bottom/baseline). Returns (flat pixel index, coverage, group)."""
        height, width = shape
        strings, r0s, c0s = [], [], []
        with self._lock:
            for text, x, y, ha, va in texts:
                string = self._string(text)
                pen = x - _HA[ha] * string[3]
                top = y - _VA[va] * self.height
                strings.append(string)
                r0s.append(round(y if va == "baseline" else top + self.ascent))
                c0s.append(round(pen))
        counts = [len(st[0]) for st in strings]
        if not sum(counts):
            return np.empty(0, np.intp), np.empty(0, np.float32), np.empty(0, np.intp)
        rows = np.concatenate([st[0] for st in strings]) + np.repeat(r0s, counts)
        cols = np.concatenate([st[1] for st in strings]) + np.repeat(c0s, counts)
        cov = np.concatenate([st[2] for st in strings])
        ok = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
        idx = (rows * width + cols)[ok]
        return idx, cov[ok], np.full(idx.size, group)


# Anchor offsets of matplotlib's text alignments, as fractions of the width or the height
# ("baseline" is handled apart).
_HA = {"left": 0.0, "center": 0.5, "right": 1.0}
_VA = {"top": 0.0, "center": 0.5, "bottom": 1.0, "baseline": 0.0}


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


# Drawing order (matplotlib's: the axes, then the lines in the order they were added).
# Consecutive parts of one colour share a group: the tick lines and their labels, a link
# and its joint markers, the base marker and the title.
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
_PIXEL = np.dtype("V3")
# Half line width (px) of each group that has lines (lines are drawn at least 1 px wide).
_HALF_WIDTHS = np.full(len(_COLOURS), 0.5)
_HALF_WIDTHS[[_GRID, _TICKS, _PATH, _ARMS, _ROTORS, _LINK1, _LINK2]] = [
    0.5 * max(w, 1.0) for w in (_W_GRID, _W_TICK, _W_PATH, _W_ARMS, _W_ROTORS, _W_LINKS, _W_LINKS)
]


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
        self._runs = [np.tile(c, 4096) for c in _COLOURS]

    def _colour_run(self, g: int, n: int) -> np.ndarray:
        """Colour ``g`` repeated for ``n`` pixels, flat (RGB RGB ...), to blend runs."""
        run = self._runs[g]
        if run.size < 3 * n:
            run = self._runs[g] = np.tile(_COLOURS[g], max(n, 2 * run.size // 3))
        return run[: 3 * n]

    def project(self, pts: np.ndarray) -> np.ndarray:
        """Box coordinates (N, 3) -> pixel coordinates (N, 2): column and row, with the
        centre of pixel ``[r, c]`` at ``(c + 0.5, r + 0.5)``."""
        h = pts @ self._m[:, :3].T + self._m[:, 3]
        xy = h[:, :2] / h[:, 3:4]
        disp = xy @ self._aff[:2, :2].T + self._aff[:2, 2]
        disp[:, 1] = self.shape[0] - disp[:, 1]
        return disp

    def _grid(self, p: np.ndarray):
        """Grid and tick segments (box coordinates, (N, 3) each for start and end), and the
        tick labels ``(text, anchor, ha, va)`` for the base at ``p``."""
        starts, ends, ticks, labels = [], [], [], []
        for k in range(3):
            # Multiples of the step inside [p - h, p + h]; far out (|p| > 1e12) the step is
            # below float resolution, and the grid of that axis is left out.
            if abs(p[k]) > 1e12:
                continue
            first = math.ceil((p[k] - HALF_BOX) / _GRID_STEP)
            last = math.floor((p[k] + HALF_BOX) / _GRID_STEP)
            values = [i * _GRID_STEP for i in range(first, last + 1)]
            rel = np.array(values) - p[k]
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
            empty = np.empty((0, 3))
            return empty, empty, empty, empty, labels
        ticks_ = np.concatenate(ticks)
        return np.concatenate(starts), np.concatenate(ends), ticks_[:, 0], ticks_[:, 1], labels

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
        grid_a, grid_b, tick_a, tick_b, labels = self._grid(p)
        # Lines in box coordinates (the box is centred on the base), grouped. The path and
        # the arm, whose extent has no bound, are clipped to the box; the grid lies on its
        # faces, the base within 0.3 m of its centre and the tick lines at fixed places
        # just outside it.
        with np.errstate(over="ignore", invalid="ignore"):
            path = reference_path - p
        a, b, kept = _clip_to_box(
            np.concatenate([path[:-1], arm[:2]]), np.concatenate([path[1:], arm[1:]])
        )
        n_path = max(len(path) - 1, 0)
        clipped_group = np.concatenate([np.full(n_path, _PATH), np.array([_LINK1, _LINK2])])[kept]
        fixed = [
            (_GRID, grid_a, grid_b),
            (_TICKS, tick_a, tick_b),
            (_ARMS, _ARM_SEGS[0] @ rot.T, _ARM_SEGS[1] @ rot.T),
            (_ROTORS, _ROTOR_SEGS[0] @ rot.T, _ROTOR_SEGS[1] @ rot.T),
        ]
        a = np.concatenate([q[1] for q in fixed] + [a])
        b = np.concatenate([q[2] for q in fixed] + [b])
        group = np.concatenate([np.full(len(q[1]), q[0]) for q in fixed] + [clipped_group]).astype(
            np.intp
        )
        dots = np.concatenate([arm[:2], arm[1:], np.zeros((1, 3))])
        dot_group = np.array([_LINK1, _LINK1, _LINK2, _LINK2, _MARKER])
        dot_radius = np.array([_R_JOINT] * 4 + [_R_MARKER])
        inside = np.all(np.abs(dots) <= HALF_BOX, axis=1)
        anchors = np.array([lab[1] for lab in labels]).reshape(-1, 3)
        n, n_dots = len(a), int(inside.sum())
        pix = self.project(np.concatenate([a, b, dots[inside], anchors]))
        # Coverage of every primitive, then blended group by group in drawing order.
        parts = [
            _segments(pix[:n], pix[n : 2 * n], _HALF_WIDTHS[group], group, self.shape),
            _discs(pix[2 * n : 2 * n + n_dots], dot_radius[inside], dot_group[inside], self.shape)
            if n_dots
            else None,
        ]
        font = _font()
        texts = [
            (text, x, y, ha, va)
            for (text, _, ha, va), (x, y) in zip(labels, pix[2 * n + n_dots :], strict=True)
        ]
        parts.append(font.layout(texts, self.shape, _TICKS))
        title = [(f"t = {t:.2f} s", 0.5 * self.size[0], 0.04 * self.size[1], "center", "top")]
        parts.append(font.layout(title, self.shape, _MARKER))
        parts = [q for q in parts if q is not None]
        idx = np.concatenate([q[0] for q in parts])
        # float32 like the buffer: ufunc.at is only fast for matching types.
        cov = np.concatenate([q[1] for q in parts]).astype(np.float32, copy=False)
        grp = np.concatenate([q[2] for q in parts])
        order = np.argsort(grp, kind="stable")
        idx, cov = idx[order], cov[order]
        bounds = np.searchsorted(grp[order], np.arange(len(_COLOURS) + 1))
        img = self.background.copy()
        # Pixels as 3-byte items: gathering and scattering whole pixels is fast.
        pixels = img.reshape(-1).view(_PIXEL)
        for g in range(len(_COLOURS)):
            i, c = idx[bounds[g] : bounds[g + 1]], cov[bounds[g] : bounds[g + 1]]
            if i.size == 0:
                continue
            # The strongest coverage of a pixel wins, so overlaps do not darken joints;
            # repeated indices then write the same value (all read before the write).
            np.maximum.at(self._cov, i, c)
            alpha = np.repeat(self._cov[i], 3)
            self._cov[i] = 0.0
            src = np.take(pixels, i).view(np.uint8).astype(np.float32)
            out = self._colour_run(g, i.size) - src
            out *= alpha
            out += src
            out += 0.5
            np.put(pixels, i, out.astype(np.uint8).view(_PIXEL))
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
