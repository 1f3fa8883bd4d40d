"""The Python API: everything the ``rig`` command does, callable from a script or a notebook.

    >>> import goniorig
    >>> run = goniorig.scan(sim=True, grid="30x10", db="runs.sqlite")    # doctest: +SKIP
    >>> run.flux().flux_lm, run.flux().flux_u_lm                    # doctest: +SKIP
    >>> fit = run.fit()                                            # doctest: +SKIP
    >>> run.plot("polar", "polar.png")                             # doctest: +SKIP

A :class:`Run` is a stored run (opened with :func:`open_run`, made by :func:`scan`, continued by
:func:`resume`); a :class:`PhotometricFile` is an IES or EULUMDAT file (:func:`read_file`). Both
give the distribution, its flux, a fit, diagrams; a run also exports and reports. Every result is
plain data (dataclasses and dicts with units in their keys); the CLI only prints them.

Errors are the project's own (:mod:`goniorig.errors`, :class:`goniorig.drivers.base.DeviceError`), each with a
one-line message; none is a user's traceback.

Size (over 600 lines): the library's whole surface (files, runs, fits, scans) in one place a user
reads, one module a user's help() shows whole; the result types are goniorig.results.
"""

from __future__ import annotations

import math
import os
import shlex
from collections import Counter
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from goniorig import __all__ as _PACKAGE_NAMES
from goniorig import files as files_mod
from goniorig.errors import DataError, ParameterError, UsageError
from goniorig.files import check_destination
from goniorig.records import RunData
from goniorig.results import JSON, Conversion, DryRun, Export, RunInfo, RunResult, RunStatus
from goniorig.store import Store, default_db


def uncertainty_fields(rf: RunFlux | None) -> JSON:
    """The GUM keys of a run's flux (rig.budget): ``flux_U_lm`` (the expanded uncertainty U),
    ``coverage_factor`` (k), ``dof_eff`` (ν_eff, None for ∞), ``uncertainty_budget`` (every
    component) and ``zero_level`` (what was subtracted as dark and stray light); None without a flux."""
    b = rf.budget if rf is not None else None
    if rf is None or b is None:
        return {
            "flux_U_lm": None,
            "coverage_factor": None,
            "dof_eff": None,
            "uncertainty_budget": None,
            "zero_level": None,
        }
    z = rf.zero
    return {
        "flux_U_lm": b.expanded_lm,
        "coverage_factor": b.coverage_factor,
        "coverage_probability": 0.9545,
        "dof_eff": None if math.isinf(b.dof_eff) else b.dof_eff,
        "uncertainty_budget": [c.as_dict() for c in b.components],
        "zero_level": None
        if z is None
        else {
            "measured": z.measured,
            "offset_lx": z.offset_lx,
            "u_lx": z.u_lx,
            "dark_lx": z.dark_lx,
            "shadow_lx": z.shadow_lx,
            "stray_lx": z.stray_lx,
        },
    }


def _points_at_rest(points: list[PointRecord]) -> int:
    """``points_at_rest`` of ``scan --json`` and ``show --json``: measurement points read with the arm
    still (every one in a step scan; in a fly scan those that fell back, :func:`rig.checks.points_at_rest`)."""
    from goniorig.analysis.checks import points_at_rest  # deferred: would load colour, numpy, …

    return points_at_rest(points)


if TYPE_CHECKING:  # (the photometry is imported where it is used: a refusal need not load numpy and scipy)
    from collections.abc import Callable

    from matplotlib.figure import Figure

    from goniorig.analysis.colour import RunColour
    from goniorig.analysis.fit import FitData, FitResult, Posterior
    from goniorig.analysis.reduction import RunFlux
    from goniorig.config import RigConfig
    from goniorig.outputs.document import Document
    from goniorig.photometry.distribution import Distribution
    from goniorig.records import PointRecord, RunRow
    from goniorig.scanning.display import Display
    from goniorig.scanning.engine import Interrupts, Outcome

    #: a fit's progress: (model, steps done, steps at most, τ estimate or None), as ``rig fit`` shows it
    Progress = Callable[..., None]

#: the package's names (``goniorig.__all__``: what ``import goniorig`` offers) and the checks the CLI calls first
__all__ = [*_PACKAGE_NAMES, "check_model", "check_plot", "is_file"]


@dataclass(frozen=True)
class StoreOptions:
    """How the run database is held, where a caller needs other than the store's own: a pause
    inside each point's transaction (s), the pauses between a failed write's retries (s), and
    SQLite's wait for another process's lock (s). The tests set them (through ``rig``'s
    ``GONIORIG_DEBUG_*`` variables) to make faults happen in seconds; the library reads no
    environment for them."""

    commit_delay_s: float = 0.0
    write_retries_s: tuple[float, ...] | None = None  # None: goniorig.store.WRITE_RETRIES_S
    busy_timeout_s: float | None = None  # None: goniorig.store.BUSY_TIMEOUT_S


def open_store(
    db: str | Path | None = None, create: bool = True, pages: str = "all", options: StoreOptions | None = None
) -> Store:
    """The run database ``db`` (default: $RIG_DB or ./rig-runs.sqlite); ``pages`` as :class:`Store`'s;
    ``options``: how it is held (:class:`StoreOptions`, default the store's own)."""
    from goniorig.store import BUSY_TIMEOUT_S, WRITE_RETRIES_S  # deferred: would load numpy

    o = options or StoreOptions()
    return Store(
        str(db) if db is not None else default_db(),
        create=create,
        commit_delay_s=o.commit_delay_s,
        write_retries_s=o.write_retries_s if o.write_retries_s is not None else WRITE_RETRIES_S,
        pages=pages,
        busy_timeout_s=o.busy_timeout_s if o.busy_timeout_s is not None else BUSY_TIMEOUT_S,
    )


