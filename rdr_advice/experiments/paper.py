"""The numbers the authors report, for the report's side-by-side tables and the claims.

From [NCA] Bignold et al. 2021, "Persistent rule-based interactive reinforcement learning"
(Tables 5, 6, 7). Interactions are totals per experiment as printed; the percentages are the
printed shares of steps with an interaction. :data:`INFERRED_STEPS_PER_RUN` is not printed by
the authors: it is our inference from Table 5 (count / share).
"""

from __future__ import annotations

__all__ = ["TABLE5", "TABLE6", "TABLE7", "INFERRED_STEPS_PER_RUN"]

#: Table 5, mountain car: user -> ((non-persistent interactions, %), (persistent, %))
TABLE5 = {
    "evaluative optimistic": (("npe-o", 58355, "100%"), ("pe-o", 668, "0.91%")),
    "evaluative realistic": (("npe-r", 486503, "26.86%"), ("pe-r", 117, "0.01%")),
    "evaluative pessimistic": (("npe-p", 500499, "13.43%"), ("pe-p", 47, "<0.01%")),
    "informative optimistic": (("npi-o", 54083, "100%"), ("pi-o", 253, "0.46%")),
    "informative realistic": (("npi-r", 134590, "47.31%"), ("pi-r", 255, "0.01%")),
    "informative pessimistic": (("npi-p", 193170, "23.65%"), ("pi-p", 63, "0.38%")),
}

#: Table 6, mountain car: knowledge level -> ((state-based key, interactions), (rule-based, ...))
TABLE6 = {
    "FULL": (("state-full", 254), ("rule-full", 2)),
    "HALF": (("state-half", 227), ("rule-half", 3)),
    "QUARTER": (("state-quarter", 139), ("rule-quarter", 3)),
    "MIDDLE": (("state-middle", 45), ("rule-middle", 3)),
}

#: Table 7, self-driving car: interactions of the state-based and rule-based agents
TABLE7 = {"state-based": ("state-avoid", 232), "rule-based": ("rule-avoid", 2)}

#: steps per run implied by Table 5's persistent counts and shares (an inference, rounded):
#: PI-O 253 interactions at 0.46% of steps, PE-O 668 at 0.91%
INFERRED_STEPS_PER_RUN = {"pi-o": 55_000, "pe-o": 73_000}
