"""The typed result of a run, as ``summary.json`` holds it.

Every figure the harness reports about a run lives in one of these frozen
records; the console table, sweeps, baselines and recordings read their
attributes, and :meth:`Summary.to_json` / :meth:`Summary.from_json` are the
one way in and out of JSON (:mod:`harness.results.records`). SI units, times
in seconds from the start of the run (``tick / tick_rate_hz``).
"""

from dataclasses import dataclass, fields

from harness.config.profiles import ProfileRecord
from harness.config.scaling import Scaling
from harness.results.records import flattened, from_json, optional, to_json

SCHEMA = "deconfliction-harness/summary/3"  # 3: `aircraft`, the profiles flown (and `profiles`/`profile` overrides in `scenario`)


@dataclass(frozen=True)
class Failure:
    """Why a run ended early: which aircraft, when, and the cause."""

    agent: str
    time_s: float
    cause: str


@dataclass(frozen=True)
class Time:
    duration_s: float
    tick_rate_hz: int
    law_rate_hz: int
    ticks: int  # of the duration
    ended_s: float  # when the run stopped: the duration, the last arrival, or the failure
    ended_by: str  # "duration", "all arrived" or "failure"
    integrator: str
    autopilot_rate_hz: int | None = optional()


@dataclass(frozen=True)
class AgentDiagnosis:
    limited_fraction: float  # of the approach, the turn-rate or bank limit cut the command
    lag_ratio: float  # mean achieved-minus-realisable turn rate over the mean realisable command
    at_vmin_fraction: float  # of the approach, the law held minimum speed


@dataclass(frozen=True)
class Diagnosis:
    approach_start_s: float | None  # when the pair came within Ra (None: it started within)
    agents: tuple[AgentDiagnosis, ...]
    cause: str


@dataclass(frozen=True)
class Intrusion:
    start_s: float
    end_s: float
    open_at_end: bool
    min_distance_m: float  # horizontal
    max_depth_m: float  # r_i + r_j - min distance: the depth inside the protected volume, horizontally
    diagnosis: Diagnosis | None = optional()


@dataclass(frozen=True)
class PairRecord:
    pair: tuple[str, str]
    min_distance_m: float  # horizontal
    time_of_closest_approach_s: float  # of the horizontal closest approach
    min_margin_m: float  # distance - (r_i + r_j) while |dz| < h_i + h_j, else max(that, |dz| - (h_i + h_j)): negative inside the volume
    intrusions: tuple[Intrusion, ...]
    min_distance_3d_m: float | None = optional()
    vertical_separation_m: float | None = optional()  # |dz| at the horizontal closest approach
    half_heights_m: tuple[float, float] | None = optional()  # the protected cylinders' h_i, h_j


@dataclass(frozen=True)
class VolumeScale:
    """How a volume in metres became the run's length unit (a unicycle run in paper units)."""

    length_scale_m: float  # metres per run length unit: the volume's sizes were divided by it
    source: str  # where the scale came from


@dataclass(frozen=True)
class VolumeEntry:
    """One pair that entered a named volume: when, for how long, how deep."""

    pair: tuple[str, str]
    first_entry_s: float  # the law step that ended the first interval in which the pair came inside
    duration_s: float  # time inside, all episodes (each from the step it came inside to the step it was out again)
    episodes: int
    worst_horizontal_penetration_m: float  # H minus the smallest horizontal distance while inside
    worst_vertical_penetration_m: float  # V minus the smallest |dz| while inside
    min_margin_m: float  # the pair's margin to the volume (negative: it was inside)
    inside_at_end: bool  # still inside when the run ended (its last episode ends there)


@dataclass(frozen=True)
class VolumeRecord:
    """A named separation volume (H horizontally, V vertically, centre to centre) as the run checked it."""

    name: str
    horizontal_m: float  # H, as checked, in the run's length unit
    vertical_m: float  # V, likewise
    scale: VolumeScale | None  # None: checked in metres as defined
    min_margin_m: float | None  # the smallest over the pairs observed (None: no pair observed)
    pairs_entered: int
    pairs: tuple[VolumeEntry, ...]  # the pairs that entered, smallest margin first


@dataclass(frozen=True)
class BankExceedance:
    """A stretch during which the achieved bank stayed above the autopilot's bank limit."""

    start_s: float  # the law step before the first frame above the limit
    end_s: float  # the law step after the last
    above_limit_s: float  # time above the limit, counted frame by frame
    peak_bank_rad: float  # largest |bank|, frame by frame


