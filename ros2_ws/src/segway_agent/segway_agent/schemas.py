"""The schemas of the project's file formats, one per format (see :mod:`hazard_sim.schemas`).

==========================  ===========================================  =========================
format                      where                                        model
==========================  ===========================================  =========================
settings (``--settings``)   ``tune``'s ``best.json``, data/tuned-...json  :class:`SettingsFile`
Q-table metadata            ``meta`` member of ``qtable.npz`` files       :class:`QTableMeta`
checkpoint training record  ``meta["training"]`` of ``checkpoint.npz``    :class:`CheckpointRecord`
benchmark cell cache        ``<out>/cells/<task>.json``                   :class:`CellCache`
run config                  ``train``'s ``config.json``, benchmark tasks  :func:`run_config_model`
==========================  ===========================================  =========================

The learner fields come from :class:`~segway_agent.learners.LearnerConfig`, the scenario fields
(sizes, sensors, rewards) from :mod:`hazard_sim.scenario`, the run config from
:class:`~segway_agent.training.TrainConfig`: their declarations are the only copy of the
types and ranges. Every model is strict (no bool as a number, no ``32.7`` as an int, no NaN,
unknown fields refused); what each format needs beyond types is a validator here: versions,
cross-field consistency (``n_actions``, the observation, a cache's rows against its task), and
what must be present (the tools write every field, so a reader takes no silent default).
"""

from __future__ import annotations

import functools
import random
from typing import Annotated, Any, Literal, Optional

import numpy as np
from pydantic import (BaseModel, Field, StrictBool, StrictInt, StrictStr,
                      create_model, field_validator, model_validator)

from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.scenario import DENSITY_NAMES, SETTINGS, Scenario, names
from hazard_sim.schemas import (OPEN, STRICT, FiniteFloat, NonNegInt, SchemaError,
                                dataclass_model, setting_type, validate)

from .learners import LEARNERS, LearnerConfig

Unit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1.0)]
MaybeNaN = Annotated[float, Field(strict=True, allow_inf_nan=True)]  # NaN: an undefined mean
COUNT_MAX = 2 ** 63 - 1  # counters the tools keep (episodes, updates, ...)
Count = Annotated[StrictInt, Field(ge=0, le=COUNT_MAX)]

# a learner configuration in a file is complete: every field, nested ones too
LearnerDoc: Any = dataclass_model(LearnerConfig, required=True, name="LearnerConfig")


def _setting(name: str):
    return setting_type(SETTINGS[name])


MAP_SET = "maps"  # the density column of a map-set cell (cli.benchmark.FILES)


# --- settings ------------------------------------------------------------------------------------
SETTINGS_FORMAT = "hazard-relocation-settings"
SETTINGS_VERSION = 1

# the reward settings a group may set: each may be left out (then it is not applied), but
# one that is given is a number in its range (null is not "leave it out")
_rewards: dict[str, Any] = {n: (_setting(n), None) for n in names("rewards")}
RewardsDoc: Any = create_model("Rewards", __config__=STRICT, **_rewards)


class SettingsGroup(BaseModel):
    """One cell group: ``size``, ``density``, the complete ``learner_config`` and ``rewards``;
    ``validation_score``, ``trial`` and ``search`` are the search's records (not applied)."""

    model_config = STRICT
    size: _setting("size")  # type: ignore[valid-type]
    density: _setting("density")  # type: ignore[valid-type]
    learner_config: LearnerDoc  # type: ignore[valid-type]
    rewards: RewardsDoc = Field(default_factory=RewardsDoc)  # type: ignore[valid-type]
    validation_score: Optional[Unit] = None
    trial: Optional[NonNegInt] = None
    search: Optional[dict[str, Any]] = None


class SettingsFile(BaseModel):
    model_config = STRICT
    format: Literal["hazard-relocation-settings"]
    version: Literal[1]
    groups: list[SettingsGroup]

    @model_validator(mode="after")
    def _distinct(self):
        seen = set()
        for i, g in enumerate(self.groups):
            if (g.size, g.density) in seen:
                raise ValueError(f"groups.{i}: a second group for {g.size} {g.density}")
            seen.add((g.size, g.density))
        return self

    def cells(self) -> dict[tuple[int, str], dict]:
        """``{(size, density): {"learner_config": LearnerConfig, "rewards": {reward_*: v}}}``."""
        return {(g.size, g.density): {"learner_config": g.learner_config.value(),
                                      "rewards": g.rewards.model_dump(exclude_unset=True)}
                for g in self.groups}


