"""The API's results as typed objects (issue 27): what ``rig … --json`` prints, field by field.

Each result is a frozen dataclass whose fields carry their units in their names (``_lm``, ``_s``,
``_deg``). It also reads as the ``--json`` object it is printed as: ``result["flux_lm"]``,
``"symmetry" in result``, ``dict(result)`` and :meth:`Result.as_dict` give the same keys and
values as before, so code written against the dictionaries keeps working. A field that a
``--json`` object leaves out where it does not apply (``resume_command`` of a finished run,
``sim_truth_flux_lm`` of a real one) is None here and absent from :meth:`Result.as_dict`.

The flux itself is :class:`goniorig.analysis.reduction.RunFlux` and a fit :class:`goniorig.api.FitOutcome`;
the summaries of ``rig integrate`` (a distribution's many figures) stay mappings.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Self

JSON = dict[str, Any]


class Result(Mapping[str, Any]):
    """A typed result that reads as its ``--json`` mapping."""

    #: fields left out of the mapping when None (they do not apply to every result)
    OPTIONAL: ClassVar[frozenset[str]] = frozenset()

    def as_dict(self) -> JSON:
        """The ``--json`` object: every field, in declaration order, less the optional ones that are None."""
        out: JSON = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if value is None and f.name in self.OPTIONAL:
                continue
            out[f.name] = value
        return out

    def __getitem__(self, key: str) -> Any:
        return self.as_dict()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.as_dict())

    def __len__(self) -> int:
        return len(self.as_dict())

    @classmethod
    def from_mapping(cls, row: Mapping[str, Any]) -> Self:
        """The result of a mapping with exactly its keys (the optional ones may be missing)."""
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = set(row) - names
        if unknown:
            raise TypeError(f"{cls.__name__}: no field for {', '.join(sorted(unknown))}")
        return cls(**row)


@dataclass(frozen=True)
class RunStatus(Result):
    """One run of ``rig runs`` (:meth:`goniorig.store.RunRow.summary`): ``status`` is one of
    running, complete, interrupted, failed, or stale (marked running, measured by nobody)."""

    run_id: str
    status: str
    created: str
    points_planned: int
    points_done: int
    luminaire: str | None
    problem: str | None  # what an integrity check found wrong, else None


@dataclass(frozen=True)
class _RunFigures(RunStatus):
    """A run's status with its flux and what the flux means (``rig scan --json``, ``rig show --json``).

    ``flux_u_lm`` is the repeatability (k = 1), ``flux_u_total_lm`` the combined standard
    uncertainty, ``flux_U_lm`` the expanded uncertainty at ``coverage_factor`` k for
    ``coverage_probability`` (0.9545) with ``dof_eff`` effective degrees of freedom (None for ∞).
    Every flux field is None where the run has no total (``flux_null_reason`` says why)."""

    OPTIONAL: ClassVar[frozenset[str]] = frozenset({"coverage_probability", "sim_truth_flux_lm", "resume_command"})

    flux_lm: float | None = None
    flux_u_lm: float | None = None
    flux_u_total_lm: float | None = None
    flux_U_lm: float | None = None
    coverage_factor: float | None = None
    coverage_probability: float | None = None
    dof_eff: float | None = None
    uncertainty_budget: list[JSON] | None = None  # every component, goniorig.analysis.budget
    zero_level: JSON | None = None  # the dark and stray light subtracted (lx)
    flux_is_lower_bound: bool | None = None
    flux_null_reason: str | None = None
    flux_zone: JSON | None = None
    stabilised: bool | None = None
    epoch_s: float | None = None  # rig time the flux refers to
    epoch_source: str | None = None
    epoch_extrapolated: bool = False
    warnings: list[JSON] = dataclasses.field(default_factory=list)  # {"code", "message"} each
    notes: list[JSON] = dataclasses.field(default_factory=list)
    sim_truth_flux_lm: float | None = None  # a simulated run's true flux at its epoch
    colour: JSON | None = None  # with a chroma meter, else None
    rig_time_s: float = 0.0
    points_at_rest: int = 0


@dataclass(frozen=True)
class RunResult(_RunFigures):
    """What ``rig scan --json`` prints (and ``rig resume --json``); ``resume_command`` is the
    command that resumes an interrupted or failed run, with the ``--db`` it needs."""

    resume_command: str | None = None


@dataclass(frozen=True)
class RunInfo(_RunFigures):
    """What ``rig show --json`` prints: the figures of a scan, the stored run's record, the
    stabilisation record and every event."""

    updated: str = ""
    config_hash: str = ""
    software: JSON = dataclasses.field(default_factory=dict)
    points_flagged: int = 0
    budget_lm: JSON | None = None
    stabilisation: list[JSON] = dataclasses.field(default_factory=list)
    event_counts: dict[str, int] = dataclasses.field(default_factory=dict)
    events: list[JSON] = dataclasses.field(default_factory=list)


@dataclass(frozen=True)
class DryRun(Result):
    """What ``rig scan --dry-run --json`` prints: the plan's size, travel and duration estimate
    (s of rig time), the warm-up gate's share, and its soft-limit violations."""

    points: int
    measure: int
    reference: int
    dark: int
    shadow: int
    travel_deg: JSON  # per axis
    duration_s: float  # stop-and-go
    lower_bound_s: float
    duration_fly_s: float  # the same plan on the fly
    fly_bound_s: float
    fly_velocity_deg_s: float
    violations: list[Any]
    grid: str
    coverage: str
    warmup_min_s: float  # the shortest warm-up gate (its window), 0 with the gate off
    warmup_max_s: float  # its timeout
    warmup_on_timeout: str | None
    #: an adaptive run's (``scan.adaptive``): the first pass is the plan above; its target and
    #: budgets (None for a uniform plan)
    adaptive: JSON | None = None


@dataclass(frozen=True)
class Conversion(Result):
    """What ``rig convert --json`` prints: the file written and the flux before (the source's, in
    its own angles) and after (the written file read back)."""

    source: str
    source_system: str
    source_flux_lm: float
    file: str
    format: str
    system: str
    flux_lm: float
    flux_change_rel: float | None
    resampled: bool


@dataclass(frozen=True)
class Export(Result):
    """What ``rig export`` wrote: the file, its format and the run's flux, and where they apply
    the symmetrisation's RMS residual (of the maximum), the resampling, and a Type B/A file's own flux."""

    OPTIONAL: ClassVar[frozenset[str]] = frozenset(
        {"flux_null_reason", "symmetry", "symmetry_residual", "resampled", "system", "system_flux_lm"}
    )

    file: str
    format: str
    flux_lm: float | None
    flux_null_reason: str | None = None
    symmetry: str | None = None
    symmetry_residual: float | None = None
    resampled: bool | None = None
    system: str | None = None
    system_flux_lm: float | None = None
