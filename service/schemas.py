"""Request and response schemas of the API (separate from the ORM models).

Naming: ``…Create`` for request bodies, ``…Public`` for one resource in a
response, ``…List`` for a page of them (``data``, ``count``, ``next_cursor``).
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from diagnostics import DEFAULT_GRID_HZ, SENSOR_PRESETS, SensorName, TraceFormat, Verdict
from simulator import SPEED_RANGE_HZ, MeanLoad, OperatingPoint

__all__ = [
    "AlarmAcknowledge",
    "AlarmList",
    "AlarmPublic",
    "ApiKeyCreate",
    "ApiKeyCreated",
    "ApiKeyList",
    "ApiKeyPublic",
    "AssetCreate",
    "AssetDeleted",
    "AssetList",
    "AssetPublic",
    "AssetUpdate",
    "BaselineDeleted",
    "BaselineFromRecordings",
    "BaselineList",
    "BaselinePublic",
    "BaselineSimulate",
    "BaselineSummary",
    "CalibrationJobParams",
    "CommissionJobParams",
    "DiagnosisList",
    "DiagnosisPublic",
    "DiagnosisSummary",
    "Health",
    "IasSeries",
    "JobActivation",
    "JobList",
    "JobPublic",
    "Name",
    "ReanalysisChunkParams",
    "ReanalysisParams",
    "RecordingDeleted",
    "RecordingForm",
    "RecordingList",
    "RecordingPublic",
    "RecordingSummary",
    "SensorPreset",
    "SensorUpdate",
    "Spectrum",
    "ToleranceBandRequest",
    "TraceFormat",
    "TrendBand",
    "TrendList",
    "TrendPoint",
    "UtcDatetime",
    "Verdict",
    "WebhookDeliveryList",
    "WebhookDeliveryPublic",
]

Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]


def _no_nul(v: str) -> str:
    if "\x00" in v:
        raise ValueError("text must not contain NUL characters")
    return v


def _to_utc(v: dt.datetime) -> dt.datetime:
    try:
        return v.astimezone(dt.UTC)
    except (OverflowError, ValueError) as exc:
        raise ValueError("timestamp out of range") from exc


def _finite_json(v: dict[str, Any]) -> dict[str, Any]:
    try:
        json.dumps(v, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError("must be plain JSON with finite numbers") from exc
    if _has_nul(v):
        raise ValueError("text must not contain NUL characters")
    return v


def _has_nul(v: Any) -> bool:
    if isinstance(v, str):
        return "\x00" in v
    if isinstance(v, dict):
        return any(_has_nul(k) or _has_nul(x) for k, x in v.items())
    if isinstance(v, list):
        return any(_has_nul(x) for x in v)
    return False


#: Parameter sets an asset may name (``simulator.presets.PARAMETER_SETS``; a test
#: keeps the two equal). Anything else must be given inline as a parameter dict.
PARAMETER_SET_NAMES = ("paper", "physical", "identified")


def _asset_params(v: dict[str, Any]) -> dict[str, Any]:
    for key in ("parameter_set", "parameters"):
        spec = v.get(key)
        if spec is None or isinstance(spec, dict):
            continue
        if not isinstance(spec, str) or spec not in PARAMETER_SET_NAMES:
            raise ValueError(
                f"{key} must name a parameter set ({', '.join(PARAMETER_SET_NAMES)}) or be an "
                "inline parameter object; files cannot be referenced"
            )
    return v


#: Free text: any characters but NUL (PostgreSQL cannot store it). The schema states the rule as a
#: pattern; the validator refuses with its own sentence.
Text = Annotated[str, AfterValidator(_no_nul), Field(json_schema_extra={"pattern": "^[^\\x00]*$"})]


_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*")


def _iso_datetime(v: Any) -> Any:
    """A date-time is an ISO 8601 / RFC 3339 string (as the schema says), never a number
    (lax parsing would read ``until=0`` as 1970-01-01)."""
    if isinstance(v, bool | int | float) or (isinstance(v, str) and _NUMBER.fullmatch(v)):
        raise ValueError("expected a date-time with a time zone (ISO 8601, e.g. 2026-12-12T09:30:00+01:00), "
                         "not a number")
    if isinstance(v, str):
        try:
            return dt.datetime.fromisoformat(v.strip())
        except ValueError:
            raise ValueError(f"not an ISO 8601 date-time: {v[:60]!r}") from None
    return v


#: A timezone-aware timestamp given as an ISO 8601 string (or a datetime), normalised to UTC.
UtcDatetime = Annotated[AwareDatetime, BeforeValidator(_iso_datetime), AfterValidator(_to_utc)]


def _integral_numbers(data: Any) -> Any:
    """JSON Schema's ``integer`` takes ``68.0``: a field's (or list item's) integral float is that int.

    Dict values are left alone (an inline parameter object keeps its numbers as sent)."""
    if not isinstance(data, dict):
        return data

    def fix(v: Any) -> Any:
        if isinstance(v, float) and v.is_integer() and abs(v) < 2**63:
            return int(v)
        if isinstance(v, list):
            return [fix(x) for x in v]
        return v

    return {k: fix(v) for k, v in data.items()}


class _Request(BaseModel):
    """A JSON request body: values of the types the schema says, never coerced (``"0.5"`` is no number,
    ``1`` no boolean); ints are numbers, and an integral number (``3.0``) is an integer."""

    model_config = ConfigDict(strict=True)

    @model_validator(mode="before")
    @classmethod
    def _integers(cls, data: Any) -> Any:
        return _integral_numbers(data)
JsonDict = Annotated[dict[str, Any], AfterValidator(_finite_json)]
AssetParams = Annotated[dict[str, Any], AfterValidator(_finite_json), AfterValidator(_asset_params)]
JobStatus = Literal["queued", "running", "succeeded", "failed"]
DiagnosisOrigin = Literal["upload", "reanalysis"]
RoleName = Literal["reader", "writer", "admin"]

#: Grid speeds a simulated baseline can be built at, Hz: the speeds the model is meant for
#: (:data:`simulator.SPEED_RANGE_HZ`; the identified model's validated range, the paper's
#: 20-40 Hz with a margin), which the simulation orchestration accepts
#: (service.pipeline.simulated.simulate_baseline).
MIN_GRID_HZ, MAX_GRID_HZ = SPEED_RANGE_HZ
#: Rounds of the sensor-chain correction of a model calibration: the default, and the most a
#: request may ask for (each moves the fit closer to its fixed point; measured on a drawn
#: machine: gas-torque scale error -1.0 % after two rounds, -0.3 % after three).
DEFAULT_CALIBRATION_ROUNDS = 3
MAX_CALIBRATION_ROUNDS = 5
#: Fewest variants per speed of a simulated baseline (a band needs a spread).
MIN_VARIANTS = 2
#: Fewest recordings a baseline from recordings needs (a grid point needs 3:
#: diagnostics.baseline.baseline_from_features, min_count).
MIN_RECORDINGS = 3

#: Accepted sample rates of uploaded traces, Hz.
MIN_SAMPLE_RATE_HZ = 100.0
MAX_SAMPLE_RATE_HZ = 10.0e6


class _Public(BaseModel):
    model_config = ConfigDict(from_attributes=True)


# -- assets ----------------------------------------------------------------------------


#: The sensor presets an asset's sensor may have: the extraction library's names (``diagnostics.SensorName``).
SensorPreset = SensorName


SensorLocation = Literal["driven-shaft", "crankshaft"]
#: The shaft a preset's sensor reads (``SensorConfig.shaft`` of ``diagnostics.SENSOR_PRESETS``) as a location.
PRESET_LOCATIONS: dict[str, SensorLocation] = {"driven": "driven-shaft", "crank": "crankshaft"}


def preset_defaults(preset: str) -> dict[str, Any]:
    """What a sensor preset fills in when a new sensor does not say: pulses per revolution and location.

    From ``diagnostics.SENSOR_PRESETS`` (the extraction's own presets).

    Examples
    --------
    >>> preset_defaults("driven-encoder"), preset_defaults("flywheel-pickup")
    ({'pulses_per_rev': 60, 'location': 'driven-shaft'}, {'pulses_per_rev': 86, 'location': 'crankshaft'})
    """
    config = SENSOR_PRESETS[preset]
    return {"pulses_per_rev": config.pulses_per_rev, "location": PRESET_LOCATIONS[config.shaft]}


class SensorCreate(_Request):
    """A sensor of a new asset; the preset alone is enough (it fills ``pulses_per_rev`` and ``location``)."""

    name: Name
    preset: SensorPreset
    location: SensorLocation | None = Field(
        default=None,
        description="Shaft the sensor reads: the driven shaft (after the gear) or the crankshaft; "
        "default the preset's (driven-encoder: driven-shaft, flywheel-pickup: crankshaft)",
    )
    description: Text = Field(default="", max_length=2000)
    pulses_per_rev: int | None = Field(
        default=None, ge=1, le=10_000,
        description="Pulses per shaft revolution; default the preset's (driven-encoder 60, flywheel-pickup 86)",
    )
    threshold_v: float | None = Field(
        default=None, ge=-1000, le=1000, description="Fixed threshold in V; null = preset's level"
    )
    hysteresis_v: float | None = Field(default=None, ge=0, le=1000, description="Hysteresis in V")

    @model_validator(mode="after")
    def _fill_from_preset(self) -> SensorCreate:
        filled = preset_defaults(self.preset)
        if self.pulses_per_rev is None:
            self.pulses_per_rev = int(filled["pulses_per_rev"])
        if self.location is None:
            self.location = filled["location"]
        return self


class SensorUpdate(BaseModel):
    """Changes to one sensor of an asset (fields left out stay as they are)."""

    model_config = ConfigDict(extra="forbid")

    name: Name = Field(description="The sensor to change")
    description: Text | None = Field(default=None, max_length=2000)
    pulses_per_rev: int | None = Field(default=None, ge=1, le=10_000, description="Pulses per shaft revolution")
    threshold_v: float | None = Field(
        default=None, ge=-1000, le=1000, description="Fixed threshold in V; null = the preset's level"
    )
    hysteresis_v: float | None = Field(default=None, ge=0, le=1000, description="Hysteresis in V; null = the preset's")


class AssetUpdate(BaseModel):
    """Changes to an asset (fields left out stay as they are); a sensor is named by ``name``."""

    model_config = ConfigDict(extra="forbid")

    description: Text | None = Field(default=None, max_length=2000)
    sensors: list[SensorUpdate] = Field(default_factory=list, max_length=16)


class AssetCreate(_Request):
    """A new engine + gearbox installation with its sensors."""

    name: Name
    description: Text = Field(default="", max_length=2000)
    pinion_teeth: int = Field(ge=1, le=1000)
    gear_teeth: int = Field(ge=1, le=1000)
    params: AssetParams = Field(
        default_factory=lambda: {"parameter_set": "paper"},
        description="Simulation parameters of the installation: parameter_set names a set "
        "(paper, physical, identified) or parameters gives one inline",
    )
    sensors: list[SensorCreate] = Field(min_length=1, max_length=16)


class SensorPublic(_Public):
    """A sensor and the baseline it is judged against."""

    name: str
    preset: str
    location: str
    description: str
    pulses_per_rev: int
    threshold_v: float | None = Field(description="Fixed threshold in V; null = adaptive/preset")
    hysteresis_v: float | None
    crank_ratio: float = Field(description="Crankshaft frequency / sensor shaft frequency")
    active_baseline_id: int | None


class AssetPublic(_Public):
    """An installation with its sensors."""

    id: int
    name: str
    description: str
    pinion_teeth: int
    gear_teeth: int
    params: dict[str, Any]
    created_at: dt.datetime
    sensors: list[SensorPublic]


class AssetList(BaseModel):
    """All assets."""

    data: list[AssetPublic]
    count: int


# -- recordings and diagnoses ----------------------------------------------------------




class RecordingForm(BaseModel):
    """The text fields of a trace upload (the file goes in the ``file`` part)."""

    model_config = ConfigDict(extra="forbid")  # form fields are text: read as the schema's types

    asset: Name
    sensor: Name
    sample_rate_hz: float | None = Field(
        default=None,
        ge=MIN_SAMPLE_RATE_HZ,
        le=MAX_SAMPLE_RATE_HZ,
        description="Sample rate in Hz, when the file does not carry one",
    )
    channel: Text | None = Field(default=None, min_length=1, max_length=100, description="Channel name or index")
    scale_v: float | None = Field(
        default=None,
        gt=0.0,
        le=1e6,
        description="Volts at full scale, for files of integer samples (ADC counts, PCM WAV), as "
        "`iasmon diagnose --scale-v`",
    )
    format: TraceFormat | None = None
    recorded_at: UtcDatetime | None = Field(
        default=None,
        description="With time zone; no later than the server's clock plus IASMON_RECORDED_AT_SKEW_S (default 300 s)",
    )
    note: Text = Field(default="", max_length=2000)
    cycle_reference_s: float | None = Field(
        default=None,
        ge=0.0,
        le=1e6,
        description="Time of a TDC of cylinder 1 from the record's start, s (firing or gas-exchange: "
        "either works); with it the diagnosis names a misfiring cylinder",
    )

    @field_validator("sample_rate_hz", "cycle_reference_s", "scale_v")
    @classmethod
    def _finite(cls, v: float | None) -> float | None:
        if v is not None and not math.isfinite(v):
            raise ValueError("must be finite")
        return v


class DiagnosisSummary(_Public):
    """One diagnosis in a history listing."""

    id: int
    recording_id: int
    asset: str
    sensor: str
    baseline_id: int | None = Field(description="Baseline it was judged against (null: none)")
    verdict: Verdict
    crank_hz: float | None
    recorded_at: dt.datetime
    created_at: dt.datetime
    origin: DiagnosisOrigin = Field(
        default="upload",
        description="upload: judged when the recording was uploaded, against the active baseline; "
        "reanalysis: judged later by a re-analysis job (POST /recordings/reanalyse)",
    )
    job_id: int | None = Field(default=None, description="The re-analysis job that made it (null: upload)")


class DiagnosisPublic(DiagnosisSummary):
    """A diagnosis with every finding and its evidence."""

    findings: list[Any]
    detail: dict[str, Any]
    caveats: list[str] = Field(
        default_factory=list,
        description="What limits the verdict itself, as plain sentences (a run-up, run-down or unsteady record "
        "gets an order-domain verdict, not a steady-state one; such a verdict opens no alarm unless "
        "IASMON_ALARM_ON_CAVEATED); empty when none. Also in detail.caveats",
    )
    explanation: list[str] = Field(
        default_factory=list,
        description="The verdict and how every finding entered it, one plain sentence each (the verdict's, then "
        "one per finding in the order of findings). Also in detail.explanation",
    )


class DiagnosisList(BaseModel):
    """A page of diagnoses, newest first; pass ``next_cursor`` back for the next page."""

    data: list[DiagnosisSummary]
    count: int = Field(
        description="Diagnoses matching the filters over all pages, as counted for the first page "
        "(this page: len(data))"
    )
    next_cursor: str | None


class _RecordingFields(_Public):
    """What every view of a recording shows: its file, how it was read, when it was recorded."""

    id: int
    asset: str
    sensor: str
    sha256: str
    size_bytes: int
    filename: str
    format: str
    sample_rate_hz: float
    channel: str | None
    recorded_at: dt.datetime
    uploaded_at: dt.datetime
    note: str


class RecordingPublic(_RecordingFields):
    """An uploaded trace, its extraction and its latest diagnosis."""

    extraction: dict[str, Any]
    diagnosis: DiagnosisPublic | None
    notice: str | None = Field(
        default=None,
        description="Set when the upload was answered with an existing recording and "
        "something it carried was not kept (e.g. another recorded_at)",
    )


class RecordingSummary(_RecordingFields):
    """One recording in a listing: its file, when it was recorded, its latest verdict."""

    crank_hz: float | None = Field(description="Crankshaft speed of the extraction, Hz")
    verdict: Verdict | None = Field(description="Verdict of the latest diagnosis (null: none)")
    diagnosis_id: int | None = Field(description="Latest diagnosis (null: none)")


class RecordingList(BaseModel):
    """A page of recordings, newest first; pass ``next_cursor`` back for the next page."""

    data: list[RecordingSummary]
    count: int = Field(
        description="Recordings matching the filters over all pages, as counted for the first page "
        "(this page: len(data))"
    )
    next_cursor: str | None


class RecordingDeleted(BaseModel):
    """What deleting a recording removed."""

    id: int
    sha256: str
    diagnoses_deleted: int = Field(description="Its diagnoses deleted with it: the upload's and every re-analysis's")
    alarms_deleted: int = Field(0, description="Cleared alarms it was the evidence of, deleted with it")
    trace_deleted: bool = Field(
        description="The trace file was removed (false: another sensor's recording still uses these bytes)"
    )
    audit_id: int = Field(description="Entry of the audit log recording the deletion")


class AssetDeleted(BaseModel):
    """What deleting an asset removed: all of its data."""

    name: str
    recordings_deleted: int
    diagnoses_deleted: int
    alarms_deleted: int
    baselines_deleted: int
    traces_deleted: int = Field(description="Trace files removed (those no other asset's recording uses)")
    audit_id: int = Field(description="Entry of the audit log recording the deletion")


class BaselineDeleted(BaseModel):
    """What deleting a baseline removed."""

    id: int
    reanalysis_diagnoses_deleted: int = Field(description="Re-analysis judgements made against it, deleted with it")
    audit_id: int = Field(description="Entry of the audit log recording the deletion")


class IasSeries(BaseModel):
    """Uniformly resampled IAS of a recording, decimated (min/max per block)."""

    recording_id: int
    ias_sample_rate_hz: float
    points: int = Field(description="Points before decimation")
    time_s: list[float | None]
    ias_deg_s: list[float | None]


class Spectrum(BaseModel):
    """Single-sided amplitude spectrum of a recording's IAS (°/s)."""

    recording_id: int
    crank_hz: float | None
    resolution_hz: float | None
    freqs_hz: list[float | None]
    amps_deg_s: list[float | None]


# -- baselines and jobs ---------------------------------------------------------------


class _Activation(_Request):
    activate: bool = Field(
        default=False,
        description="Make the new baseline active when the job succeeds (otherwise it is a "
        "candidate until POST /baselines/{id}/activate)",
    )
    force: bool = Field(
        default=False,
        description="With activate: even if it covers less of the speed range than the active one",
    )


#: The operating point of a simulated baseline unless a request names another (the paper's machine).
_OPERATING_POINT = OperatingPoint()


class BaselineSimulate(_Activation):
    """Build a baseline of an asset's sensor from simulated normal variants."""

    asset: Name
    sensor: Name
    speeds_hz: list[Annotated[float, Field(ge=MIN_GRID_HZ, le=MAX_GRID_HZ)]] = Field(
        default_factory=lambda: list(DEFAULT_GRID_HZ),
        min_length=1,
        max_length=50,
        description=f"Crank speeds of the grid, Hz ({MIN_GRID_HZ:g}-{MAX_GRID_HZ:g})",
    )
    variants: int = Field(default=20, ge=MIN_VARIANTS, le=500, description="Variants per speed")
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    mean_load: MeanLoad = Field(
        default=_OPERATING_POINT.mean_load,
        description="Mean load of every run: none (the paper's model) or the propeller law balancing the engine",
    )
    backlash_um: float = Field(
        default=_OPERATING_POINT.backlash_um, ge=0.0, le=1000.0,
        description="Gear backlash of every run, µm (0: the paper's linear mesh; ISO/TR 10064-2 minimum 103)",
    )

    @property
    def operating_point(self) -> OperatingPoint:
        """The simulator's operating point of every run of the baseline."""
        return OperatingPoint(mean_load=self.mean_load, backlash_um=self.backlash_um)


class ToleranceBandRequest(_Activation):
    """How a baseline of a machine's own recordings is banded: tolerance intervals at grid speeds,
    each with enough records (shared by ``POST /baselines/from-recordings`` and ``POST
    /assets/{asset}/commission``: one band builder, :func:`diagnostics.commission_baseline`)."""

    grid_hz: list[Annotated[float, Field(ge=MIN_GRID_HZ, le=MAX_GRID_HZ)]] | None = Field(
        default=None, min_length=1, max_length=50,
        description="Grid crank speeds, Hz (default: from the recordings' speeds); each must have "
                    "min_per_speed recordings",
    )
    tolerance_hz: float = Field(default=1.0, gt=0.0, le=10.0, description="Largest distance to a grid speed, Hz")
    min_per_speed: int = Field(default=3, ge=2, le=100, description="Fewest recordings per grid speed")
    coverage: float = Field(default=0.99, gt=0.0, lt=1.0,
                            description="Proportion p of healthy records each tolerance band covers")
    confidence: float = Field(default=0.95, gt=0.0, lt=1.0, description="Confidence γ that it does")
    self_calibration: bool = Field(default=True, description="Estimate the encoder's hole spacing from the recordings")


class BaselineFromRecordings(ToleranceBandRequest):
    """Build a baseline from uploaded normal recordings of one sensor: tolerance-interval bands at
    the grid speeds, as commissioning builds them (speeds with fewer than ``min_per_speed``
    recordings are refused)."""

    recording_ids: list[Annotated[int, Field(ge=1, le=2**31 - 1)]] = Field(
        min_length=MIN_RECORDINGS, max_length=1000, json_schema_extra={"uniqueItems": True},
        description=f"At least {MIN_RECORDINGS} distinct recordings of one sensor",
    )

    @field_validator("recording_ids")
    @classmethod
    def _distinct(cls, v: list[int]) -> list[int]:
        if len(set(v)) != len(v):
            raise ValueError("each recording may be named once")
        return v


class AssetCommission(ToleranceBandRequest):
    """Commission a baseline of one sensor of an asset from its stored healthy recordings.

    The recordings are chosen by ``recording_ids`` or by a window on ``recorded_at``
    (``recorded_from`` inclusive, ``recorded_until`` exclusive), not both. The baseline is
    stored as a candidate unless ``activate`` is true.
    """

    # the choice the validator makes, said in the schema too: recording_ids, or a window, not both
    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"oneOf": [
        {"required": ["recording_ids"], "properties": {"recording_ids": {"type": "array"}}},
        {"anyOf": [{"required": ["recorded_from"], "properties": {"recorded_from": {"type": "string"}}},
                   {"required": ["recorded_until"], "properties": {"recorded_until": {"type": "string"}}}]},
    ]})

    sensor: Name
    recording_ids: list[Annotated[int, Field(ge=1, le=2**31 - 1)]] | None = Field(
        default=None, min_length=2, max_length=1000, description="Healthy recordings of the sensor"
    )
    recorded_from: UtcDatetime | None = Field(default=None, description="Recorded at or after (with zone)")
    recorded_until: UtcDatetime | None = Field(default=None, description="Recorded before (with zone)")
    crack_gate: Literal["none", "reference"] = Field(
        default="none",
        description="Crack signatures gating the crack rule: none (ungated), or the shipped reference "
                    "baseline's re-based on this machine (the reference model's crack; see docs/diagnosis.md)",
    )
    signatures: Literal["calibrated", "none"] = Field(
        default="calibrated",
        description="calibrated: when the asset has a calibrated model (POST .../calibrate), its misfire and "
                    "crack signatures are simulated at the grid speeds and laid onto the bands, so diagnoses "
                    "state the machine's minimum detectable faults (this replaces crack_gate); none: never",
    )

    @model_validator(mode="after")
    def _one_selection(self) -> AssetCommission:
        window = self.recorded_from is not None or self.recorded_until is not None
        if self.recording_ids is not None and window:
            raise ValueError("choose the recordings by recording_ids or by recorded_from/recorded_until, not both")
        if self.recording_ids is None and not window:
            raise ValueError("choose the recordings: recording_ids, or recorded_from and/or recorded_until")
        return self  # an empty window (recorded_until not after recorded_from) selects nothing: 404


