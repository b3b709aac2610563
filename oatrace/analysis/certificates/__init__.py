"""Certificates: pure functions ``(Recording) -> Certificate`` recomputed from the raw data.

Nothing here imports the controllers, the simulation, the set library or any solver:
each certificate re-derives its verdict from the recorded states, inputs, obstacles,
set parameters and solver outputs, and never trusts a logged verdict or flag.

Layout, by kind:

- `generic`: certificates that apply to every family and know none of them
  (`completeness`, `input_bounds`, `state_bounds`, `obstacle_clearance`,
  `disturbance_bound`, and `check_solver_status` judged by a family's `StatusPolicy`);
- `settheoretic`: seed 000 (`membership_claims`, `membership_successor`, `uub`,
  `online_feasibility`, `offline_sets`);
- `switching`: the switching scheme of seed 000 §4.3; `switching_safety`: its full-state
  admission test and the clearance of every claimed set;
- `vpc`: visual predictive control, seed 001;
- `sos_chain`: the SOS one-step chain of seed 000 on the unicycle's v-form (issue 11),
  float or exact (`exact_mode`); `sos_loop`: the closed-loop SOS run (one or several
  families); `sos_switching`: its routes' clearance and its scenario changes' admission;
- `_suites`: the table of suites and solver-status policies, one entry per family.

``SUITES`` is a plain dict (no registry filled by importing), each suite in the order the
CLI shows it.
"""

from oatrace.analysis.certificates._suites import (
    ALL_CERTIFICATES,
    SETTHEORETIC_STATUS,
    STATUS_POLICIES,
    SUITES,
    SWITCHING_CERTIFICATES,
    VPC_CERTIFICATES,
    VPC_STATUS,
    CertificateFn,
    UnknownFamilyError,
    family_of,
    solver_status,
    suite_for,
    vpc_solver_status,
)
from oatrace.analysis.certificates._verdict import (
    DEFAULT_TOL,
    MAX_TOL,
    Certificate,
    Verdict,
)
from oatrace.analysis.certificates.generic import (
    ModeRule,
    StatusPolicy,
    check_solver_status,
    completeness,
    disturbance_bound,
    input_bounds,
    obstacle_clearance,
    state_bounds,
)
from oatrace.analysis.certificates.settheoretic import (
    membership_claims,
    membership_successor,
    offline_sets,
    online_feasibility,
    uub,
)
from oatrace.analysis.certificates.sos_chain import (
    SOS_CHAIN_CERTIFICATES,
    exact_mode,
    sos_chain_complete,
    sos_chain_links,
    sos_limits,
    sos_one_step,
)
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

__all__ = [
    "ALL_CERTIFICATES",
    "DEFAULT_TOL",
    "MAX_TOL",
    "SETTHEORETIC_STATUS",
    "SOS_CHAIN_CERTIFICATES",
    "STATUS_POLICIES",
    "SUITES",
    "SWITCHING_CERTIFICATES",
    "VPC_CERTIFICATES",
    "VPC_STATUS",
    "Certificate",
    "CertificateFn",
    "ModeRule",
    "StatusPolicy",
    "UnknownFamilyError",
    "Verdict",
    "check_solver_status",
    "claimed_set_clearance",
    "completeness",
    "displacement",
    "disturbance_bound",
    "exact_mode",
    "family_of",
    "family_sets",
    "family_transitions",
    "input_bounds",
    "membership_claims",
    "membership_successor",
    "obstacle_clearance",
    "offline_sets",
    "online_feasibility",
    "scenario_changes",
    "solver_status",
    "sos_chain_complete",
    "sos_chain_links",
    "sos_limits",
    "sos_one_step",
    "sos_route_clearance",
    "sos_switching_admissible",
    "state_bounds",
    "suite_for",
    "switching_admissible",
    "uub",
    "uub_switching",
    "vpc_solver_status",
]