def is_file(source: str | Path) -> bool:
    """Whether ``source`` names a photometric file (by its suffix, or because it exists) rather than a run id."""
    from goniorig.outputs.formats import READERS  # deferred: would load numpy, scipy

    path = Path(source)
    try:
        return path.suffix.lower() in READERS or path.exists()
    except (OSError, ValueError):  # a name too long for the file system (or with a NUL) names no file
        return False


# ------------------------------------------------------------------------------------------ fitting


def check_model(model: str) -> None:
    """UsageError unless ``model`` is a fit model's name or "auto"."""
    from goniorig.analysis.models import MODELS  # deferred: would load numpy

    if model not in (*MODELS, "auto"):
        raise ParameterError("model", f" must be {', '.join(MODELS)} or auto, got '{model}'")


def check_plot(kind: str, units: str, out: str | Path | None) -> None:
    """UsageError unless the diagram kind, its units and its output file can be drawn."""
    from goniorig.outputs import diagrams  # deferred: would load colour, corner, …

    if kind not in diagrams.KINDS:
        raise ParameterError("kind", f" must be one of {', '.join(diagrams.KINDS)}, got '{kind}'")
    if units not in ("", "cd", "cd/klm"):
        raise ParameterError("units", f" must be cd or cd/klm, got '{units}'")
    diagrams.check_out(out)  # None: the figure is returned


@dataclass
class FitOutcome:
    """The models fitted to one data set, the preferred one, and what the ``fit`` command reports.

    ``summary`` is the ``rig fit --json`` object; ``result`` the chosen model's
    :class:`rig.fit.FitResult` (chains, posterior samples); ``results`` every sampled model.
    """

    chosen: str
    preferred: str
    results: dict[str, FitResult]
    summary: JSON
    data: FitData | None = None

    @property
    def result(self) -> FitResult:
        return self.results[self.chosen]

    @property
    def warnings(self) -> list[JSON]:
        warnings: list[JSON] = self.summary["warnings"]
        return warnings


class _Measured:
    """What a run and a file have in common: a distribution, its flux summary, fits and diagrams."""

    label: str

    def distribution(self) -> Distribution:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def grid_distribution(self) -> Distribution | None:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def fit_data(self) -> FitData:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def quadrature(self) -> JSON:  # pragma: no cover - both subclasses define it
        """The flux of the measured angles by quadrature: flux_lm, flux_u_lm, down_lm."""
        raise NotImplementedError

    def source_name(self) -> str:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def colour(self) -> RunColour | None:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def _chain_store(self, save: bool) -> _Chains | None:  # pragma: no cover - both subclasses define it
        raise NotImplementedError

    def title(self) -> str:
        return self.label

    def subtitle(self) -> str:
        """What a diagram names in small print under its title (a run's id, a file's name)."""
        return ""

    def fit(
        self,
        model: str = "auto",
        *,
        tilt: bool = False,
        offset: bool = False,
        gain: bool = False,
        fixed_noise: bool = False,
        seed: int = 0,
        max_steps: int = 20_000,
        save: bool = False,
        progress: Progress | None = None,
    ) -> FitOutcome:
        """Fit Warn-spot, Lambertian and isotropic models with emcee (see ``rig fit``).

        ``model`` "auto" with no nuisance flags searches every family with every nuisance variant
        and reports the preferred one (PSIS-LOO); a named model is reported as asked.
        """
        check_model(model)
        chains = self._chain_store(save)
        return _fit(self, model, tilt, offset, gain, fixed_noise, seed, max_steps, chains, progress)

    def plot(
        self, kind: str, out: str | Path | None = None, *, height_m: float = 3.0, units: str = "", seed: int = 0
    ) -> Path | Figure:
        """Draw one diagram (``kind`` one of :data:`rig.diagrams.KINDS`) into F.png, F.svg or F.pdf and
        return its path; with no ``out``, return the matplotlib Figure (a notebook shows it)."""
        from goniorig.outputs import diagrams  # deferred: would load colour, corner, …

        check_plot(kind, units, out)
        title, small = self.title(), self.subtitle()
        if kind == "cct":
            colour = self.colour()
            if colour is None:
                raise DataError(f"{self.label}: no colour was measured (a chroma meter such as the CL-200A gives it)")
            drawn = diagrams.cct_plot(colour, out, title=title, subtitle=small)
        elif kind in ("fit", "corner"):
            fitted = self.fit(seed=seed)
            if kind == "fit":
                drawn = diagrams.fit_plot(fitted.result, fitted.data, out)
            else:
                drawn = diagrams.corner_plot(fitted.result, out)
        else:
            dist = self.distribution()
            if kind == "polar":
                drawn = diagrams.polar(dist, out, units=units or "cd/klm", title=title, subtitle=small)
            elif kind == "cartesian":
                drawn = diagrams.cartesian(dist, out, units=units or "cd", title=title, subtitle=small)
            elif kind == "isocandela":
                drawn = diagrams.isocandela(dist, out, title=title, subtitle=small)
            elif kind == "cone":
                drawn = diagrams.cone(dist, out, title=title, subtitle=small)
            else:
                drawn = diagrams.isolux(dist, out, height_m=height_m, title=title, subtitle=small)
        figure: Figure = drawn["figure"]
        return figure if out is None else Path(out)