class AssetCalibrate(_Request):
    """Calibrate an asset's drivetrain model to its stored healthy recordings."""

    model_config = ConfigDict(extra="forbid", strict=True)

    recording_ids: list[Annotated[int, Field(ge=1, le=2**31 - 1)]] = Field(
        min_length=1, max_length=200,
        description="Healthy recordings of the asset (any of its sensors; both sensors at the same speeds fit best)",
    )
    parameters: Literal["paper", "physical", "identified"] | None = Field(
        default=None,
        description="Starting parameter set and centre of the priors (default: the asset's own parameters, "
        "else paper)",
    )
    rounds: int = Field(default=DEFAULT_CALIBRATION_ROUNDS, ge=1, le=MAX_CALIBRATION_ROUNDS,
                        description="Rounds of the sensor-chain correction")


class ReanalyseRequest(_Request):
    """Re-diagnose stored recordings against a baseline: which baseline, which recordings.

    The recordings are those of the baseline's sensor, narrowed by the optional
    filters (``since`` inclusive, ``until`` exclusive, on ``recorded_at``).
    """

    model_config = ConfigDict(extra="forbid", strict=True)

    baseline_id: int = Field(ge=1, le=2**31 - 1, description="Baseline to judge the recordings against")
    asset: Name | None = Field(default=None, description="Only this asset's recordings (must own the baseline)")
    sensor: Name | None = Field(default=None, description="Only this sensor's recordings (the baseline's)")
    since: UtcDatetime | None = Field(default=None, description="Recorded at or after (with zone)")
    until: UtcDatetime | None = Field(default=None, description="Recorded before (with zone)")


