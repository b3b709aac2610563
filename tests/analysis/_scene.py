"""A synthetic but certified closed-loop run for the certificate tests (no solver needed).

Planar double integrator (dt = 0.5 s, |a| <= 0.5, |v| <= 0.4, ||w|| <= 0.005), goal
c = (4, 4, 0, 0), one box obstacle. Sets are built analytically with exact certificates:

- T_0 = E(c, Q_0): Q_0 = s * Q_L with Q_L = Acl Q_L Acl^T / lam0 + G G^T / (1 - lam0)
  (a discrete Lyapunov equation), s >= 1, so the RPI LMI holds with Schur complement
  (s - 1) G G^T / (1 - lam0) >= 0; u = K (z - c) with K the LQR gain.
- T_k = E(c, P_k), P_k = gamma_k P_{k-1}, extended W_k = [[P, P K^T], [K P, K P K^T + eps I]]:
  M W_k M^T = Acl P_k Acl^T + eps B B^T, and gamma_k is the largest scale with
  M W M^T / lam + G G^T / (1 - lam) + delta I <= Q_prev (a generalized eigenvalue), capped
  by the input, speed, environment and obstacle rows.

The "controller" picks the smallest k with z in T_k, applies the selector
u = K (z - c) (the W-form selector W_ux W_xx^{-1} = K) and logs gamma_z = q, gamma_u.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import eigh, solve_discrete_are, solve_discrete_lyapunov

from oatrace.core import Mode, SolverStats, SolveStatus
from oatrace.record.reader import recording_from_messages
from oatrace.trace import (
    CertificateData,
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    LinearDynamics,
    ModelInfo,
    Obstacle,
    OnlineCost,
    ScenarioChange,
    SetTheoreticParams,
    State,
    World,
)

DT = 0.5
A_MAX = 0.5
V_MAX = 0.4
W_BOUND = 0.005
R_ROBOT = 0.2
GOAL = np.array([4.0, 4.0, 0.0, 0.0])
ENV_LO, ENV_HI = np.array([0.0, 0.0]), np.array([8.0, 8.0])
BOX = (5.6, 6.6, 3.0, 5.0)  # xmin, xmax, ymin, ymax
TOL = 1e-7
LAM0, LAM = 0.9, 0.95
EPS = 1e-4
NS = 1_000_000_000


def box_obstacle(name: str, box: tuple[float, float, float, float], scenario: int = 0) -> Obstacle:
    x0, x1, y0, y1 = box
    H = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    g = np.array([x1, -x0, y1, -y0])
    return Obstacle(scenario=scenario, name=name, H=H, g=g)


def model_mats() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    I2 = np.eye(2)
    A = np.block([[I2, DT * I2], [np.zeros((2, 2)), I2]])
    B = np.vstack([0.5 * DT**2 * I2, DT * I2])
    return A, B, np.eye(4)


def model_info(robot: str = "r0") -> ModelInfo:
    A, B, Gw = model_mats()
    H = np.array([[0, 0, 1, 0], [0, 0, -1, 0], [0, 0, 0, 1], [0, 0, 0, -1]], dtype=float)
    return ModelInfo(
        robot=robot, name="double_integrator", state_names=("x", "y", "vx", "vy"),
        input_names=("ax", "ay"), dt=DT, u_lower=-A_MAX * np.ones(2),
        u_upper=A_MAX * np.ones(2), state_H=H, state_g=V_MAX * np.ones(4),
        position_index=(0, 1),
        params=SetTheoreticParams(
            dynamics=LinearDynamics(A=A, B=B, G_w=Gw, w_bound=W_BOUND),
            cost=OnlineCost(R_u=np.eye(2), alpha=1.0, beta=0.01),
        ),
    )


def world(obstacles: tuple[Obstacle, ...] | None = None, scenarios=(0,)) -> World:
    return World(
        lower=ENV_LO, upper=ENV_HI,
        obstacles=(box_obstacle("box", BOX),) if obstacles is None else obstacles,
        scenarios=tuple(scenarios), robot_radius=R_ROBOT, start=GOAL + [1.0, 0.5, 0, 0],
        goal=GOAL,
    )


def _rows(c: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    m = model_info()
    rows, labels = [], []
    for h, b in zip(m.state_H, m.state_g, strict=True):
        rows.append(np.append(h, b))
        labels.append("speed")
    for j in range(2):
        e = np.zeros(4)
        e[j] = 1.0
        rows += [np.append(e, ENV_HI[j] - R_ROBOT), np.append(-e, -(ENV_LO[j] + R_ROBOT))]
        labels += ["env", "env"]
    # obstacle facet x >= BOX[0] faces the goal: the set keeps x <= BOX[0] - r
    rows.append(np.array([1.0, 0, 0, 0, BOX[0] - R_ROBOT]))
    labels.append("obstacle:box")
    del c
    return np.array(rows), tuple(labels)


def _max_scale(P: np.ndarray, c: np.ndarray, hs: np.ndarray, K: np.ndarray) -> float:
    H, b = hs[:, :4], hs[:, 4]
    s_rows = np.min((b - H @ c) ** 2 / np.einsum("ij,jk,ik->i", H, P, H))
    s_in = np.min((A_MAX**2 - EPS) / np.diag(K @ P @ K.T))
    return float(min(s_rows, s_in))


def design_sets(n_max: int = 12, family: str = "f0") -> list[EllipsoidSet]:
    A, B, Gw = model_mats()
    G = W_BOUND * Gw
    Xr = solve_discrete_are(A, B, np.diag([1.0, 1.0, 4.0, 4.0]), 20.0 * np.eye(2))
    K = -np.linalg.solve(20.0 * np.eye(2) + B.T @ Xr @ B, B.T @ Xr @ A)
    Acl = A + B @ K
    QL = solve_discrete_lyapunov(Acl / np.sqrt(LAM0), G @ G.T / (1 - LAM0))
    QL = 0.5 * (QL + QL.T)
    c = GOAL.copy()
    u_eq = np.zeros(2)
    hs, labels = _rows(c)
    s0 = min(0.3 * _max_scale(QL, c, hs, K), 1e6)
    assert s0 > 1.0
    Q0 = s0 * QL
    sets = [EllipsoidSet(
        family=family, index=0, scenario=0, center=c, P=Q0, u_eq=u_eq, local_gain=True, K=K,
        W=np.block([[Q0, Q0 @ K.T], [K @ Q0, K @ Q0 @ K.T]]),
        certificates=(CertificateData("rpi", {"Q": Q0, "K": K, "lam": np.array([LAM0]),
                                              "A": A, "B": B, "G": G}, TOL),),
        halfspaces=hs, halfspace_labels=labels,
    )]
    M = np.hstack([A, B])
    for k in range(1, n_max):
        Qp = sets[-1].P
        S = Acl @ Qp @ Acl.T / LAM
        R = Qp - EPS * B @ B.T / LAM - G @ G.T / (1 - LAM) - 1e-9 * np.eye(4)
        g_lmi = float(eigh(R, S, eigvals_only=True)[0])
        g_c = _max_scale(Qp, c, hs, K)
        gam = min(g_lmi, g_c) * (1 - 1e-6)
        if gam <= 1.0 + 1e-3:
            break
        P = gam * Qp
        W = np.block([[P, P @ K.T], [K @ P, K @ P @ K.T + EPS * np.eye(2)]])
        data = {"W": W, "lam": np.array([LAM]), "M": M, "G": G, "Q_prev": Qp,
                "center_prev": c.copy(), "u_eq": u_eq.copy()}
        sets.append(EllipsoidSet(
            family=family, index=k, scenario=0, center=c, P=P, u_eq=u_eq, local_gain=False,
            K=None, W=W, certificates=(CertificateData("one_step", data, TOL),),
            halfspaces=hs, halfspace_labels=labels,
        ))
    # T_0 is inside T_1: a containment certificate (concentric, tau midway)
    if len(sets) > 1:
        gam1 = float(sets[1].P[0, 0] / sets[0].P[0, 0])
        tau = 0.5 * (1.0 / gam1 + 1.0)
        cont = CertificateData("containment", {
            "c_inner": c.copy(), "Q_inner": sets[0].P, "c_outer": c.copy(),
            "Q_outer": sets[1].P, "tau": np.array([tau])}, TOL)
        sets[0] = dataclasses.replace(sets[0], certificates=(*sets[0].certificates, cont))
    return sets


def _level(s: EllipsoidSet, z: np.ndarray) -> float:
    d = z - s.center
    return float(d @ np.linalg.solve(s.P, d))


def start_in(sets: list[EllipsoidSet], k: int, frac: float = 0.9) -> np.ndarray:
    """A state at level `frac` of T_k along +x (towards the obstacle)."""
    P = sets[k].P
    d = np.array([1.0, 0.3, 0.0, 0.0])
    d = d / np.sqrt(d @ np.linalg.solve(P, d))
    return sets[k].center + np.sqrt(frac) * d


def run(
    sets: list[EllipsoidSet] | None = None,
    *,
    steps: int = 40,
    seed: int = 0,
    z0: np.ndarray | None = None,
    robot: str = "r0",
    extra_static: tuple = (),
) -> list:
    """Messages of a closed-loop run (static messages first), like the simulation loop's."""
    sets = design_sets() if sets is None else sets
    A, B, _ = model_mats()
    rng = np.random.default_rng(seed)
    mi = model_info(robot)
    msgs: list = [mi, world(), *sets, *extra_static,
                  ScenarioChange(t_ns=0, scenario=0, previous=-1)]
    z = start_in(sets, len(sets) - 1) if z0 is None else np.asarray(z0, float)
    fam = sets[0].family
    R = mi.params.cost.R_u
    for i in range(steps):
        t_ns = int(round(i * DT * NS))
        msgs.append(State(t_ns=t_ns, robot=robot, z=z.copy()))
        lv = np.array([_level(s, z) for s in sets])
        inside = np.flatnonzero(lv <= 1.0)
        assert len(inside), f"left every set at step {i}"
        k = int(inside[0])
        s = sets[k]
        u = s.u_eq + (s.W[4:, :4] @ np.linalg.inv(s.W[:4, :4])) @ (z - s.center)
        d = np.concatenate([z - s.center, u - s.u_eq])
        if s.local_gain:
            u = s.u_eq + s.K @ (z - s.center)
            mode, stats, tk = Mode.LOCAL_GAIN, SolverStats.none(), k
            gz = lv[k]
        else:
            mode, tk = Mode.ONLINE_QP, k - 1
            gz = float(d @ np.linalg.solve(s.W, d))
            stats = SolverStats("synthetic", SolveStatus.OPTIMAL, 3, 1e-5, gz)
        dec = {"gamma_z": np.array([gz]), "gamma_u": np.array([float(u @ R @ u)])}
        msgs.append(ControllerStep(t_ns=t_ns, robot=robot, mode=mode, family=fam, k=k,
                                   target_family=fam, target_k=tk, stats=stats, decision=dec))
        msgs.append(Input(t_ns=t_ns, robot=robot, u=u, lower=mi.u_lower, upper=mi.u_upper))
        w = rng.normal(size=4)
        w *= W_BOUND * rng.uniform() ** 0.25 / np.linalg.norm(w)
        z = A @ z + B @ u + w
    t_end = int(round(steps * DT * NS))
    msgs.append(State(t_ns=t_end, robot=robot, z=z.copy()))
    msgs.append(Event(t_ns=t_end, level="info", kind="end", text="end of run"))
    return msgs


def rec(msgs: list, problems=(), meta=None):
    return recording_from_messages(msgs, dict(meta or {}), None, problems)


# ----------------------------------------------------------------------- tampering


def replace_at(msgs: list, cls: type, i: int, **changes) -> list:
    """Copy of msgs with the i-th message of type cls replaced (dataclasses.replace)."""
    out = list(msgs)
    idx = [j for j, m in enumerate(out) if type(m) is cls]
    j = idx[i]
    out[j] = dataclasses.replace(out[j], **changes)
    return out


def of_type(msgs: list, cls: type) -> list:
    return [m for m in msgs if type(m) is cls]


def replace_set(msgs: list, index: int, **changes) -> list:
    out = list(msgs)
    for j, m in enumerate(out):
        if isinstance(m, EllipsoidSet) and m.index == index:
            out[j] = dataclasses.replace(m, **changes)
    return out