def _fit(
    src: _Measured,
    model: str,
    tilt: bool,
    offset: bool,
    gain: bool,
    fixed_noise: bool,
    seed: int,
    max_steps: int,
    chains: _Chains | None,
    progress: Progress | None = None,
) -> FitOutcome:
    """The search (or the named model) fitted to ``src``; ``chains`` keeps them with a stored run."""
    from goniorig.analysis.checks import warning  # deferred: would load colour, numpy, …
    from goniorig.analysis.fit import (
        PRIORS_TEXT,
        Posterior,
        _with_scale,
        adequacy,
        candidate_specs,
        compare,
        fit,
        result_dict,
        screen,
    )  # deferred: would load colour, corner, …

    data, quad = src.fit_data(), src.quadrature()
    specs = candidate_specs(
        search=model == "auto" and not (tilt or offset or gain),
        tilt=tilt,
        offset=offset,
        gain=gain,
        noise=not fixed_noise,
    )
    if model != "auto":
        specs = {model: specs[model]} | {k: v for k, v in specs.items() if k != model}
    specs, dropped, modes = screen(data, specs, keep=None if model == "auto" else model)
    if model != "auto" and model not in specs:
        raise DataError(
            f"{src.label}: the {model} model is far from these data (its best log-likelihood is "
            f"{dropped[model]['below_best']:.0f} below the best model's); fit --model auto"
        )
    results = {}
    for name, spec in specs.items():
        key = {k: getattr(spec, k) for k in ("model", "tilt", "offset", "gain", "noise")} | {"seed": seed}
        previous = chains.load(key, Posterior(_with_scale(spec, data), data)) if chains else None
        step = (lambda *a, _name=name: progress(_name, *a)) if progress is not None else None
        results[name] = fit(
            data, spec, seed=seed, max_steps=max_steps, previous=previous, mode=modes.get(name), progress=step
        )
        if chains:
            chains.save(key, results[name])
    preferred, table = compare(results)
    table.update({n: {"screened": True, **v} for n, v in dropped.items()})
    chosen = preferred if model == "auto" else model
    out = {
        "source": src.source_name(),
        **result_dict(results[chosen]),
        "variant": chosen,
        "preferred": preferred,
        "comparison": table,
        "quadrature": quad,
        "priors": PRIORS_TEXT,
        "subsampled": getattr(data, "subsampled", None),
    }
    ad = adequacy(results[chosen], quad, src.grid_distribution())
    out["adequate"] = out["model_adequate"] = ad["adequate"]
    out["adequacy_reasons"] = ad["reasons"]
    out["adequacy_checks"] = ad["checks"]
    fl = ad["checks"]["flux"]
    out["adequacy"] = (
        f"fitted flux in the measured range {fl['fitted_lm']:.1f} lm vs quadrature {fl['quadrature_lm']:.1f}"
        f" lm: difference {fl['difference_lm']:+.1f} lm against a combined 1σ of {fl['combined_u_lm']:.1f} lm"
        + ("" if ad["adequate"] else "; the model does not describe these data: " + "; ".join(ad["reasons"]))
    )
    out["warnings"] = []
    if not ad["adequate"]:
        out["warnings"].append(
            warning("fit_inadequate", f"the {chosen} fit does not describe the data: " + "; ".join(ad["reasons"]))
        )
    for why in chains.damaged if chains else []:
        out["warnings"].append(
            warning("saved_chain_damaged", f"{why}; that fit started afresh, and its new chain replaces it")
        )
    if not results[chosen].converged:
        out["warnings"].append(
            warning(
                "fit_not_converged",
                f"the {chosen} chain did not converge within {max_steps} steps, so its intervals are not to be "
                "trusted and the fit is not adequate: run `rig fit` again with a larger --max-steps, or with "
                "--save to extend the saved chain, or fit a simpler model (--model)",
            )
        )
    return FitOutcome(chosen, preferred, results, out, data)


class _Chains:
    """Saved chains of one run (``rig fit --save``): a saved chain is extended, not restarted."""

    def __init__(self, db: str, run_id: str, options: StoreOptions | None = None) -> None:
        self.db, self.run_id, self.options = db, run_id, options
        self.damaged: list[str] = []  # what could not be read back (the fit then starts afresh)

    def load(self, key: JSON, post: Posterior) -> tuple[Any, Any] | None:
        """The saved (chain, log_prob) of this fit, or None. A chain saved before the gain was sampled
        in ln g (its key has no ``parametrisation``) is carried over exactly (:func:`rig.fit.migrate_chain`)."""
        from goniorig.analysis.fit import CHAIN_PARAMETRISATION, migrate_chain  # deferred: would load colour, corner, …
        from goniorig.store import DamagedChain, load_chain  # deferred: would load numpy

        with open_store(self.db, create=False, options=self.options) as store:
            try:
                found = load_chain(store, self.run_id, key | {"parametrisation": CHAIN_PARAMETRISATION})
                if found is None:
                    old = load_chain(store, self.run_id, key)
                    found = None if old is None else migrate_chain(old[0], old[1], post, from_version=1)
                if found is not None and found[0].shape[2] != len(post.names):
                    n, m = found[0].shape[2], len(post.names)
                    raise DamagedChain(f"the saved chain has {n} parameters where the fit has {m}")
                return None if found is None else (found[0], found[1])
            except DamagedChain as exc:
                why = str(exc)
                self.damaged.append(why if why.startswith("run ") else f"run {self.run_id}: {why}")
                return None

    def save(self, key: JSON, result: FitResult) -> None:
        from goniorig.analysis.fit import CHAIN_PARAMETRISATION  # deferred: would load colour, corner, …
        from goniorig.store import save_chain  # deferred: would load numpy

        with open_store(self.db, create=False, options=self.options) as store:
            key = key | {"parametrisation": CHAIN_PARAMETRISATION}
            save_chain(store, self.run_id, key, result.chain.full, result.chain.full_log_prob)


# ------------------------------------------------------------------------------------------ files