class BaselineSummary(_Public):
    """A baseline without its bands."""

    id: int
    asset: str
    sensor: str
    source: Literal["simulation", "recordings"]
    active: bool
    job_id: int | None
    provenance: dict[str, Any]
    created_at: dt.datetime


class BaselinePublic(BaselineSummary):
    """A baseline with its bands (``Baseline.to_dict()``)."""

    data: dict[str, Any]


class BaselineList(BaseModel):
    """Baselines, newest first."""

    data: list[BaselineSummary]
    count: int


class JobPublic(_Public):
    """A long-running job: status, progress 0–1, and what it produced."""

    id: int
    kind: str
    status: JobStatus
    progress: float = Field(ge=0, le=1)
    params: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    baseline_id: int | None = Field(
        default=None, description="Baseline produced (baseline jobs) or judged against (re-analysis), if any"
    )
    lease_owner: str | None = Field(
        default=None, description="Process holding the job while it runs (host:pid:nonce)"
    )
    lease_expires_at: dt.datetime | None = Field(
        default=None, description="When the running job's lease ends unless its worker renews it"
    )


class JobList(BaseModel):
    """Recent jobs, newest first."""

    data: list[JobPublic]
    count: int


# -- keys and health ------------------------------------------------------------------


class ApiKeyCreate(_Request):
    """A new API key."""

    role: RoleName
    name: Text = Field(default="", max_length=100)


