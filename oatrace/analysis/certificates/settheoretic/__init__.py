"""Certificates of the set-theoretic controllers (seed 000): set membership and its
successor (`membership`), ultimate boundedness (`uub`), the online programs re-checked
(`online`) and the offline sets with their certificates (`offline`)."""

from oatrace.analysis.certificates.settheoretic.membership import (
    membership_claims,
    membership_successor,
)
from oatrace.analysis.certificates.settheoretic.offline import offline_sets
from oatrace.analysis.certificates.settheoretic.online import online_feasibility, online_recheck
from oatrace.analysis.certificates.settheoretic.uub import uub

__all__ = [
    "membership_claims",
    "membership_successor",
    "offline_sets",
    "online_feasibility",
    "online_recheck",
    "uub",
]