class PhotometricFile(_Measured):
    """An IES LM-63 or EULUMDAT file, read once."""

    def __init__(self, path: str | Path) -> None:
        from goniorig.outputs.formats import read_distribution  # deferred: would load numpy, scipy

        self.path = Path(path)
        self.label = str(self.path)
        self._dist = read_distribution(self.path)

    def distribution(self) -> Distribution:
        return self._dist

    def grid_distribution(self) -> Distribution:
        return self._dist

    def source_name(self) -> str:
        return str(self.path)

    def colour(self) -> None:
        """A photometric file has no colour over angle."""
        return None

    def title(self) -> str:
        return self._dist.keywords.get("LUMINAIRE") or self.path.name

    def subtitle(self) -> str:
        kw = self._dist.keywords
        maker = " ".join(x for x in (kw.get("MANUFAC", ""), kw.get("LUMCAT", "")) if x)
        return f"{self.path.name}" + (f" · {maker}" if maker else "")

    def fit_data(self) -> FitData:
        from goniorig.analysis.fit import FitData  # deferred: would load colour, corner, …

        return FitData.from_distribution(self._dist, str(self.path))

    def quadrature(self) -> JSON:
        from goniorig.photometry.quantities import coverage_gap, flux  # deferred: would load numpy, scipy

        gap = coverage_gap(self._dist)
        if gap is not None:
            raise DataError(f"{self.path}: {gap}")
        q = flux(self._dist)
        return {"flux_lm": q.flux_lm, "flux_u_lm": q.u_lm or 0.0, "down_lm": q.down_lm}

    def summary(self) -> JSON:
        """Total flux, zonal lumens, beam/field angles, CIE flux code and efficacy (``rig integrate``)."""
        from goniorig.design.figures import summary  # deferred: would load colour, numpy, …

        return {"source": str(self.path), **summary(self._dist)}

    def _chain_store(self, save: bool) -> None:
        if save:
            raise ParameterError("save", " keeps a chain with a run; it does not apply to a file")
        return None


def convert(
    source: str | Path, to: str, out: str | Path, system: str = "C", system_step_deg: float = 2.5
) -> Conversion:
    """``rig convert``: ``source`` written as ``to`` (ies, ies2002, ldt) in ``system`` at ``out``,
    with the flux before and after (:func:`goniorig.outputs.conversion.convert`)."""
    from goniorig.outputs.conversion import convert as _convert  # deferred: would load colour, corner, …

    return Conversion.from_mapping(_convert(source, to, out, system, system_step_deg))


def read_file(path: str | Path) -> PhotometricFile:
    """Open an .ies or .ldt file."""
    return PhotometricFile(path)


# ------------------------------------------------------------------------------------------ runs


