"""Headless Chromium on the rerun web viewer: launch, wait until loaded, read pixels.

Facts of rerun 0.46 and Debian's chromium on a machine without a GPU (software WebGL):

- the page must be opened with ``renderer=webgl`` (WebGPU crashes there; ``oatrace view
  --web`` prints such a URL);
- the page sets ``window._handle`` (the viewer's ``WebHandle``) once the app started;
  ``_handle.has_panicked()`` reports a crash, ``_handle.viewer_state()`` returns the
  encoded ``GetStateResponse`` of rerun's viewer-control API (protobuf, decoded below by
  field number: 3 recordings {2 timelines {3 range {2 max}}, 3 current time {3 {1 time}}},
  7 sources still loading);
- Chromium as root needs ``--no-sandbox`` and, to stay off the network, the flags of
  `CHROMIUM_ARGS`; every test gets a fresh context (no state from an earlier page).
"""

from __future__ import annotations

import colorsys
import io
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CHROMIUM_ARGS = ["--no-sandbox", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-gpu-sandbox"]
VIEWPORT = {"width": 1600, "height": 1000}
LOAD_TIMEOUT_S = 240.0
"""Longest wait for a recording to load (a failure, not a measurement: those are logged)."""


def chromium_path() -> str | None:
    """Debian's chromium (``OATRACE_CHROMIUM`` overrides); None when there is none."""
    env = os.environ.get("OATRACE_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


# -- the viewer's state (protobuf wire format, no schema needed) -----------------------


def _varint(b: bytes, i: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        c = b[i]
        i += 1
        out |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return out, i


def fields(b: bytes) -> dict[int, list[Any]]:
    """Field number -> values of one protobuf message (ints, or bytes for length-delimited)."""
    out: dict[int, list[Any]] = {}
    i = 0
    while i < len(b):
        key, i = _varint(b, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _varint(b, i)
        elif wire == 1:
            v, i = b[i:i + 8], i + 8
        elif wire == 5:
            v, i = b[i:i + 4], i + 4
        elif wire == 2:
            n, i = _varint(b, i)
            v, i = b[i:i + n], i + n
        else:
            raise ValueError(f"protobuf wire type {wire}: not a viewer state")
        out.setdefault(num, []).append(v)
    return out


@dataclass(frozen=True)
class ViewerState:
    loading: int  # sources still loading
    recordings: int
    t_max_ns: int | None  # end of the first recording's first timeline
    t_now_ns: int | None  # its time cursor

    @classmethod
    def decode(cls, raw: bytes) -> ViewerState:
        top = fields(raw)
        recs = top.get(3, [])
        t_max = t_now = None
        if recs:
            rec = fields(recs[0])
            if rec.get(2):
                rng = fields(rec[2][0]).get(3)
                t_max = fields(rng[0]).get(2, [0])[0] if rng else 0
            if rec.get(3):
                cur = fields(rec[3][0]).get(3)
                t_now = fields(cur[0]).get(1, [0])[0] if cur else 0
        return cls(len(top.get(7, [])), len(recs), t_max, t_now)


def state(page: Any) -> ViewerState:
    raw = bytes(page.evaluate("Array.from(window._handle.viewer_state())"))
    return ViewerState.decode(raw)


def panicked(page: Any) -> str | None:
    """The viewer's panic message, or None."""
    if page.evaluate("window._handle !== undefined && window._handle.has_panicked()"):
        return str(page.evaluate("window._handle.panic_message()"))
    return None


def load(page: Any, url: str, *, timeout: float = LOAD_TIMEOUT_S) -> float:
    """Open ``url`` and wait until the recording is fully loaded; the seconds it took.

    Fully loaded: the viewer lists a recording and no source is loading any more.
    Raises AssertionError on a panic or after ``timeout``.
    """
    t0 = time.monotonic()
    page.goto(url)
    page.wait_for_function("window._handle !== undefined", timeout=timeout * 1e3)
    while time.monotonic() - t0 < timeout:
        msg = panicked(page)
        assert msg is None, f"the viewer panicked: {msg}"
        s = state(page)
        if s.recordings and not s.loading:
            return time.monotonic() - t0
        time.sleep(0.25)
    raise AssertionError(f"not loaded after {timeout:g} s: {state(page)}")


def to_the_end(page: Any) -> ViewerState:
    """Pause and put the time cursor near the end of the run (a click on the time bar)."""
    w, h = VIEWPORT["width"], VIEWPORT["height"]
    page.mouse.move(w // 2, h - 15)
    if state(page).t_now_ns is not None:
        page.keyboard.press("Space")  # the viewer plays from t = 0: pause
    page.mouse.click(w - 210, h - 13)
    page.wait_for_timeout(2500)  # a few frames of the software renderer
    return state(page)


# -- pixels ------------------------------------------------------------------------------


def rgb(png: bytes) -> np.ndarray:
    """(H, W, 3) uint8 pixels of a PNG screenshot."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def near(img: np.ndarray, color: tuple[int, ...], tol: int = 30) -> np.ndarray:
    """Mask of the pixels within ``tol`` of ``color`` in every channel."""
    return np.all(np.abs(img.astype(int) - np.asarray(color[:3])) <= tol, axis=-1)


def hue_like(img: np.ndarray, color: tuple[int, ...], *, dh: float = 0.03,
             min_sat: float = 0.12) -> np.ndarray:
    """Mask of the pixels of the hue of ``color`` (±``dh`` of a turn), also when translucent
    on white (any saturation above ``min_sat``)."""
    f = img.reshape(-1, 3).astype(float) / 255.0
    mx, mn = f.max(axis=1), f.min(axis=1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    r, g, b = f[:, 0], f[:, 1], f[:, 2]
    d = np.maximum(mx - mn, 1e-9)
    hue = np.select([mx == r, mx == g], [((g - b) / d) % 6, (b - r) / d + 2], (r - g) / d + 4)
    hue = hue / 6.0
    h0 = colorsys.rgb_to_hsv(*(c / 255 for c in color[:3]))[0]
    dist = np.minimum(np.abs(hue - h0), 1 - np.abs(hue - h0))
    return ((dist <= dh) & (sat >= min_sat)).reshape(img.shape[:2])


def frame(img: np.ndarray, color: tuple[int, ...], region: tuple[slice, slice],
          tol: int = 14, run: int = 120) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) [px] of the rectangle drawn in ``color`` in ``region``.

    The rectangle's sides are the rows and columns with at least ``run`` pixels of the
    colour (text and curves never make such runs).
    """
    m = near(img[region], color, tol)
    cols = np.flatnonzero(m.sum(axis=0) >= run)
    rows = np.flatnonzero(m.sum(axis=1) >= run)
    assert cols.size >= 2 and rows.size >= 2, f"no {color} frame found in the map"
    y0, x0 = region[0].start or 0, region[1].start or 0
    return x0 + int(cols[0]), y0 + int(rows[0]), x0 + int(cols[-1]), y0 + int(rows[-1])


@dataclass(frozen=True)
class MapPixels:
    """World [m] -> screenshot pixel of a y-up map, from the environment box's frame."""

    box_px: tuple[int, int, int, int]
    lower: tuple[float, float]
    upper: tuple[float, float]

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        left, top, right, bottom = self.box_px
        xy = np.atleast_2d(np.asarray(xy, dtype=float))[:, :2]
        u = (xy[:, 0] - self.lower[0]) / (self.upper[0] - self.lower[0])
        v = (xy[:, 1] - self.lower[1]) / (self.upper[1] - self.lower[1])
        return np.column_stack([left + u * (right - left), bottom - v * (bottom - top)])


def hits(mask: np.ndarray, px: np.ndarray, radius: int = 4) -> np.ndarray:
    """Per pixel position, whether ``mask`` is set within ``radius`` px of it."""
    h, w = mask.shape
    out = np.zeros(len(px), dtype=bool)
    for i, (x, y) in enumerate(np.rint(px).astype(int)):
        y0, y1, x0, x1 = max(y - radius, 0), min(y + radius + 1, h), max(x - radius, 0), \
            min(x + radius + 1, w)
        out[i] = y0 < y1 and x0 < x1 and bool(mask[y0:y1, x0:x1].any())
    return out


__all__ = ["CHROMIUM_ARGS", "VIEWPORT", "MapPixels", "ViewerState", "chromium_path", "frame",
           "hits", "hue_like", "load", "near", "panicked", "rgb", "state", "to_the_end"]