class ApiKeyPublic(_Public):
    """An API key as listed (never the secret)."""

    id: int
    name: str
    role: RoleName
    prefix: str
    created_at: dt.datetime
    revoked_at: dt.datetime | None


class ApiKeyCreated(ApiKeyPublic):
    """A key just created: ``key`` is shown this once and never again."""

    key: str


class ApiKeyList(BaseModel):
    """All API keys."""

    data: list[ApiKeyPublic]
    count: int


class Health(BaseModel):
    """Liveness, database and trace-store check."""

    status: Literal["ok", "degraded"]
    database: Literal["ok", "full", "unavailable"] = Field(
        description="The database: answering, full (its disk, or a SQLite file's page limit), or not answering"
    )
    store: Literal["ok", "full", "unavailable"] = Field(
        default="ok", description="The trace store: writable with free space, full, or unusable"
    )
    version: str


class TrendBand(BaseModel):
    """The normal band of a feature at the recording's speed (feature units)."""

    min: float
    max: float


class TrendPoint(BaseModel):
    """One diagnosis's value of a feature with the band and threshold it was judged against."""

    recorded_at: dt.datetime
    uploaded_at: dt.datetime | None = Field(default=None, description="When the diagnosis was made (the upload)")
    crank_hz: float | None = Field(default=None, description="Crankshaft speed of the recording, Hz")
    value: float | None = Field(description="Feature value (°/s for components; null if not measured)")
    band: TrendBand | None = Field(description="Normal band at the recording's speed (null: not judged)")
    threshold: float | None = Field(description="Alarm threshold (null: the feature is not a rule's)")
    to_threshold: float | None = Field(
        default=None, description="value ÷ threshold (1: at the threshold; null: not judged)"
    )
    verdict: Verdict
    recording_id: int


