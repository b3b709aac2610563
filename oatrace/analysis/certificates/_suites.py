"""The certificate suite of each controller family, and each family's solver-status policy.

One explicit table (no registry filled by importing): the recording's ``controller``
metadata names its family; a recording whose family is missing or not listed is an
error (`UnknownFamilyError`), never silently checked with another family's suite.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from oatrace.analysis.certificates._verdict import Certificate
from oatrace.analysis.certificates.defoort import (
    defoort_arrival,
    defoort_clearance,
    defoort_conflict_sets,
    defoort_ism,
    defoort_links,
    defoort_perturbation,
    defoort_plans,
    defoort_separation,
    defoort_tracking,
    plans_recheck,
)
from oatrace.analysis.certificates.generic import (
    ModeRule,
    StatusPolicy,
    completeness,
    disturbance_bound,
    input_bounds,
    obstacle_clearance,
    solver_status_certificate,
    state_bounds,
)
from oatrace.analysis.certificates.li2005 import LI2005_CERTIFICATES
from oatrace.analysis.certificates.settheoretic import (
    membership_claims,
    membership_successor,
    offline_sets,
    online_feasibility,
    online_recheck,
    uub,
)
from oatrace.analysis.certificates.sos_chain import SOS_CHAIN_CERTIFICATES
from oatrace.analysis.certificates.sos_loop import SOS_LOOP_CERTIFICATES
from oatrace.analysis.certificates.sos_switching import (
    sos_route_clearance,
    sos_switching_admissible,
)
from oatrace.analysis.certificates.switching import (
    displacement,
    family_sets,
    family_transitions,
    scenario_changes,
    uub_switching,
)
from oatrace.analysis.certificates.switching_safety import (
    claimed_set_clearance,
    switching_admissible,
)
from oatrace.analysis.certificates.vpc import (
    plan_recheck,
    vpc_clearance,
    vpc_convergence,
    vpc_input_bounds,
    vpc_model_consistency,
    vpc_online_feasibility,
    vpc_stuck,
    vpc_terminal_constraint,
)
from oatrace.core import RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

CertificateFn = Callable[["Recording"], Certificate]
"""A certificate: a pure function of a recording."""

# --------------------------------------------------------------------------- status policies

SETTHEORETIC_STATUS = StatusPolicy(
    name="solver_status",
    modes={
        # the online program (55)-(57): optimal, or its logged solution re-checked
        "online_qp": ModeRule(accept=frozenset({"optimal"}),
                              recheck=frozenset({"inaccurate", "not_solved"})),
        # u = u_eq + K (z - c): no solver call (its law is re-checked by online_feasibility)
        "local_gain": ModeRule(accept=frozenset({"optimal", "not_solved"}),
                               recheck=frozenset({"inaccurate"})),
    },
    claims=True,
    recheck=online_recheck,
)
"""Set-theoretic controllers (seed 000): every step claims a set; an inaccurate or
unsolved step is accepted only when `online_recheck` of its recorded z, u and decision
holds."""

VPC_STATUS = StatusPolicy(
    name="vpc_solver_status",
    modes={
        # the NMPC: optimal, or an inaccurate solve whose logged plan re-checks (9), (10), (8)
        "nmpc": ModeRule(accept=frozenset({"optimal"}), recheck=frozenset({"inaccurate"})),
    },
    recheck=plan_recheck,
)
"""Visual predictive control (seed 001): an inaccurate solve is accepted only when
`plan_recheck` of its logged plan holds (move bounds, arc clearance, terminal set)."""

DEFOORT_STATUS = StatusPolicy(
    name="defoort_solver_status",
    modes={
        # an update's SQP: optimal, or an inaccurate solve whose plan re-checks against the
        # announced plans (`plans_recheck`); between updates no solver runs (not_solved)
        "nmpc": ModeRule(accept=frozenset({"optimal", "not_solved"}),
                         recheck=frozenset({"inaccurate"})),
    },
    recheck=plans_recheck,
)
"""Decentralized robust RHC (seed 002): a kept previous plan (fallback) is a violation."""
LI2005_STATUS = StatusPolicy(
    name="li2005_solver_status",
    modes={
        # the closed-form law (20): no solver call, so its status is "not_solved"
        "local_gain": ModeRule(accept=frozenset({"not_solved"})),
    },
)
"""Mobile manipulator (seed 003): no online solver; every step must be the closed-form law
(any other mode, or a fallback, is a violation)."""

SOS_STATUS = StatusPolicy(
    name="sos_solver_status",
    modes={
        # (55)-(57) by the fast exact solver (closed form, Newton on the secular equation)
        "online_qp": ModeRule(accept=frozenset({"optimal"})),
        # k = 0: the rest law tau = K_0 xi in T_0, no solver (its set is sos_membership's)
        "local_gain": ModeRule(accept=frozenset({"not_solved"})),
    },
    claims=True,
)
"""The closed-loop SOS controller (seed 000 section 5 on the unicycle): a state outside
every set (the fallback rest law) is a violation."""

solver_status = solver_status_certificate(SETTHEORETIC_STATUS)
sos_solver_status = solver_status_certificate(SOS_STATUS)
defoort_solver_status = solver_status_certificate(DEFOORT_STATUS)
vpc_solver_status = solver_status_certificate(VPC_STATUS)
li2005_solver_status = solver_status_certificate(LI2005_STATUS)

# --------------------------------------------------------------------------- suites

ALL_CERTIFICATES: tuple[CertificateFn, ...] = (
    input_bounds,
    state_bounds,
    disturbance_bound,
    obstacle_clearance,
    membership_claims,
    membership_successor,
    uub,
    online_feasibility,
    solver_status,
    offline_sets,
)
"""Every set-theoretic certificate, in display order; each is ``(rec) -> Certificate``."""

SWITCHING_CERTIFICATES: tuple[CertificateFn, ...] = (
    *(c for c in ALL_CERTIFICATES if c is not uub),
    scenario_changes,
    switching_admissible,
    family_transitions,
    claimed_set_clearance,
    displacement,
    uub_switching,
    family_sets,
)
"""The set-theoretic certificates plus those of the switching scheme (seed 000 §4.3);
`uub_switching` (Proposition 4: UUB after the last scenario change) replaces `uub`."""

VPC_CERTIFICATES: tuple[CertificateFn, ...] = (
    vpc_input_bounds,
    vpc_model_consistency,
    vpc_clearance,
    vpc_terminal_constraint,
    vpc_online_feasibility,
    vpc_solver_status,
    vpc_convergence,
    vpc_stuck,
)
"""The VPC suite, in display order."""

DEFOORT_CERTIFICATES: tuple[CertificateFn, ...] = (
    input_bounds,
    defoort_perturbation,
    defoort_separation,
    defoort_links,
    defoort_clearance,
    defoort_plans,
    defoort_conflict_sets,
    defoort_solver_status,
    defoort_tracking,
    defoort_ism,
    defoort_arrival,
)
"""The suite of the decentralized robust RHC (seed 002) and its centralized reference."""
LI2005_SUITE: tuple[CertificateFn, ...] = (
    input_bounds, *LI2005_CERTIFICATES, li2005_solver_status,
)
"""The mobile-manipulator suite (seed 003), in display order."""

SUITES: dict[str, tuple[CertificateFn, ...]] = {
    "settheoretic-lti": (completeness, *ALL_CERTIFICATES),
    "settheoretic-switching": (completeness, *SWITCHING_CERTIFICATES),
    "vpc": (completeness, *VPC_CERTIFICATES),
    "defoort": (completeness, *DEFOORT_CERTIFICATES),
    "li2005": (completeness, *LI2005_SUITE),
    # an offline SOS chain (`oatrace offline franze2015`): no samples, so its own
    # completeness (`sos_chain_complete`) replaces the grid's
    "sos-offline": SOS_CHAIN_CERTIFICATES,
    # the closed loop on the unicycle (experiment franze2015): the run, then its chain
    "sos": (completeness, input_bounds, state_bounds, obstacle_clearance,
            sos_route_clearance, sos_switching_admissible,
            *SOS_LOOP_CERTIFICATES, sos_solver_status, *SOS_CHAIN_CERTIFICATES),
}
"""Controller name (metadata key ``controller``) -> the certificates that apply to its runs.
Every suite starts with `completeness` (the declared sample grid is all there: missing
evidence is never proof). A controller family adds its tuple here."""

STATUS_POLICIES: dict[str, StatusPolicy] = {
    "settheoretic-lti": SETTHEORETIC_STATUS,
    "settheoretic-switching": SETTHEORETIC_STATUS,
    "vpc": VPC_STATUS,
    "defoort": DEFOORT_STATUS,
    "li2005": LI2005_STATUS,
    "sos": SOS_STATUS,
}
"""Controller name -> the solver-status policy its suite's status certificate applies."""

OFFLINE_SUITES = frozenset({"sos-offline"})
"""Suites of offline artefacts (designed sets, no samples): no online solver runs and no
run to draw, so they have no status policy and no report figures; every other suite has
both."""


class UnknownFamilyError(RecordingError):
    """The recording names no controller family, or one that has no certificate suite."""


def family_of(rec: Recording, known: Mapping[str, object] | None = None) -> str:
    """The recording's controller family (metadata ``controller``), checked against
    ``known`` (default `SUITES`); raises `UnknownFamilyError` with one line."""
    table = SUITES if known is None else known
    name = (getattr(rec, "meta", None) or {}).get("controller")
    if name in table:
        return str(name)
    what = "no controller family (metadata 'controller' missing)" if not name else (
        f"unknown controller family {name!r}")
    src = getattr(rec, "path", None) or "the recording"
    raise UnknownFamilyError(f"{src}: {what}; known: {', '.join(sorted(table))}")


def suite_for(rec: Recording) -> tuple[CertificateFn, ...]:
    """The certificates for a recording, chosen by its recorded controller family."""
    return SUITES[family_of(rec)]
