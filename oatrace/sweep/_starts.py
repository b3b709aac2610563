"""Initial states of a sweep: drawn inside the region where the guarantee claims to hold,
or outside it (``--vary-start inside:N`` / ``outside:N``).

The region is read from the design through the `Family` hooks alone (the static messages
of `Family.params`), so every family is served the same way:

* a design of ellipsoids (`EllipsoidSet` messages: the set-theoretic families) claims the
  union R = U_j E(c_j, P_j), E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}, of the sets of the
  scenario in force at t = 0 (the `ScenarioChange` at t = 0): from any z(0) in R the
  controller finds a set and steers through the sequence (seed 000, section 4).
  ``inside``: z(0) uniform in R (pick E_j with probability vol(E_j) / sum vol, a point
  uniform in it, kept with probability 1 / #{i : z in E_i}: exactly uniform on the union).
  ``outside``: uniform in the bounding box of R grown by half its size, within the state
  constraints (`ModelInfo.state_H z <= state_g`) and the environment box shrunk by the
  robot's radius, with positions clear of every initial obstacle inflated by the radius,
  and outside R.
* a design without sets (VPC) claims no region: ``inside`` is the box z(0) +- (0.5 m on the
  position coordinates, 0.1 on every other one: rad for the VPC's headings) around the
  configured start, ``outside`` the box +- (2 m, 0.5) minus it: a documented neighbourhood
  for robustness sweeps, not a guarantee.

The draws are seeded; each becomes the ``world.start`` override of its run (validated by
the loader like any ``--vary``). A guide polyline of ``[families] guides`` must start at
``world.start``: its first point follows the draw (a guide steers the offline design only,
and a sweep runs every draw on the one design it made or loaded).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.core import ConfigError, FloatArray
from oatrace.sim.family import Prepared
from oatrace.trace import EllipsoidSet, ModelInfo, ScenarioChange, World

INSIDE_BOX = (0.5, 0.1)
"""Half-widths of the VPC's ``inside`` box: position [m], other coordinates."""
OUTSIDE_BOX = (2.0, 0.5)
"""Half-widths of the VPC's ``outside`` box."""
START_KEY = "world.start"


@dataclass(frozen=True)
class StartDraws:
    """``inside:N`` or ``outside:N``."""

    mode: str
    count: int


def parse_starts(text: str) -> StartDraws:
    mode, _, n = text.partition(":")
    if mode not in ("inside", "outside") or not n.isdigit() or int(n) < 1:
        raise ConfigError(f"--vary-start {text!r}: expected inside:N or outside:N (N >= 1)")
    return StartDraws(mode, int(n))


@dataclass(frozen=True)
class Region:
    """The start region of a design: ellipsoids (centres (k, n), shape matrices (k, n, n))
    or, without any, the configured start z0 (n,); plus the constraints of the outside box."""

    centers: FloatArray
    shapes: FloatArray
    z0: FloatArray
    info: ModelInfo
    world: World | None

    @property
    def has_sets(self) -> bool:
        return len(self.centers) > 0

    def levels(self, z: FloatArray) -> FloatArray:
        """(N, k) levels (z - c_j)^T P_j^{-1} (z - c_j) of N points z (N, n)."""
        d = z[:, None, :] - self.centers[None, :, :]
        sol = np.linalg.solve(self.shapes[None], d[..., None])[..., 0]
        return np.einsum("nki,nki->nk", d, sol)


def region(prep: Prepared[Any, Any, Any]) -> Region:
    """The claimed start region of a prepared design (see the module docstring)."""
    robots = tuple(prep.cfg.spec.robots)
    msgs = prep.family.params(prep, robots)
    info = next(m for m in msgs if isinstance(m, ModelInfo))
    world = next((m for m in msgs if isinstance(m, World)), None)
    first = next((m.scenario for m in msgs if isinstance(m, ScenarioChange) and m.t_ns == 0),
                 None)
    sets = [m for m in msgs if isinstance(m, EllipsoidSet)
            and (first is None or m.scenario == first)]
    start = getattr(getattr(prep.cfg.spec, "world", None), "start", None)
    if start is None:
        raise ConfigError(
            f"--vary-start draws one robot's world.start; {prep.cfg.controller} has none "
            f"(its starts are other keys: vary them with --vary KEY=...)"
        )
    z0 = np.asarray(start, float)
    n = z0.size
    if sets:
        centers = np.array([np.asarray(s.center, float) for s in sets])
        shapes = np.array([np.asarray(s.P, float) for s in sets])
    else:
        centers, shapes = np.zeros((0, n)), np.zeros((0, n, n))
    return Region(centers, shapes, z0, info, world)