class TrendList(BaseModel):
    """A page of trend points, oldest first; pass ``next_cursor`` back for the next page."""

    asset: str
    sensor: str
    feature: str
    unit: str
    points: list[TrendPoint]
    count: int = Field(description="Points in this page")
    next_cursor: str | None


class AlarmPublic(_Public):
    """An alarm: one per asset, sensor and fault while the fault persists."""

    id: int
    asset: str
    sensor: str
    fault: Literal["misfire", "crack"]
    state: Literal["active", "acknowledged", "cleared"]
    opened_at: dt.datetime = Field(description="When the alarm was opened (the upload of its first fault)")
    opened_recorded_at: dt.datetime | None = Field(
        default=None, description="When the recording that opened it was recorded"
    )
    opened_recording_id: int
    last_fault_recording_id: int
    fault_count: int = Field(description="Fault verdicts while the alarm was open")
    normal_streak: int = Field(description="Consecutive normal verdicts since the last fault")
    acknowledged_at: dt.datetime | None
    acknowledged_by: str | None = Field(default=None, description="Name of the API key that acknowledged it")
    note: str
    cleared_at: dt.datetime | None
    cleared_recorded_at: dt.datetime | None = Field(
        default=None, description="When the recording that cleared it was recorded"
    )
    cleared_recording_id: int | None