class RunSnapshot(_Measured):
    """A stored run as read once (:class:`goniorig.records.RunData`), its flux computed once: what
    one call of :class:`Run` computes its answer from (a flux, a fit, a diagram, a report), so that
    none of them reads the store or computes the flux again. ``calibration``: a photometer
    calibration to compute with instead of the stored one (the stored run is not changed)."""

    def __init__(self, data: RunData, calibration: JSON | None = None) -> None:
        run = data.run
        if calibration is not None:
            from goniorig.analysis.reduction import with_calibration  # deferred: would load colour, corner, …

            run = with_calibration(run, calibration)
        self.data = RunData(run, data.points, data.events)
        self.run_id = self.label = data.run_id
        self._flux: RunFlux | DataError | None = None
        self._colour: RunColour | None = None
        self._colour_done = False  # colour() computed (its answer may be None)

    @property
    def run(self) -> RunRow:
        return self.data.run

    @property
    def points(self) -> list[PointRecord]:
        return self.data.points

    def source_name(self) -> str:
        return self.run_id

    def title(self) -> str:
        """The luminaire: ``[luminaire]`` manufacturer and catalogue number, else ``[run]
        luminaire``, else the simulated luminaire, else the run."""
        from goniorig.outputs.exports import luminaire_name  # deferred: would load colour, corner, …

        return luminaire_name(self.run)

    def subtitle(self) -> str:
        return f"run {self.run_id}"

    def flux(self) -> RunFlux:
        """The total flux (lm) with its uncertainty budget and warnings (:func:`goniorig.analysis.reduction.run_flux`),
        computed on first use (a run that cannot give one raises the same DataError each time)."""
        if self._flux is None:
            from goniorig.analysis.reduction import run_flux  # deferred: would load colour, corner, …

            try:
                self._flux = run_flux(self.run, self.points)
            except DataError as exc:
                self._flux = exc
        if isinstance(self._flux, DataError):
            raise self._flux
        return self._flux

    def flux_or_none(self) -> RunFlux | None:
        """The flux, or None where the run cannot give one yet."""
        try:
            return self.flux()
        except DataError:
            return None

    def colour(self) -> RunColour | None:
        """Colour over angle (:class:`goniorig.analysis.colour.RunColour`), or None when no colour was measured."""
        if not self._colour_done:
            from goniorig.analysis.colour import run_colour  # deferred: would load colour, corner, …

            self._colour, self._colour_done = run_colour(self.run, self.points), True
        return self._colour

    def complete_flux(self) -> RunFlux:
        """The flux of a run that has every planned point, or DataError with why it has no total."""
        rf = self.flux()
        if not rf.complete:
            raise DataError(rf.null_reason)
        return rf

    def distribution(self) -> Distribution:
        """The measured grid as a distribution (with the run's mean input power, when measured)."""
        rf = self.complete_flux()
        if rf.distribution is None:
            raise DataError(f"run {self.run_id}: not every grid point is good; it cannot be drawn on its grid")
        return replace(rf.distribution, input_watts=rf.power_w) if rf.power_w else rf.distribution

    def grid_distribution(self) -> Distribution | None:
        return self.flux().distribution

    def fit_data(self) -> FitData:
        from goniorig.analysis.fit import FitData  # deferred: would load colour, corner, …

        return FitData.from_run(self.run, self.points)

    def quadrature(self) -> JSON:
        rf = self.complete_flux()
        down = rf.grid_result.down_lm if rf.grid_result is not None else rf.flux_lm
        return {"flux_lm": rf.flux_lm, "flux_u_lm": rf.flux_u_lm, "down_lm": down}

    def _chain_store(self, save: bool) -> _Chains | None:
        if save:
            raise ParameterError("save", " keeps a chain with a stored run; a snapshot has no store")
        return None

    def summary(self) -> JSON:
        """The ``rig integrate RUN`` summary: the distribution's figures with the run's flux uncertainty."""
        from goniorig.config import run_config  # deferred: would load colour, dynamixel_sdk, …
        from goniorig.design.figures import summary  # deferred: would load colour, numpy, …
        from goniorig.design.opening import opening_from_config  # deferred: would load numpy, scipy

        rf = self.flux()
        if not rf.complete:
            return {
                "source": f"run {self.run_id}",
                "flux_lm": None,
                "flux_u_lm": None,
                "flux_null_reason": rf.null_reason,
                "flux_zone": rf.zone,
                "stabilised": rf.stabilised,
                "warnings": rf.warnings,
                "notes": rf.notes,
            }
        if rf.distribution is None:
            raise DataError(
                f"run {self.run_id}: not every grid point is good, so only the total flux is known "
                f"({rf.flux_lm:.1f} lm from scattered directions)"
            )
        dist = replace(rf.distribution, input_watts=rf.power_w) if rf.power_w else rf.distribution
        opening = opening_from_config(run_config(self.run).luminaire)
        return {
            "source": f"run {self.run_id}",
            **summary(dist, opening),
            "flux_u_lm": rf.flux_u_lm,
            "flux_u_total_lm": rf.flux_u_total_lm,
            **uncertainty_fields(rf),
            "flux_is_lower_bound": rf.lower_bound,
            "stabilised": rf.stabilised,
            "warnings": rf.warnings,
            "notes": rf.notes,
        }

    def flux_fields(self) -> JSON:
        """The flux keys of ``scan --json`` and ``show --json``: the number, its uncertainty, what it means."""
        run, rf = self.run, self.flux_or_none()
        row = {
            "flux_lm": rf.flux_lm if rf else None,
            "flux_u_lm": rf.flux_u_lm if rf else None,
            "flux_u_total_lm": rf.flux_u_total_lm if rf else None,
            **uncertainty_fields(rf),
            "flux_is_lower_bound": rf.lower_bound if rf and rf.complete else None,
            "flux_null_reason": (rf.null_reason if rf else "the run has too few good points for a flux"),
            "flux_zone": rf.zone if rf else None,
            "stabilised": rf.stabilised if rf else None,
            "epoch_s": rf.epoch_s if rf else None,
            "epoch_source": rf.epoch_source if rf else None,
            "epoch_extrapolated": rf.extrapolated if rf else False,
            "warnings": rf.warnings if rf else [],
            "notes": rf.notes if rf else [],
        }
        if run.config_source.get("sim") and rf is not None and rf.epoch_s is not None:
            from goniorig.config import run_config  # deferred: would load colour, dynamixel_sdk, …
            from goniorig.scanning.simrig import sim_truth_flux  # deferred: would load colour, dynamixel_sdk, …

            # an extrapolated run claims the stabilised luminaire's flux: the truth long after switch-on
            row["sim_truth_flux_lm"] = sim_truth_flux(run_config(run), None if rf.extrapolated else rf.epoch_s)
        colour = self.colour() if rf is not None else None
        row["colour"] = colour.as_dict() if colour else None
        if colour:
            row["warnings"] = [*row["warnings"], *colour.warnings]
        return row