def _check_format(data: Any, fmt: str, source: str, what: str) -> None:
    if not isinstance(data, dict) or data.get("format") != fmt:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise SchemaError(f"{source}: not a {what} (format {got!r}, expected {fmt!r})")


def load_settings_doc(data: Any, source: str) -> SettingsFile:
    _check_format(data, SETTINGS_FORMAT, source, "settings file")
    return validate(SettingsFile, data, source)


# --- Q-table metadata ----------------------------------------------------------------------------
QTABLE_FORMAT = "hazard-relocation-qtable"
OBSERVATION_ENCODING = "hazard_sim.key/v1"
MAX_ACTIONS = 1024
MAX_STATES = 50_000_000


class LearnerState(BaseModel):
    """Epsilon, the counters and the ``random.Random`` state (``[version, [ints], gauss]``)."""

    model_config = STRICT
    epsilon: Unit
    decays: Count
    episodes: Count
    updates: Count
    next_table: Literal[0, 1] = 0
    rng: Annotated[list[Any], Field(min_length=3, max_length=3)]  # [int, [ints], float|None]

    @field_validator("next_table", mode="before")
    @classmethod
    def _not_bool(cls, v):
        if isinstance(v, bool):
            raise ValueError("must be 0 or 1, not a boolean")
        return v

    @field_validator("rng")
    @classmethod
    def _rng(cls, v):
        version, internal, gauss = v
        if isinstance(version, bool) or not isinstance(version, int) or \
                not isinstance(internal, list) or \
                any(isinstance(x, bool) or not isinstance(x, int) for x in internal) or \
                not (gauss is None or isinstance(gauss, float)):
            raise ValueError("must be [version, [ints], gauss or null]")
        try:
            random.Random().setstate((version, tuple(internal), gauss))
        except (ValueError, TypeError, OverflowError) as exc:
            raise ValueError(f"not a Python random state ({exc})") from None
        return v


class Observation(BaseModel):
    """How the states were made (the sensor configuration); hazard keys (``encoding``) need
    every sensor field. ``station`` missing: a file written before the option, whose keys hold
    the station vector, so it reads as true, here and nowhere else."""

    model_config = STRICT
    encoding: Literal["hazard_sim.key/v1"] = None  # type: ignore[assignment]
    # each may be missing (older files; toy tables), none may be null
    n_actions: Annotated[StrictInt, Field(ge=1, le=MAX_ACTIONS)] = None  # type: ignore[assignment]
    window: _setting("window") = None  # type: ignore[valid-type]
    sonar_range: _setting("sonar_range") = None  # type: ignore[valid-type]
    regions: _setting("regions") = None  # type: ignore[valid-type]
    forecast: _setting("forecast") = None  # type: ignore[valid-type]
    station: StrictBool = None  # type: ignore[assignment]
    home: StrictBool = None  # type: ignore[assignment]  # missing: no map prior (false)
    recall: StrictBool = None  # type: ignore[assignment]  # missing: no memory of water (false)
    recall_margin: _setting("recall_margin") = None  # type: ignore[valid-type]  # missing: 0
    recall_margin_cost: _setting("recall_margin_cost") = None  # type: ignore[valid-type]
    home_straight: StrictBool = None  # type: ignore[assignment]  # missing: false

    @model_validator(mode="after")
    def _complete(self):
        if self.encoding is not None:
            missing = [k for k in ("window", "regions") if getattr(self, k) is None]
            if missing:
                raise ValueError(f"hazard keys ({self.encoding}) need {', '.join(missing)} (the key's size)")
            if self.station is None:
                self.station = True  # files written before the station option
        return self


class ScenarioInfo(BaseModel):
    """The training config a Q-table file records (free-form but for its scenario)."""

    model_config = OPEN
    scenario: Optional[dataclass_model(Scenario, name="Scenario")] = None  # type: ignore[valid-type]


