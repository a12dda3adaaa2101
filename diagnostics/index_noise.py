"""The sideband index against the record's own noise: a threshold no lower than noise alone passes.

The index's band holds the baseline's records, read through their own noise
(:mod:`diagnostics.sidebands`). A record whose broadband response at the sidebands is many times
theirs (another day's sensor noise, or a drivetrain ringing at its mesh mode) reads a large index
from noise alone: the noise-subtracted excess ``sum_s A_s^2 - (N_s / N_c) sum_c A_c^2`` has mean
zero but a standard deviation that grows with the noise's mean square. So the index's threshold
for a record is also at least the index that ``k`` such standard deviations give,
``sqrt(k)`` times the record's :data:`~diagnostics.sidebands.SIDEBAND_INDEX_NOISE_FEATURE`;
where that raises it, the diagnosis says so in a note.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from diagnostics.baseline import Band
from diagnostics.features import Features
from diagnostics.findings import Finding
from diagnostics.sidebands import SIDEBAND_FEATURE, SIDEBAND_INDEX_NOISE_FEATURE

__all__ = ["above_index_noise"]


def above_index_noise(finding: Finding, features: Features, bands: Mapping[str, Band],
                      k: float) -> tuple[Finding, str | None]:
    """The sideband index's finding with its threshold raised to the record's noise floor, and the
    note that says so (None where the band's threshold already lies above it).

    Parameters
    ----------
    finding : Finding
        The index's band check (:func:`diagnostics.findings.check_band`).
    features : Features
        The record's features; without :data:`~diagnostics.sidebands.SIDEBAND_INDEX_NOISE_FEATURE`
        (a record read before it existed, or one without an index) the finding is kept.
    bands : mapping
        The baseline's bands at the record's speed; the noise floor's band, where the baseline
        holds one, gives the note its records' typical floor.
    k : float
        Standard deviations of the noise-only excess the index must pass.

    Examples
    --------
    >>> from diagnostics.findings import check_band, Margin
    >>> band = Band(min=0.01, max=0.05, mean=0.03, std=0.01, count=20)
    >>> f = check_band("crack", "sideband_index", 0.3, band, Margin(0.0), "above")
    >>> feats = Features(crank_hz=30.0, indices={"sideband_index": 0.3, "sideband_index_noise": 0.2})
    >>> raised, note = above_index_noise(f, feats, {}, 5.0)
    >>> round(raised.threshold, 4), raised.exceeded
    (0.4472, False)
    """
    noise = features.values().get(SIDEBAND_INDEX_NOISE_FEATURE)
    if finding.feature != SIDEBAND_FEATURE or noise is None:
        return finding, None
    floor = math.sqrt(k) * noise
    if floor <= finding.threshold:
        return finding, None
    raised = dataclasses.replace(finding, threshold=floor, margin=floor - finding.band.max,
                                 exceeded=bool(finding.value > floor))
    typical = bands.get(SIDEBAND_INDEX_NOISE_FEATURE)
    against = (f", {noise / typical.mean:.3g} times the {typical.mean:.3g} typical of the baseline's records"
               if typical is not None and typical.mean > 0.0 else "")
    note = (f"crack: the sideband index's threshold is raised from {finding.threshold:.3g} to {floor:.3g} by this "
            f"record's own noise (its noise floor {noise:.3g}{against}): noise alone reads an index up to about "
            f"that, so only a crack beyond it is called; record again on a quieter day if a crack must be ruled "
            f"out here")
    return raised, note