@dataclass
class Run(_Measured):
    """A stored run of the rig: its points, events, flux, fits, exports and report.

    Each call reads the store afresh, once (a :class:`RunSnapshot`; a run being scanned by another
    process shows its progress), and computes its flux at most once.
    ``outcome`` is set when the run came from :func:`scan` or :func:`resume` in this process.
    """

    run_id: str
    db: str
    outcome: Outcome | None = None
    injected: JSON | None = None
    driver_retries: int = 0
    #: a photometer calibration to compute with instead of the stored one (``rig integrate RUN
    #: --calibration FILE``; :func:`goniorig.config.load_calibration`): the stored run is not changed
    calibration: JSON | None = None
    #: what laid out the last report's PDF: "chromium", or "matplotlib" where no Chromium is installed
    pdf_engine: str | None = None
    #: the last report's document (goniorig.outputs.document): its blocks, to render again (another paper)
    #: without a second fit
    report_document: Document | None = None
    #: how the store is held (:class:`StoreOptions`); None: the store's own
    store_options: StoreOptions | None = None

    @property
    def label(self) -> str:  # type: ignore[override]
        return self.run_id

    def snapshot(self) -> RunSnapshot:
        """The run as stored now, read once (with this run's calibration, if any)."""
        with open_store(self.db, create=False, options=self.store_options) as store:
            data = store.load(self.run_id)
        return RunSnapshot(data, self.calibration)

    def source_name(self) -> str:
        return self.run_id

    def title(self) -> str:
        """The luminaire: ``[luminaire]`` manufacturer and catalogue number, else ``[run]
        luminaire``, else the simulated luminaire, else the run."""
        return self.snapshot().title()

    def subtitle(self) -> str:
        return f"run {self.run_id}"

    def row(self) -> RunRow:
        """The stored run row (:class:`goniorig.records.RunRow`)."""
        return self.snapshot().run

    def points(self) -> list[PointRecord]:
        return self.snapshot().points

    def events(self) -> list[JSON]:
        return self.snapshot().data.events

    def flux(self) -> RunFlux:
        """The total flux (lm) with its uncertainty budget and warnings
        (:func:`goniorig.analysis.reduction.run_flux`)."""
        return self.snapshot().flux()

    def flux_or_none(self) -> RunFlux | None:
        """The flux, or None where the run cannot give one yet."""
        return self.snapshot().flux_or_none()

    def colour(self) -> RunColour | None:
        """Colour over angle (:class:`goniorig.analysis.colour.RunColour`), or None when no colour was measured."""
        return self.snapshot().colour()

    def complete_flux(self) -> RunFlux:
        """The flux of a run that has every planned point, or DataError with why it has no total."""
        return self.snapshot().complete_flux()

    def distribution(self) -> Distribution:
        """The measured grid as a distribution (with the run's mean input power, when measured)."""
        return self.snapshot().distribution()

    def grid_distribution(self) -> Distribution | None:
        return self.snapshot().grid_distribution()

    def fit_data(self) -> FitData:
        return self.snapshot().fit_data()

    def quadrature(self) -> JSON:
        return self.snapshot().quadrature()

    def _chain_store(self, save: bool) -> _Chains | None:
        return _Chains(self.db, self.run_id, self.store_options) if save else None

    def summary(self) -> JSON:
        """The ``rig integrate RUN`` summary: the distribution's figures with the run's flux uncertainty."""
        return self.snapshot().summary()

    def fit(
        self,
        model: str = "auto",
        *,
        tilt: bool = False,
        offset: bool = False,
        gain: bool = False,
        fixed_noise: bool = False,
        seed: int = 0,
        max_steps: int = 20_000,
        save: bool = False,
        progress: Progress | None = None,
    ) -> FitOutcome:
        """Fit Warn-spot, Lambertian and isotropic models with emcee (see ``rig fit``), on one
        snapshot of the run; ``save`` keeps (and extends) the chains with the stored run."""
        check_model(model)
        chains = self._chain_store(save)
        return _fit(self.snapshot(), model, tilt, offset, gain, fixed_noise, seed, max_steps, chains, progress)

    def plot(
        self, kind: str, out: str | Path | None = None, *, height_m: float = 3.0, units: str = "", seed: int = 0
    ) -> Path | Figure:
        """Draw one diagram of one snapshot of the run (see :meth:`_Measured.plot`)."""
        return self.snapshot().plot(kind, out, height_m=height_m, units=units, seed=seed)

    def result(self) -> RunResult:
        """The ``rig scan --json`` object: the run's summary, flux fields and rig time."""
        snap = self.snapshot()  # one read of the store for the flux, its fields and the colour
        run, points = snap.run, snap.points
        row = {
            **run.summary(),
            **snap.flux_fields(),
            "rig_time_s": run.rig_time_s,
            "points_at_rest": _points_at_rest(points),
        }
        if self.outcome is not None and getattr(self.outcome, "parked", True) is False:
            text = f"the arm could not be parked ({self.outcome.park_error}); check the rig before touching it"
            row["warnings"] = [*row["warnings"], {"code": "not_parked", "message": text}]
        if row["colour"]:
            row["colour"] = {k: v for k, v in row["colour"].items() if k != "points"}  # `rig show` has them
        if row["status"] in ("interrupted", "failed"):
            row["resume_command"] = resume_command(self.run_id, self.db)
        return RunResult.from_mapping(row)

    def info(self) -> RunInfo:
        """The ``rig show --json`` object: status, counts, flux, stabilisation record and events."""
        snap = self.snapshot()
        run, points, events = snap.run, snap.points, snap.data.events
        rf = snap.flux_or_none()
        return RunInfo.from_mapping(
            {
                **run.summary(),
                "updated": run.updated,
                "rig_time_s": run.rig_time_s,
                "config_hash": run.config_hash,
                "software": run.software,
                "points_flagged": sum(1 for p in points if p.flags),
                "points_at_rest": _points_at_rest(points),
                **snap.flux_fields(),
                "budget_lm": rf.budget_lm if rf else None,
                "stabilisation": [asdict(g) for g in run.gate],
                "event_counts": dict(Counter(e["kind"] for e in events)),
                "events": events,
            }
        )

    def export(
        self,
        fmt: str,
        out: str | Path,
        *,
        grid: str | tuple[float, float] | None = "15x5",
        symmetry: str | None = None,
        system: str = "C",
        system_step_deg: float = 2.5,
        snapshot: RunSnapshot | None = None,
    ) -> Export:
        """Write an IES (LM-63-2019 or 2002), LDT, CSV or JSON export; returns what was written.
        ``system`` "B" or "A": an IES file of Type B or A photometry (rig.exports.export_run).
        ``snapshot``: the run as already read (else it is read now)."""
        from goniorig.config import parse_grid  # deferred: would load colour, dynamixel_sdk, …
        from goniorig.outputs.exports import MAX_EXPORT_VALUES, export_run  # deferred: would load colour, corner, …

        if isinstance(grid, str):
            try:
                grid = parse_grid(grid)
            except ValueError as exc:
                raise ParameterError("grid", f": {exc}") from None
        if grid is not None:
            n = (round(360.0 / grid[0]) + 1) * (round(180.0 / grid[1]) + 1)
            if n > MAX_EXPORT_VALUES:
                raise UsageError(
                    f"--grid {grid[0]:g}x{grid[1]:g} gives {n:,} intensities; an export holds at most "
                    f"{MAX_EXPORT_VALUES:,} (e.g. 1x1)"
                )
        snap = snapshot or self.snapshot()
        return Export.from_mapping(
            export_run(
                snap.data,
                fmt,
                out,
                grid=grid,
                symmetry=symmetry,
                system=system,
                system_step_deg=system_step_deg,
                flux=snap.flux,
            )
        )

    def report(
        self,
        out_dir: str | Path,
        *,
        seed: int = 0,
        height_m: float = 3.0,
        max_steps: int = 20_000,
        pdf: bool = False,
        paper: str = "a4",
        snapshot: RunSnapshot | None = None,
    ) -> Path:
        """Write the self-contained HTML report into ``out_dir``; returns its path. ``pdf``: also
        ``report-RUN.pdf`` beside it, paginated for ``paper`` ("a4" or "letter", rig.report_pdf)."""
        from goniorig.outputs import report  # deferred: would load colour, corner, …

        if paper not in ("a4", "letter"):
            raise ParameterError("paper", f": '{paper}' is not a paper size; use a4 or letter")
        check_destination(out_dir, folder=True)  # before the fits, not after them
        snap = snapshot or self.snapshot()  # the one read of the store; its flux computed once
        if not snap.points:
            raise DataError(f"run {self.run_id} has no measured points")
        rf = snap.flux()
        if not rf.complete:
            raise DataError(f"{rf.null_reason}; a report is made of a complete run")
        if rf.distribution is None:
            raise DataError(f"run {self.run_id}: not every grid point is good; the report needs the whole grid")
        # what `rig fit` reports, on the same (calibrated) readings
        fitted = _fit(snap, "auto", False, False, False, False, seed, max_steps, None)
        doc = report.document(snap.data, rf, fitted, snap.colour(), height_m=height_m)
        path = report.write_html(doc, out_dir, self.run_id)
        if pdf:
            from goniorig.outputs.report_print import print_pdf  # deferred: would load matplotlib

            self.pdf_engine = print_pdf(doc, path.with_suffix(".pdf"), paper, f"goniorig report {self.run_id}")
        self.report_document = doc
        return path

    def write_files(self, out_dir: str | Path) -> list[str]:
        """The run's IES and LDT files (measured grid) and its HTML report, into ``out_dir``."""

        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        snap = self.snapshot()
        files = []
        for fmt in ("ies", "ldt"):
            name = d / f"{files_mod.file_stem(self.run_id)}.{fmt}"
            self.export(fmt, name, grid=None, snapshot=snap)
            files.append(str(name))
        files.append(str(self.report(d, snapshot=snap)))
        return files


