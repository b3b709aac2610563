"""Schema major 1's ``ModelInfo.extra`` (flat string keys -> arrays) <-> the typed params.

The reader decodes major-1 recordings into `SetTheoreticParams` / `VpcParams` with
`params_from_extra`; `extra_from_params` inverts it exactly on what major 1 wrote (scalars
as (1,) arrays, codes as floats), which the tests use to prove the mapping loses nothing.

Key -> field (``sw`` = ``SetTheoreticParams.switching``, ``fam[f]`` its `SetFamily` named f;
``ctl`` = ``VpcParams.controller``, ``chk`` = ``VpcParams.check``):

===============================  ==================================================
``controller.R_u``               ``SetTheoreticParams.cost.R_u``
``controller.alpha`` / ``beta``  ``SetTheoreticParams.cost.alpha`` / ``.beta``
``controller.eps``               ``sw.eps``
``controller.eps_d`` / ``eps_D`` ``sw.d`` / ``sw.D``
``controller.assumption2_d``     ``sw.assumption2_d``
``controller.graph`` (E, 2)      ``sw.graph`` (`ScenarioEdge` source, target)
``controller.family.<f>``        ``fam[f].kind`` (code 0/1/2 -> scenario/obstacle/switch),
                                 ``fam[f].scenario``, ``fam[f].obstacle``
``controller.unnested.<f>``      ``fam[f].unnested``
``controller.ring.<f>``          ``fam[f].d``, ``fam[f].D``
(ModelInfo) A, B, G_w, w_bound   ``SetTheoreticParams.dynamics``
``camera.delta_rp`` / ``focal``  ``VpcParams.camera.delta_rp`` / ``.focal``
``camera.height``                ``VpcParams.camera.height``
``landmark``                     ``VpcParams.landmark``
``goal.camera`` / ``features``   ``VpcParams.goal_camera`` / ``.goal_features``
``obstacle.points``              ``VpcParams.obstacle_points``
``controller.<k>``               ``ctl.<k>`` for k in N_p N_c N_r terminal obstacle
                                 improve delta_tc delta_c relax lower upper
``check.<k>``                    ``chk.<k>`` for k in converge_tol stuck_window_s
                                 stuck_progress
===============================  ==================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from oatrace.core import FloatArray
from oatrace.trace._params import (
    FAMILY_KINDS,
    LinearDynamics,
    OnlineCost,
    PanCamera,
    Params,
    ScenarioEdge,
    SetFamily,
    SetTheoreticParams,
    SwitchingParams,
    VpcCheckParams,
    VpcControllerParams,
    VpcParams,
)

_FAMILY, _UNNESTED, _RING = "controller.family.", "controller.unnested.", "controller.ring."
_COST = ("controller.R_u", "controller.alpha", "controller.beta")
_SWITCHING = ("controller.eps", "controller.eps_d", "controller.eps_D",
              "controller.assumption2_d", "controller.graph")
_VPC_CAMERA = ("camera.delta_rp", "camera.focal", "camera.height")
_VPC_WORLD = ("landmark", "goal.camera", "goal.features", "obstacle.points")
_VPC_CONTROLLER = ("N_p", "N_c", "N_r", "terminal", "obstacle", "improve", "delta_tc",
                   "delta_c", "relax", "lower", "upper")
_VPC_CHECK = ("converge_tol", "stuck_window_s", "stuck_progress")
_VPC_KEYS = frozenset(
    (*_VPC_CAMERA, *_VPC_WORLD, *(f"controller.{k}" for k in _VPC_CONTROLLER),
     *(f"check.{k}" for k in _VPC_CHECK))
)
# Values the checker assumed when major 1 omitted a key (the certificates' own defaults).
_VPC_DEFAULTS: dict[str, float] = {
    "controller.obstacle": 1.0, "controller.relax": 10.0, "check.converge_tol": 0.005,
    "check.stuck_window_s": 10.0, "check.stuck_progress": 0.01,
}


def params_from_extra(extra: Mapping[str, object], dynamics: LinearDynamics | None = None
                      ) -> Params | None:
    """The typed params of a major-1 ``extra`` dict (and the model's linear matrices).

    A dict with ``landmark`` is a VPC's; any other is set-theoretic. Raises ValueError on
    a key major 1 never wrote or a family's data without its ``controller.family.<f>``.
    """
    x = {str(k): np.asarray(v, dtype=np.float64) for k, v in extra.items()}
    if not x:
        return None if dynamics is None else SetTheoreticParams(dynamics=dynamics)
    if "landmark" in x:
        return _vpc(x)
    unknown = sorted(k for k in x if k not in _COST and k not in _SWITCHING
                     and not k.startswith((_FAMILY, _UNNESTED, _RING)))
    if unknown:
        raise ValueError(f"unknown ModelInfo.extra key(s) {unknown}")
    cost = None
    if any(k in x for k in _COST):
        cost = OnlineCost(R_u=_need(x, "controller.R_u"), alpha=_num(x, "controller.alpha"),
                          beta=_num(x, "controller.beta"))
    switching = None
    if any(k in _SWITCHING or k.startswith((_FAMILY, _UNNESTED, _RING)) for k in x):
        switching = _switching(x)
    return SetTheoreticParams(dynamics=dynamics, cost=cost, switching=switching)


def _switching(x: dict[str, FloatArray]) -> SwitchingParams:
    names = [k[len(_FAMILY):] for k in x if k.startswith(_FAMILY)]
    orphans = sorted(
        k for k in x
        if k.startswith((_UNNESTED, _RING)) and k.split(".", 2)[2] not in names
    )
    if orphans:
        raise ValueError(f"ModelInfo.extra {orphans} without controller.family.<name>")
    families = []
    for f in names:
        code, i, j = (int(v) for v in np.ravel(x[_FAMILY + f]))
        ring = np.ravel(x[_RING + f]) if _RING + f in x else None
        families.append(SetFamily(
            name=f, kind=FAMILY_KINDS[code], scenario=i, obstacle=j,
            unnested=tuple(int(v) for v in np.ravel(x.get(_UNNESTED + f, ()))),
            d=None if ring is None else float(ring[0]), D=None if ring is None else float(ring[1]),
        ))  # fmt: skip
    graph = _need(x, "controller.graph").reshape(-1, 2)
    return SwitchingParams(
        eps=_num(x, "controller.eps"), d=_num(x, "controller.eps_d"),
        D=_num(x, "controller.eps_D"), assumption2_d=_num(x, "controller.assumption2_d"),
        graph=tuple(ScenarioEdge(int(a), int(b)) for a, b in graph), families=tuple(families),
    )  # fmt: skip


def _vpc(x: dict[str, FloatArray]) -> VpcParams:
    unknown = sorted(set(x) - _VPC_KEYS)
    if unknown:
        raise ValueError(f"unknown ModelInfo.extra key(s) {unknown} of a visual servo")
    for k, v in _VPC_DEFAULTS.items():
        x.setdefault(k, np.array([v]))
    x.setdefault("obstacle.points", np.zeros((0, 2)))
    c = "controller."
    term = x.get(c + "terminal")
    return VpcParams(
        camera=PanCamera(*(_num(x, k) for k in _VPC_CAMERA)),
        landmark=_need(x, "landmark").reshape(-1, 3),
        goal_camera=_need(x, "goal.camera").ravel(),
        goal_features=_need(x, "goal.features").ravel(),
        obstacle_points=x["obstacle.points"].reshape(-1, 2),
        controller=VpcControllerParams(
            N_p=int(_num(x, c + "N_p")), N_c=int(_num(x, c + "N_c")), N_r=int(_num(x, c + "N_r")),
            terminal=None if term is None or term.size == 0 else bool(np.ravel(term)[0]),
            obstacle=bool(_num(x, c + "obstacle")), improve=bool(_num(x, c + "improve")),
            delta_tc=_num(x, c + "delta_tc"), delta_c=_num(x, c + "delta_c"),
            relax=_num(x, c + "relax"), lower=_need(x, c + "lower"), upper=_need(x, c + "upper"),
        ),
        check=VpcCheckParams(*(_num(x, f"check.{k}") for k in _VPC_CHECK)),
    )  # fmt: skip


def _need(x: dict[str, FloatArray], key: str) -> FloatArray:
    try:
        return x[key]
    except KeyError:
        raise ValueError(f"ModelInfo.extra lacks {key!r}") from None


def _num(x: dict[str, FloatArray], key: str) -> float:
    return float(np.ravel(_need(x, key))[0])


def extra_from_params(params: Params | None) -> dict[str, FloatArray]:
    """The major-1 flat ``extra`` dict of typed params, keys in major 1's order."""

    def one(v: float) -> FloatArray:
        return np.array([float(v)])

    out: dict[str, FloatArray] = {}
    if isinstance(params, SetTheoreticParams):
        if params.cost is not None:
            out["controller.R_u"] = np.asarray(params.cost.R_u, dtype=np.float64)
            out["controller.alpha"] = one(params.cost.alpha)
            out["controller.beta"] = one(params.cost.beta)
        sw = params.switching
        if sw is not None:
            out["controller.eps"] = one(sw.eps)
            out["controller.eps_d"] = one(sw.d)
            out["controller.eps_D"] = one(sw.D)
            out["controller.assumption2_d"] = one(sw.assumption2_d)
            out["controller.graph"] = np.array(
                [[e.source, e.target] for e in sw.graph], dtype=np.float64).reshape(-1, 2)
            for f in sw.families:
                out[_FAMILY + f.name] = np.array(
                    [FAMILY_KINDS.index(f.kind), f.scenario, f.obstacle], dtype=np.float64)
                out[_UNNESTED + f.name] = np.asarray(f.unnested, dtype=np.float64)
                if f.d is not None and f.D is not None:
                    out[_RING + f.name] = np.array([f.d, f.D])
    elif isinstance(params, VpcParams):
        cam, ctl, chk = params.camera, params.controller, params.check
        out["camera.delta_rp"] = one(cam.delta_rp)
        out["camera.focal"] = one(cam.focal)
        out["camera.height"] = one(cam.height)
        out["landmark"] = np.asarray(params.landmark, dtype=np.float64)
        out["goal.camera"] = np.asarray(params.goal_camera, dtype=np.float64)
        out["goal.features"] = np.asarray(params.goal_features, dtype=np.float64)
        out["obstacle.points"] = np.asarray(params.obstacle_points, dtype=np.float64)
        for k in _VPC_CONTROLLER:
            v = getattr(ctl, k)
            if k in ("lower", "upper"):
                out[f"controller.{k}"] = np.asarray(v, dtype=np.float64)
            elif v is not None:
                out[f"controller.{k}"] = one(v)
        for k in _VPC_CHECK:
            out[f"check.{k}"] = one(getattr(chk, k))
    return out


__all__ = ["extra_from_params", "params_from_extra"]