class DeployInfo(BaseModel):
    """How a table is deployed (``transfer train`` writes it): ``shield``, the safety shield
    of :class:`~segway_agent.policies.LearnedPolicy`."""

    model_config = STRICT
    shield: StrictBool = False


class TrainingInfo(BaseModel):
    model_config = OPEN
    config: Optional[ScenarioInfo] = None
    deploy: DeployInfo = Field(default_factory=DeployInfo)  # not null: missing = no shield


class QTableMeta(BaseModel):
    model_config = STRICT
    format: Literal["hazard-relocation-qtable"]
    version: Literal[1]
    learner: Literal[tuple(LEARNERS)]  # type: ignore[valid-type]
    n_actions: Annotated[StrictInt, Field(ge=1, le=MAX_ACTIONS)]
    key_kind: Literal["bytes", "int"]
    n_states: Annotated[StrictInt, Field(ge=0, le=MAX_STATES)] = None  # type: ignore[assignment]
    config: LearnerDoc  # type: ignore[valid-type]
    state: LearnerState
    observation: Observation
    training: TrainingInfo = Field(default_factory=TrainingInfo)

    @model_validator(mode="after")
    def _consistent(self):
        obs = self.observation
        if obs.n_actions is not None and obs.n_actions != self.n_actions:
            raise ValueError(f"observation.n_actions {obs.n_actions} differs from the tables' "
                             f"n_actions {self.n_actions}")
        if obs.encoding is not None and self.key_kind != "bytes":
            raise ValueError(f"observation keys ({obs.encoding}) must be bytes, key_kind is "
                             f"{self.key_kind!r}")
        if self.config.value().backoff != "none" and obs.encoding is None:
            raise ValueError("back-off levels need the observation's sensor configuration")
        return self


def load_qtable_meta(data: Any, source: str) -> dict:
    """The validated metadata as a dict (``observation`` normalised: see
    :class:`Observation`), ``QTableError``-free: :class:`SchemaError` naming the field."""
    if not isinstance(data, dict):
        raise SchemaError(f"{source}: corrupt Q-table metadata (not a JSON object)")
    _check_format(data, QTABLE_FORMAT, source, "Q-table file")
    if data.get("version") != 1:
        raise SchemaError(f"{source}: Q-table format version {data.get('version')!r} is not "
                          f"supported (this program reads version 1)")
    doc = validate(QTableMeta, data, source, "Q-table file")
    out = dict(data)
    out["observation"] = doc.observation.model_dump(exclude_none=True)
    out.setdefault("training", {})
    out["state"] = dict(data["state"], next_table=doc.state.next_table)
    return out


# --- checkpoint training record ------------------------------------------------------------------
class PCG64State(BaseModel):
    model_config = STRICT
    state: Annotated[StrictInt, Field(ge=0, lt=2 ** 128)]
    inc: Annotated[StrictInt, Field(ge=0, lt=2 ** 128)]


class NumpyRngState(BaseModel):
    """``numpy.random.PCG64().state`` (the (start, safe point) draws of a training run)."""

    model_config = STRICT
    bit_generator: Literal["PCG64"]
    state: PCG64State
    has_uint32: Literal[0, 1]
    uinteger: Annotated[StrictInt, Field(ge=0, lt=2 ** 32)]


class CheckpointRecord(BaseModel):
    """What ``train`` needs to resume besides the tables: the iteration reached, every
    episode's outcome (``"0"`` / ``"1"`` per episode), per-epoch epsilon and state counts, the
    pair-draw RNG and the run config."""

    model_config = OPEN  # free-form statistics may sit beside
    iteration: Count
    successes: Annotated[StrictStr, Field(pattern=r"^[01]*$")]
    epsilon_by_epoch: list[Unit]
    states_by_epoch: list[Annotated[StrictInt, Field(ge=-1, le=COUNT_MAX)]]
    rng: NumpyRngState
    config: dict[str, Any]