class AlarmList(BaseModel):
    """Alarms, newest first."""

    data: list[AlarmPublic]
    count: int


class AlarmAcknowledge(_Request):
    """Body of an acknowledgement."""

    model_config = ConfigDict(extra="forbid", strict=True)

    note: Annotated[str, Field(max_length=2000), AfterValidator(_no_nul)] = ""


# -- job parameters: what a job row stores, validated by the job that reads it ----------


class _JobParams(BaseModel):
    """A job's stored parameters: keys a later version dropped are ignored, those it added default."""

    model_config = ConfigDict(extra="ignore")


class JobActivation(_Activation):
    """What every baseline job stores about its baseline's activation (``activate``, ``force``)."""

    model_config = ConfigDict(extra="ignore")


class CommissionJobParams(AssetCommission):
    """A commissioning job's parameters: the request with its recordings resolved to ids.

    ``recorded_from`` / ``recorded_until`` are kept as the window that chose them (for the
    provenance), beside the ids they resolved to.
    """

    model_config = ConfigDict(extra="ignore")

    asset: Name
    recording_ids: list[Annotated[int, Field(ge=1, le=2**31 - 1)]] = Field(min_length=1)

    @model_validator(mode="after")
    def _one_selection(self) -> CommissionJobParams:
        return self  # the ids were resolved from the window: both are stored