@dataclass(frozen=True)
class InnerLoopRecord:
    """How well a 6-DOF aircraft realised the law's commands (at law steps, before arrival)."""

    turn_rate_error_rms_rad_s: float  # achieved turn rate against the law's command
    turn_rate_error_max_rad_s: float
    realisable_turn_rate_error_rms_rad_s: float  # against the command within the turn-rate envelope
    realisable_turn_rate_error_max_rad_s: float
    speed_error_rms_mps: float
    speed_error_max_mps: float
    bank_limited_fraction: float  # time the bank or bank-rate limit cut the demanded bank
    max_bank_rad: float  # largest |bank|, frame by frame
    bank_limit_rad: float  # the autopilot's bank limit (the profile's envelope.bank_max_deg)
    bank_limit_exceedances: tuple[BankExceedance, ...]
    altitude_deviation_rms_m: float
    altitude_deviation_max_m: float
    max_load_factor: float | None


@dataclass(frozen=True)
class AgentRecord:
    id: str
    aircraft: str | None  # the profile flown (6-DOF)
    arrived: bool
    arrival_time_s: float | None
    path_length_m: float  # flown before arrival
    route_length_m: float  # straight start-waypoints-destination
    path_ratio: float | None  # path over route, arrived agents only
    max_turn_rate_rad_s: float  # largest achieved |u|
    turn_rate_limited_s: float  # time the turn-rate (or bank) limit cut the command
    turn_rate_limit_range_rad_s: tuple[float, float] | None  # lowest and highest limit applied (None: unlimited)
    turn_command_reversals: int  # turning points of the law's turn-rate command (see README, *Command reversals*)
    turn_command_reversals_at_fov_edge: int  # of those, with a target in the field of view's tapered rim
    blocked_s: float
    max_avoidance_weight: float
    inner: InnerLoopRecord | None = flattened()


@dataclass(frozen=True)
class Check:
    name: str
    required: str
    actual: float | int | str | None
    passed: bool


@dataclass(frozen=True)
class ExpectResult:
    passed: bool
    checks: tuple[Check, ...]


@dataclass(frozen=True)
class WorldResult:
    """The headline, pairs and agents of one world's flight."""

    status: str  # "completed" or "failed"
    failure: Failure | None
    min_separation_m: float | None
    min_margin_m: float | None
    closest_pair: tuple[str, str] | None
    intrusions: int  # episodes
    all_arrived: bool
    pairs: tuple[PairRecord, ...]
    agents: tuple[AgentRecord, ...]
    volumes: tuple[VolumeRecord, ...] | None = optional()  # the named volumes checked (None: none)

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def agent(self, agent_id: str) -> AgentRecord:
        return next(a for a in self.agents if a.id == agent_id)

    def volume(self, name: str) -> VolumeRecord:
        return next(v for v in self.volumes or () if v.name == name)


@dataclass(frozen=True)
class SeparationDifference:
    pair: tuple[str, str]
    sixdof_m: float
    unicycle_m: float
    difference_m: float


@dataclass(frozen=True)
class Divergence:
    max_position_difference_m: dict[str, float]  # per agent, horizontal, at law steps while both fly
    min_separation_difference_m: tuple[SeparationDifference, ...]

    @property
    def max_gap_m(self) -> float:
        return max(self.max_position_difference_m.values(), default=0.0)


@dataclass(frozen=True)
class Twin:
    unicycle: WorldResult
    divergence: Divergence


@dataclass(frozen=True)
class Summary:
    schema: str
    name: str
    description: str
    source: str
    mode: str
    status: str
    failure: Failure | None
    seed: int
    law: str
    overrides: tuple[str, ...]
    time: Time
    min_separation_m: float | None
    min_margin_m: float | None
    closest_pair: tuple[str, str] | None
    intrusions: int
    all_arrived: bool
    pairs: tuple[PairRecord, ...]
    agents: tuple[AgentRecord, ...]
    expect: ExpectResult
    scenario: dict  # the fully resolved scenario, as written (rerun it: harness run summary.json)
    flown_scenario: dict | None = optional()  # 6-DOF: in SI units, as the aircraft flew it
    # per aircraft type (every mode: loading resolves them all), its profile file and model and the
    # full profile (with the scenario's [profiles.TYPE] overrides; an agent's own are in `scenario`):
    # a rerun flies these
    aircraft: dict[str, ProfileRecord] | None = optional()
    scaling: Scaling | None = optional()
    twin: Twin | None = optional()
    volumes: tuple[VolumeRecord, ...] | None = optional()  # the named volumes the headed world checked (None: none)

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def volume(self, name: str) -> VolumeRecord:
        return next(v for v in self.volumes or () if v.name == name)

    @property
    def world(self) -> WorldResult:
        """The top-level world's result (the aircraft's in 6-DOF and twin runs)."""
        return WorldResult(**{f.name: getattr(self, f.name) for f in fields(WorldResult)})

    def agent(self, agent_id: str) -> AgentRecord:
        return next(a for a in self.agents if a.id == agent_id)

    def to_json(self) -> dict:
        return to_json(self)

    @classmethod
    def from_json(cls, document: dict) -> "Summary":
        return from_json(cls, document)