def _in_ball(rng: np.random.Generator, k: int, n: int) -> FloatArray:
    g = rng.standard_normal((k, n))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    return g * rng.random((k, 1)) ** (1.0 / n)


def _admissible(r: Region, z: FloatArray) -> np.ndarray:
    """Rows of z (N, n) within the state constraints, the environment box shrunk by the
    radius, and clear of every obstacle of the initial scenario inflated by the radius."""
    H, g = np.asarray(r.info.state_H, float), np.asarray(r.info.state_g, float)
    ok = np.all(z @ H.T <= g + 1e-12, axis=1) if H.size else np.ones(len(z), bool)
    if r.world is None:
        return ok
    pi = list(r.info.position_index)
    p = z[:, pi]
    rad = r.world.robot_radius
    ok &= np.all(p >= np.asarray(r.world.lower) + rad, axis=1)
    ok &= np.all(p <= np.asarray(r.world.upper) - rad, axis=1)
    first = r.world.scenarios[0] if r.world.scenarios else 0
    for o in r.world.obstacles:
        if o.scenario != first:
            continue
        Ho, go = np.asarray(o.H, float), np.asarray(o.g, float)
        nrm = np.linalg.norm(Ho, axis=1)
        ok &= np.max((p @ Ho.T - go) / nrm, axis=1) > rad
    return ok


def draw_starts(r: Region, draws: StartDraws, seed: int) -> FloatArray:
    """(N, n) initial states, N = draws.count, seeded (see the module docstring).

    Raises ConfigError when 10^6 candidates give fewer than N admissible states.
    """
    rng = np.random.default_rng(seed)
    n = r.z0.size
    out: list[FloatArray] = []
    tried = 0
    while len(out) < draws.count:
        if tried > 1_000_000:
            raise ConfigError(f"--vary-start {draws.mode}:{draws.count}: found only {len(out)} "
                              "admissible starts in 10^6 candidates")
        batch = 4096
        tried += batch
        if r.has_sets and draws.mode == "inside":
            vol = np.sqrt(np.maximum(np.linalg.det(r.shapes), 0.0))
            j = rng.choice(len(vol), size=batch, p=vol / vol.sum())
            L = np.linalg.cholesky(r.shapes[j])
            z = r.centers[j] + np.einsum("bij,bj->bi", L, _in_ball(rng, batch, n))
            m = np.sum(r.levels(z) <= 1.0, axis=1)
            keep = rng.random(batch) < 1.0 / np.maximum(m, 1)
        elif r.has_sets:
            half = np.sqrt(np.einsum("kii->ki", r.shapes))  # per-set half-widths
            lo = np.min(r.centers - half, axis=0)
            hi = np.max(r.centers + half, axis=0)
            mid, w = (lo + hi) / 2, (hi - lo) * 0.75
            z = mid + rng.uniform(-1.0, 1.0, (batch, n)) * w
            keep = np.all(r.levels(z) > 1.0, axis=1)
        else:
            pos = np.zeros(n, bool)
            pos[list(r.info.position_index)] = True
            box = INSIDE_BOX if draws.mode == "inside" else OUTSIDE_BOX
            w = np.where(pos, box[0], box[1])
            z = r.z0 + rng.uniform(-1.0, 1.0, (batch, n)) * w
            keep = np.ones(batch, bool)
            if draws.mode == "outside":
                inner = np.where(pos, INSIDE_BOX[0], INSIDE_BOX[1])
                keep = np.any(np.abs(z - r.z0) > inner, axis=1)
        keep &= _admissible(r, z)
        out.extend(z[keep][: draws.count - len(out)])
    return np.asarray(np.round(np.array(out, dtype=np.float64), 9), dtype=np.float64)


def start_overrides(raw_guides: dict[str, Any] | None, z: FloatArray
                    ) -> dict[str, tuple[str, Any]]:
    """The config overrides (dotted path -> (key, value)) of start z: ``world.start``, and
    the first point of every ``[families] guides`` polyline."""
    out: dict[str, tuple[str, Any]] = {START_KEY: ("start", [float(x) for x in z])}
    for k in (raw_guides or {}):
        out[f"families.guides.{k}.0"] = ("start", [float(z[0]), float(z[1])])
    return out


__all__ = ["Region", "StartDraws", "draw_starts", "parse_starts", "region",
           "start_overrides"]