def check_run_id(run_id: str) -> None:
    """UsageError for what cannot be a run id: empty, over 200 characters, or not printable."""
    if not run_id or len(run_id) > 200 or not run_id.isprintable():
        shown = ascii(run_id[:40]) + ("…" if len(run_id) > 40 else "")
        raise UsageError(f"{shown} is not a run id (empty, too long, or not printable); see 'rig runs'")


def resume_command(run_id: str, db: str | Path) -> str:
    """The command that resumes ``run_id`` of ``db``, to paste into a shell: ``--db`` given unless
    the database is the one ``rig`` opens without it here (./rig-runs.sqlite, no ``$RIG_DB``)."""

    cmd = f"rig resume {shlex.quote(run_id)}"
    if "RIG_DB" in os.environ or os.path.abspath(db) != os.path.abspath("rig-runs.sqlite"):
        cmd += f" --db {shlex.quote(os.path.abspath(db))}"
    return cmd


def open_run(
    run_id: str,
    db: str | Path | None = None,
    calibration: str | Path | JSON | None = None,
    store_options: StoreOptions | None = None,
) -> Run:
    """A stored run (DataError if the database or the run does not exist). ``run_id``: the id, a
    prefix only one run's id starts with, or ``"latest"`` (:meth:`rig.store.Store.resolve`). ``calibration``: a
    calibration file (or its mapping) to compute the run's numbers with instead of the one it was
    stored with; the stored rows are not touched. ``store_options``: how the store is held."""
    check_run_id(run_id)
    db = str(db) if db is not None else default_db()
    with open_store(db, create=False, options=store_options) as store:
        run_id = store.resolve(run_id)
        store.run(run_id)
    if calibration is not None and not isinstance(calibration, dict):
        from goniorig.config import load_calibration  # deferred: would load colour, dynamixel_sdk, …

        calibration = load_calibration(calibration)
    return Run(run_id, db, calibration=calibration, store_options=store_options)


def runs(db: str | Path | None = None, store_options: StoreOptions | None = None) -> list[RunStatus]:
    """The summary of every run in the database (its pages checked where the listing reads them)."""
    with open_store(db, create=False, pages="runs", options=store_options) as store:
        return [RunStatus.from_mapping(r) for r in store.listing()]


# ------------------------------------------------------------------------------------------ scanning


def scan_config(
    config: str | Path | None = None,
    *,
    luminaire: str | None = None,
    grid: str | None = None,
    seed: int | None = None,
    sim: bool = False,
    mode: str | None = None,
) -> tuple[RigConfig, JSON]:
    """(RigConfig, its source record): the config file (or the defaults) with the given overrides."""
    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …

    raw: JSON = {}
    if config:
        _, raw = rc.load(config)
    overrides: JSON = {}
    if luminaire is not None:
        from goniorig.scanning.luminaire_spec import parse_luminaire  # deferred: would load colour, numpy, …

        parse_luminaire(luminaire)  # refuse a bad spec before anything else
        overrides["sim.luminaire"] = luminaire
    if grid is not None:
        overrides["scan.grid"] = grid
    if seed is not None:
        overrides["sim.seed"] = seed
    if mode is not None:
        overrides["scan.mode"] = mode
    cfg = rc.from_dict(rc.merge(raw, overrides), str(config) if config else "--grid/--luminaire/--seed/--mode")
    if sim:
        from goniorig.scanning.luminaire_spec import parse_luminaire  # deferred: would load colour, numpy, …

        parse_luminaire(cfg.sim.luminaire)
    return cfg, {"file": str(config) if config else None, "overrides": overrides, "sim": sim}


