"""The closed-loop law of seed 003: self-motion planner (11)-(14) + RANFC (16)-(22).

Per step at t with z = (zeta, q'):

1. x = FK(zeta), J, J_E (`planner.task_space`); x' = J q', x_N' = J_N^T W q';
2. desired task x_d(t), x_d', x_d'' (`SpatialPath`); desired self-motion q_sd' (13) ->
   x_Nd' = J_N^T W q_sd', x_Nd = int x_Nd' dt, x_Nd'' by a backward difference;
3. e = x_E - x_Ed (the null part integrated: e_N' = x_N' - x_Nd'), s = e' + Lambda e (16);
4. h_hat from the neural-fuzzy systems at x_in = (zeta, q', x_Ed, x_Ed', x_Ed'') (15);
5. tau_bar = h_hat - K sgn(s) - K_P s - K_I int s dt, tau = (S_bar^T B)^-1 J_E^T tau_bar
   (20) with S_bar^T B = I and F_ext = 0; clipped to the actuator limits;
6. the adaptation (22) over dt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from oatrace.controllers.li2005.config import Li2005Config
from oatrace.controllers.li2005.model import MobileManipulator
from oatrace.controllers.li2005.nfs import NeuralFuzzy
from oatrace.controllers.li2005.planner import (
    CandidatePoint,
    TaskSpace,
    candidate_points,
    null_seed,
    self_motion,
    task_space,
)
from oatrace.core import FloatArray, Mode, SolverStats, StepResult


@dataclass(frozen=True)
class SpatialPath:
    """x_d(t) = a + b s(tau) + c sin(pi tau) + d sin(2 pi tau), tau = t / T, with
    s(tau) = tau - sin(2 pi tau) / (2 pi) (starts and ends at rest); a, b, c, d (3,) [m]."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    T: float

    def at(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(x_d, x_d', x_d'') at t [s]."""
        T, tau = self.T, t / self.T
        w1, w2 = np.pi, 2 * np.pi
        s = tau - np.sin(w2 * tau) / w2
        ds = (1 - np.cos(w2 * tau)) / T
        dds = w2 * np.sin(w2 * tau) / T**2
        x = self.a + self.b * s + self.c * np.sin(w1 * tau) + self.d * np.sin(w2 * tau)
        xd = self.b * ds + (self.c * w1 * np.cos(w1 * tau) + self.d * w2 * np.cos(w2 * tau)) / T
        xdd = self.b * dds - (self.c * w1**2 * np.sin(w1 * tau)
                              + self.d * w2**2 * np.sin(w2 * tau)) / T**2
        return x, xd, xdd


@dataclass
class _Run:
    """What the controller carries from one step to the next (cleared by ``reset``)."""

    nfs: NeuralFuzzy
    E: FloatArray
    q_arm0: FloatArray
    e_null: FloatArray
    x_null_d: FloatArray
    x_null_d_dot: FloatArray | None
    int_s: FloatArray


@dataclass
class Li2005Controller:
    """`oatrace.core.Controller` of seed 003 for a `MobileManipulator`.

    robot: the controller's model (kinematics, and for ``weighting = inertia`` the constant
    W = M_q(q(0))); path: x_d(t); centers (N_o, 3), radii (N_o,): ball obstacles [m];
    tau_max (n + 2,): actuator limits [N m]; h_lo, h_hi (n + 2,): the bounds of (18) (None:
    G_bar(q(0)) -+ cfg.h_margin); dt: control period [s].
    """

    robot: MobileManipulator
    cfg: Li2005Config
    path: SpatialPath
    centers: FloatArray
    radii: FloatArray
    tau_max: FloatArray
    dt: float
    points: tuple[CandidatePoint, ...] = field(init=False)
    W: FloatArray = field(init=False)
    h_lo: FloatArray = field(init=False)
    h_hi: FloatArray = field(init=False)
    x_lo: FloatArray = field(init=False)
    x_hi: FloatArray = field(init=False)
    _run: _Run | None = field(init=False, default=None)
    last: dict[str, FloatArray] = field(init=False, default_factory=dict)
    """The last step's decision plus ``h_hat``, ``qsd`` (q_sd'), the unclipped torque
    ``tau_raw`` and Phi ``potential``."""

    def __post_init__(self) -> None:
        self.points = candidate_points(self.robot)
        m = self.robot.n + 2
        self.W = np.eye(m)
        self.h_lo = self.h_hi = np.zeros(m)
        self.x_lo = self.x_hi = np.zeros(0)

    # ---- Controller protocol
    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        """Start a run at z0 = (zeta(0), q'(0)); the law is deterministic (seed unused)."""
        del seed
        cfg, robot = self.cfg, self.robot
        nz, m = robot.nz, robot.n + 2
        z0 = np.asarray(z0, float)
        zeta0, qd0 = z0[:nz], z0[nz:]
        Mq, _, Gq = robot.reduced(zeta0, np.zeros(m))
        self.W = Mq.copy() if cfg.weighting == "inertia" else np.eye(m)
        J = robot.jacobian(zeta0)
        E = null_seed(J, self.W)
        ts = task_space(J, self.W, E)
        G_bar = ts.J_E_inv.T @ Gq
        self.h_lo, self.h_hi = G_bar - cfg.h_margin, G_bar + cfg.h_margin
        xd, xdd, xddd = self.path.at(0.0)
        x_Ed = np.concatenate([xd, np.zeros(m - 3)])
        x_in0 = np.concatenate([zeta0, np.zeros(m), x_Ed, np.zeros(2 * m)])
        r_pos, r_vel, r_acc = cfg.nfs_range_pos, cfg.nfs_range_vel, cfg.nfs_range_acc
        half = np.concatenate([np.full(nz, r_pos), np.full(m, r_vel), np.full(m, r_pos),
                               np.full(m, r_vel), np.full(m, r_acc)])
        self.x_lo, self.x_hi = x_in0 - half, x_in0 + half
        nfs = NeuralFuzzy.initial(self.x_lo, self.x_hi, self.h_lo, self.h_hi, cfg.N_r)
        self._run = _Run(nfs=nfs, E=E, q_arm0=zeta0[7:].copy(), e_null=np.zeros(m - 3),
                         x_null_d=np.zeros(m - 3), x_null_d_dot=None, int_s=np.zeros(m))
        del qd0

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        del scenario
        if self._run is None:
            self.reset(z)
        run = self._run
        assert run is not None
        cfg, robot, dt = self.cfg, self.robot, self.dt
        nz, m = robot.nz, robot.n + 2
        z = np.asarray(z, float)
        zeta, qd = z[:nz], z[nz:]
        ts: TaskSpace = task_space(robot.jacobian(zeta), self.W, run.E)
        x = robot.end_effector(zeta)
        x_dot = ts.J @ qd
        xn_dot = ts.J_E[3:] @ qd
        x_d, x_d_dot, x_d_ddot = self.path.at(t)
        sm = self_motion(robot, zeta, self.points, self.centers, self.radii, d_c=cfg.d_c,
                         k_phi=cfg.k_phi, posture_gain=cfg.posture_gain, q_arm0=run.q_arm0,
                         qsd_max=cfg.qsd_max)
        xn_d_dot = ts.J_E[3:] @ sm.qsd
        prev = run.x_null_d_dot
        xn_d_ddot = np.zeros(m - 3) if prev is None else (xn_d_dot - prev) / dt
        e = np.concatenate([x - x_d, run.e_null])
        e_dot = np.concatenate([x_dot - x_d_dot, xn_dot - xn_d_dot])
        s = e_dot + cfg.Lambda * e
        x_Ed = np.concatenate([x_d, run.x_null_d])
        x_in = np.concatenate([zeta, qd, x_Ed, np.concatenate([x_d_dot, xn_d_dot]),
                               np.concatenate([x_d_ddot, xn_d_ddot])])
        h_hat = run.nfs.adapt(x_in, s, dt, (cfg.gamma_mu, cfg.gamma_sigma, cfg.gamma_w),
                              cfg.sigma_floor)
        robust = np.sign(s) if cfg.boundary_layer == 0 else np.clip(s / cfg.boundary_layer,
                                                                     -1.0, 1.0)
        tau_bar = h_hat - cfg.K * robust - cfg.K_P * s - cfg.K_I * run.int_s
        tau_raw = ts.J_E.T @ tau_bar
        tau = np.clip(tau_raw, -self.tau_max, self.tau_max)
        # integrate the controller's states over [t, t + dt)
        run.int_s = run.int_s + dt * s
        run.e_null = run.e_null + dt * (xn_dot - xn_d_dot)
        run.x_null_d = run.x_null_d + dt * xn_d_dot
        run.x_null_d_dot = xn_d_dot
        # what is recorded (a 20 s run at 5 ms must stay under 3 MB: h_hat, q_sd', the
        # unclipped torque and Phi are kept on the controller only; Phi follows from the
        # distances)
        decision = {
            "x_d": x_d, "x": x, "x_d_dot": x_d_dot, "x_dot": x_dot, "e_null": e[3:], "s": s,
            "distance": sm.distances.ravel(), "critical": sm.critical.ravel(),
            "nfs_norms": run.nfs.norms(), "sigma_min": np.array([ts.sigma_min]),
        }  # fmt: skip
        self.last = {**decision, "h_hat": h_hat, "qsd": sm.qsd, "tau_raw": tau_raw,
                     "potential": np.array([sm.potential])}
        return StepResult(u=tau, mode=Mode.LOCAL_GAIN, stats=SolverStats.none(),
                          decision=decision)