def checkpoint_record(training: Any, source: str, cfg) -> CheckpointRecord:
    """The checkpoint's record, validated against the run it resumes (``cfg``, a
    ``TrainConfig``): the episodes match the iteration, one epsilon and state count per
    finished epoch, the iteration within the run, the run config the same."""
    rec = validate(CheckpointRecord, training, source, "training checkpoint")
    n_maps, per_epoch = len(cfg.maps), cfg.epoch * len(cfg.maps)
    problems = []
    if rec.iteration > cfg.iterations:
        problems.append(f"iteration {rec.iteration} is past the run's {cfg.iterations}")
    if len(rec.successes) != rec.iteration * n_maps:
        problems.append(f"successes holds {len(rec.successes)} episodes, iteration "
                        f"{rec.iteration} x {n_maps} maps means {rec.iteration * n_maps}")
    epochs = len(rec.successes) // per_epoch
    for name in ("epsilon_by_epoch", "states_by_epoch"):
        if len(getattr(rec, name)) != epochs:
            problems.append(f"{name} holds {len(getattr(rec, name))} values for {epochs} epochs")
    if problems:
        raise SchemaError(f"{source}: inconsistent training checkpoint: {'; '.join(problems)}")
    import json
    if json.loads(json.dumps(rec.config)) != json.loads(json.dumps(cfg.to_dict())):
        raise SchemaError(f"{source}: config: the checkpoint is of a run with another "
                          f"configuration")
    try:
        np.random.PCG64().state = rec.rng.model_dump()
    except (ValueError, TypeError) as exc:  # pragma: no cover - the model covers the fields
        raise SchemaError(f"{source}: rng: not a PCG64 state ({exc})") from None
    return rec


# --- run config ---------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def run_config_model():
    """The model of ``TrainConfig.to_dict()`` (``config.json``); built on first use
    (``training`` imports this module's users)."""
    from .training import TrainConfig
    return dataclass_model(TrainConfig, required=True, name="TrainConfig", overrides={
        "maps": Annotated[list[Annotated[StrictInt, Field(ge=0, le=9)]], Field(min_length=1)],
        "learner": Literal[tuple(LEARNERS)],
        "seed": NonNegInt,
        "iterations": Annotated[StrictInt, Field(ge=1, le=COUNT_MAX)],
        "epoch": Annotated[StrictInt, Field(ge=1, le=COUNT_MAX)],
    })


def load_run_config(data: Any, source: str):
    """A ``TrainConfig`` from a run config document (every field required)."""
    what = "" if source == "run config" else "run config"
    return validate(run_config_model(), data, source, what).value()


# --- tune's trial log ----------------------------------------------------------------------------
class TrialRecord(BaseModel):
    """One finished trial of ``tune`` (a line of ``trials.jsonl`` after the header)."""

    model_config = STRICT
    number: NonNegInt
    params: dict[str, FiniteFloat]
    score: Unit
    per_flood: dict[Literal[tuple(FLOOD_TYPES)], Unit]  # type: ignore[valid-type]


def load_trials(lines: list[str], source: str, space: dict, floods: list[str]) -> list[dict]:
    """The trial records of a ``trials.jsonl`` (lines after the header), each validated: its
    number in order, its parameters exactly the search space's and inside it, its per-flood
    scores for the search's floods, the score their mean."""
    from hazard_sim.schemas import parse_json
    out: list[dict] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        where = f"{source}: line {i + 2}"
        rec = validate(TrialRecord, parse_json(line, where), where, "trial record")
        problems = []
        if rec.number != len(out):
            problems.append(f"number {rec.number}, expected {len(out)}")
        if sorted(rec.params) != sorted(space):
            problems.append(f"params {sorted(rec.params)}, the search space is {sorted(space)}")
        for k, v in rec.params.items():
            if k in space and not space[k][0] <= v <= space[k][1]:
                problems.append(f"params.{k} {v} outside [{space[k][0]}, {space[k][1]}]")
        if sorted(rec.per_flood) != sorted(floods):
            problems.append(f"per_flood has {sorted(rec.per_flood)}, the search {sorted(floods)}")
        elif abs(rec.score - sum(rec.per_flood.values()) / len(floods)) > 1e-9:
            problems.append("score is not the mean of per_flood")
        if problems:
            raise SchemaError(f"{where}: not a valid trial record: {'; '.join(problems)}")
        out.append(rec.model_dump())
    return out


