"""Certificates: pure functions ``(Recording) -> Certificate`` recomputed from the raw data.

Nothing here imports the controllers, the simulation, the set library or any solver:
each certificate re-derives its verdict from the recorded states, inputs, obstacles,
set parameters and solver outputs, and never trusts a logged verdict or flag.

``ALL_CERTIFICATES`` is a plain tuple (no registry filled by importing), in the order
the CLI shows them. Groups (SPEC §5): constraints (`input_bounds`, `state_bounds`,
`obstacle_clearance`), set membership (`membership_claims`, `membership_successor`),
UUB (`uub`), feasibility (`online_feasibility`, `solver_status`, `offline_sets`).
"""

from oatrace.analysis.certificates._verdict import (
    DEFAULT_TOL,
    MAX_TOL,
    Certificate,
    Verdict,
)
from oatrace.analysis.certificates.completeness import completeness
from oatrace.analysis.certificates.constraints import (
    input_bounds,
    obstacle_clearance,
    state_bounds,
)
from oatrace.analysis.certificates.dynamics import disturbance_bound
from oatrace.analysis.certificates.feasibility import (
    offline_sets,
    online_feasibility,
    solver_status,
)
from oatrace.analysis.certificates.membership import membership_claims, membership_successor
from oatrace.analysis.certificates.switching import (
    displacement,
    family_sets,
    family_transitions,
    scenario_changes,
    uub_switching,
)
from oatrace.analysis.certificates.uub import uub
from oatrace.analysis.certificates.vpc import VPC_CERTIFICATES

ALL_CERTIFICATES = (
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

SWITCHING_CERTIFICATES = (
    *(c for c in ALL_CERTIFICATES if c is not uub),
    scenario_changes,
    family_transitions,
    displacement,
    uub_switching,
    family_sets,
)
"""The set-theoretic certificates plus those of the switching scheme (seed 000 §4.3);
`uub_switching` (Proposition 4: UUB after the last scenario change) replaces `uub`."""

SUITES: dict[str, tuple] = {
    "settheoretic-lti": (completeness, *ALL_CERTIFICATES),
    "vpc": (completeness, *VPC_CERTIFICATES),
    "settheoretic-switching": (completeness, *SWITCHING_CERTIFICATES),
}
"""Controller name (metadata key ``controller``) -> the certificates that apply to its runs.
Every suite starts with `completeness` (the declared sample grid is all there: missing
evidence is never proof). A controller family adds its tuple here; recordings without
the key get ALL_CERTIFICATES."""


def suite_for(rec: object) -> tuple:
    """The certificates for a recording, chosen by its recorded controller name."""
    meta = getattr(rec, "meta", None) or {}
    return SUITES.get(meta.get("controller", ""), ALL_CERTIFICATES)


__all__ = [
    "ALL_CERTIFICATES",
    "SUITES",
    "SWITCHING_CERTIFICATES",
    "DEFAULT_TOL",
    "MAX_TOL",
    "Certificate",
    "Verdict",
    "completeness",
    "displacement",
    "disturbance_bound",
    "family_sets",
    "family_transitions",
    "input_bounds",
    "membership_claims",
    "membership_successor",
    "obstacle_clearance",
    "offline_sets",
    "scenario_changes",
    "online_feasibility",
    "solver_status",
    "state_bounds",
    "suite_for",
    "uub",
    "uub_switching",
]