class CalibrationJobParams(AssetCalibrate):
    """A calibration job's parameters: the request and its asset."""

    model_config = ConfigDict(extra="ignore")

    asset: Name


class ReanalysisParams(_JobParams):
    """The parent row of a re-analysis: what it judges and the chunk jobs that do it."""

    baseline_id: int = Field(ge=1)
    asset: str
    sensor: str
    since: str | None = None
    until: str | None = None
    recordings: int = Field(ge=0, description="Recordings to judge, all chunks together")
    chunk_size: int = Field(ge=1)
    children: list[int] = Field(default_factory=list, description="The chunk jobs' ids")


class ReanalysisChunkParams(_JobParams):
    """One chunk job of a re-analysis: its parent row, the baseline and its recordings."""

    parent_id: int = Field(ge=1)
    baseline_id: int = Field(ge=1)
    recording_ids: list[int]


class WebhookDeliveryPublic(BaseModel):
    """One webhook notification to one URL as the delivery log shows it."""

    id: int
    alarm_id: int
    event: Literal["opened", "acknowledged", "cleared"]
    url: str
    status: Literal["pending", "delivered", "failed"] = Field(
        description="pending (being sent), delivered (a 2xx answer) or failed (a 3xx, or no 2xx after every attempt)"
    )
    attempts: int
    last_status_code: int | None = Field(description="HTTP status of the last attempt; null when none came back")
    last_error: str | None = Field(description="Why the last attempt failed (a redirect not followed, a time-out…)")
    created_at: dt.datetime
    delivered_at: dt.datetime | None


class WebhookDeliveryList(BaseModel):
    """A page of the webhook delivery log, newest first."""

    data: list[WebhookDeliveryPublic]
    count: int = Field(description="Deliveries matching the filters over all pages")
    next_before_id: int | None = Field(description="Pass as before_id for the next page; null on the last")