# --- benchmark cell cache ------------------------------------------------------------------------
class CellRow(BaseModel):
    """One result row: a method's success on a cell's pairs (Wilson 95 % interval)."""

    model_config = STRICT
    size: _setting("size")  # type: ignore[valid-type]
    # a generated cell's density, or MAP_SET ("maps"): the cells of a --map-file benchmark
    density: Literal[(*DENSITY_NAMES, MAP_SET)]  # type: ignore[valid-type]
    flood: Literal[tuple(FLOOD_TYPES)]  # type: ignore[valid-type]
    method: StrictStr
    split: Literal["standard", "validation"]
    success_rate: Unit
    successes: Count
    episodes: Annotated[StrictInt, Field(ge=1, le=COUNT_MAX)]
    ci95_low: Unit
    ci95_high: Unit
    mean_ticks: MaybeNaN
    outcomes: dict[Literal["succeeded", "failed", "timed_out"], Count]
    seconds: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
    # learned methods only; may be missing, not null (but for an undefined final epoch)
    seed: NonNegInt = None  # type: ignore[assignment]
    states: Annotated[StrictInt, Field(ge=-1, le=COUNT_MAX)] = None  # type: ignore[assignment]
    final_epoch_success: Optional[MaybeNaN] = None
    memory: NonNegInt = None  # type: ignore[assignment]

    @model_validator(mode="after")
    def _consistent(self):
        if self.successes > self.episodes:
            raise ValueError(f"successes {self.successes} > episodes {self.episodes}")
        if abs(self.success_rate - self.successes / self.episodes) > 1e-9:
            raise ValueError(f"success_rate {self.success_rate} is not successes / episodes")
        if not self.ci95_low <= self.success_rate <= self.ci95_high:
            raise ValueError("success_rate lies outside [ci95_low, ci95_high]")
        if sum(self.outcomes.values()) != self.episodes or \
                self.outcomes.get("succeeded", 0) != self.successes:
            raise ValueError("outcomes do not add up to the episodes and successes")
        return self


class CurvePoint(BaseModel):
    model_config = STRICT
    epoch: Annotated[StrictInt, Field(ge=1)]
    iterations: Annotated[StrictInt, Field(ge=1)]
    episodes: Annotated[StrictInt, Field(ge=1)]
    success_rate: Unit
    epsilon: MaybeNaN
    states: Annotated[StrictInt, Field(ge=-1)]


class CellCache(BaseModel):
    model_config = STRICT
    row: CellRow
    rows: Annotated[list[CellRow], Field(min_length=1)]
    curve: list[CurvePoint]
    signature: Annotated[StrictStr, Field(pattern=r"^[0-9a-f]{16}$")]

    @model_validator(mode="after")
    def _first_row(self):
        if self.rows[0] != self.row:
            raise ValueError("rows.0 differs from row")
        return self


def load_cell_cache(data: Any, source: str, cell: tuple, methods: list[str]) -> dict:
    """A cell cache, validated and checked against its task: ``cell`` = (size, density, flood),
    ``methods`` the rows' methods in order (``["double-q", "double-q+mem"]``,
    ``["a*-now"]``). Returns ``data``."""
    doc = validate(CellCache, data, source, "benchmark cell cache")
    got = [r.method for r in doc.rows]
    if got != list(methods):
        raise SchemaError(f"{source}: rows: methods {got}, the task gives {list(methods)}")
    for i, r in enumerate(doc.rows):
        if (r.size, r.density, r.flood) != tuple(cell):
            raise SchemaError(f"{source}: rows.{i}: cell {r.size}-{r.density}-{r.flood}, the "
                              f"task is {'-'.join(map(str, cell))}")
    return data


__all__ = ["SchemaError", "SettingsFile", "QTableMeta", "CheckpointRecord", "CellCache",
           "load_settings_doc", "load_qtable_meta", "checkpoint_record", "load_run_config",
           "load_cell_cache", "run_config_model", "FiniteFloat"]