def dry_run(cfg: RigConfig, sim: bool = False) -> DryRun:
    """The plan's size, travel and duration estimate, and its soft-limit violations (nothing moves);
    ``sim``: the plan of a simulated run (``scan.dark_points`` "auto" reads its dark points there)."""
    from goniorig.scanning.plan import build, fly_estimate, summarize  # deferred: would load colour, dynamixel_sdk, …

    plan = build(cfg, sim)
    s, fly = summarize(plan, cfg), fly_estimate(plan, cfg)
    return DryRun.from_mapping(
        {
            "points": s.points,
            "measure": s.measure,
            "reference": s.reference,
            "dark": s.dark,
            "shadow": s.shadow,
            "travel_deg": s.travel_deg,
            "duration_s": s.duration_s,
            "lower_bound_s": s.lower_bound_s,
            "duration_fly_s": fly.duration_s,  # the same plan on the fly (rig.plan.fly_estimate)
            "fly_bound_s": fly.bound_s,
            "fly_velocity_deg_s": fly.velocity_deg_s,
            "violations": s.violations,
            "grid": cfg.scan.grid,
            "coverage": cfg.scan.coverage,
            **warmup_estimate(cfg),
            "adaptive": adaptive_budget(cfg, s.measure, s.duration_s),
        }
    )


def adaptive_budget(cfg: RigConfig, first_measure: int, first_s: float) -> JSON | None:
    """An adaptive run's first pass, target and budgets, for ``--dry-run`` (None for a uniform plan):
    the rounds depend on what is measured, so only their bounds can be stated beforehand."""
    a = cfg.scan.adaptive
    if not a.enabled:
        return None
    from goniorig.scanning.adaptive import reference_points  # deferred: would load scipy

    ref = reference_points(cfg)
    cap = a.max_points if a.max_points is not None else ref
    per_point = first_s / max(first_measure, 1)
    return {
        "first_pass_points": first_measure,
        "first_pass_s": first_s,
        "reference_grid": a.reference_grid,
        "reference_grid_points": ref,
        "target": (
            f"flux discretisation E ≤ {a.flux_target_rel:g} × Φ"
            if a.flux_target_rel is not None
            else f"the {a.reference_grid} grid's discretisation"
        ),
        "max_points": a.max_points,
        "max_rig_time_s": a.max_rig_time_s,
        "at_most_points": cap,
        "at_most_s": min(cap * per_point, a.max_rig_time_s or math.inf),
    }


def warmup_estimate(cfg: RigConfig) -> JSON:
    """The warm-up gate's share of a scan's time (s of rig time): ``warmup_min_s``, the shortest
    gate (its readings must span ``scan.stabilisation.window_s``, IES LM-79's 30 minutes by default),
    ``warmup_max_s``, its timeout (then the run fails, or goes on unstabilised with ``on_timeout =
    "continue"``); both 0 with the gate off."""
    st = cfg.scan.stabilisation
    if not st.enabled:
        return {"warmup_min_s": 0.0, "warmup_max_s": 0.0, "warmup_on_timeout": None}
    return {"warmup_min_s": st.window_s, "warmup_max_s": st.timeout_s, "warmup_on_timeout": st.on_timeout}


def scan(
    config: str | Path | None = None,
    *,
    sim: bool = False,
    luminaire: str | None = None,
    grid: str | None = None,
    seed: int | None = None,
    mode: str | None = None,
    db: str | Path | None = None,
    cfg: RigConfig | None = None,
    display: Display | None = None,
    interrupts: Interrupts | None = None,
    store_options: StoreOptions | None = None,
    source: JSON | None = None,
) -> Run:
    """Scan the luminaire (real devices, or the simulated rig with ``sim=True``) and return the run.

    ``cfg`` (a :class:`goniorig.config.RigConfig`) replaces ``config`` and the overrides, with
    ``source`` the record of where it came from (:func:`scan_config` returns both; stored with the
    run). A fault raises :class:`goniorig.scanning.engine.ScanFailed` (its ``run_id`` names the stored,
    resumable run). The config is validated and the plan built once.
    """
    from goniorig.scanning.runner import execute, plan_or_refuse  # deferred: would load colour, corner, …

    if cfg is None:
        cfg, source = scan_config(config, luminaire=luminaire, grid=grid, seed=seed, sim=sim, mode=mode)
    elif source is None:
        source = {"file": None, "overrides": {}, "sim": sim}
    plan = plan_or_refuse(cfg, sim=sim)  # before the store is touched
    db = str(db) if db is not None else default_db()
    with open_store(db, options=store_options) as store:
        result = execute(store, None, cfg, sim, display=display, interrupts=interrupts, source=source, plan=plan)
    return Run(result.run_id, db, result.outcome, result.injected, result.driver_retries, store_options=store_options)


def resume(
    run_id: str,
    *,
    config: str | Path | None = None,
    db: str | Path | None = None,
    display: Display | None = None,
    store_options: StoreOptions | None = None,
) -> Run:
    """Measure the points an interrupted or failed run is missing (its config must not have changed).
    ``run_id`` as for :func:`open_run`: the id, a unique prefix, or ``"latest"``."""
    from goniorig.scanning.runner import execute, resume_config  # deferred: would load colour, corner, …

    check_run_id(run_id)
    db = str(db) if db is not None else default_db()
    with open_store(db, create=False, options=store_options) as store:
        run_id = store.resolve(run_id)
        cfg, sim = resume_config(store, run_id, str(config) if config else None)
        result = execute(store, run_id, cfg, sim, display=display)
    return Run(result.run_id, db, result.outcome, result.injected, result.driver_retries, store_options=store_options)
