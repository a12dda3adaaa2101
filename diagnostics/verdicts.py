"""The verdict vocabulary: every verdict a diagnosis can return, and which of them are faults.

Defined once here and imported by the rules, the service's schemas, store, CLI and page
script (served from this list), and the tests.

- ``normal``: no rule fired, and the baseline describes the machine.
- ``misfire``, ``crack``, ``misfire+crack``: the fault rules fired (:data:`FAULT_VERDICTS`).
- ``baseline-mismatch``: the baseline does not describe this machine (its engine orders
  differ from the bands by one common factor, which no fault produces); no fault
  judgement is made. Not a fault.
- ``no-baseline``: the baseline does not cover the recording's speed or a band a rule needs.

>>> "baseline-mismatch" in VERDICTS, is_fault("baseline-mismatch"), is_fault("misfire+crack")
(True, False, True)
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["FAULT_VERDICTS", "UNJUDGED_VERDICTS", "VERDICTS", "Verdict", "faults_of", "is_fault"]

#: A verdict on one recording.
Verdict = Literal["normal", "misfire", "crack", "misfire+crack", "baseline-mismatch", "no-baseline"]
#: Every verdict :func:`diagnostics.rules.diagnose` can return, in display order.
VERDICTS: tuple[Verdict, ...] = get_args(Verdict)
#: The verdicts that report a fault (``--fail-on fault``, fault alarms).
FAULT_VERDICTS: frozenset[Verdict] = frozenset({"misfire", "crack", "misfire+crack"})
#: The verdicts that make no judgement on the machine's condition: they neither open nor clear
#: an alarm, and are no evidence of health either.
UNJUDGED_VERDICTS: frozenset[Verdict] = frozenset({"baseline-mismatch", "no-baseline"})


def is_fault(verdict: str) -> bool:
    """Whether ``verdict`` reports a fault (``baseline-mismatch`` and ``no-baseline`` do not)."""
    return verdict in FAULT_VERDICTS


def faults_of(verdict: str) -> frozenset[str]:
    """The faults a verdict reports (``misfire+crack`` reports both; a non-fault none).

    >>> sorted(faults_of("misfire+crack")), faults_of("baseline-mismatch")
    (['crack', 'misfire'], frozenset())
    """
    if verdict not in FAULT_VERDICTS:
        return frozenset()
    return frozenset(verdict.split("+"))
