"""goniorig: photometric rig controller, photometry core and file formats.

The Python API (:mod:`goniorig.api`) is available from the package itself::

    import goniorig
    run = goniorig.scan(sim=True, grid="30x10", db="runs.sqlite")
    print(run.flux().flux_lm)

Its names are imported when first used, so that ``import goniorig`` stays light.
"""

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = [
    "FitOutcome",
    "PhotometricFile",
    "Run",
    "convert",
    "dry_run",
    "open_run",
    "open_store",
    "read_file",
    "resume",
    "runs",
    "scan",
    "scan_config",
]

if TYPE_CHECKING:  # a type checker sees the API's own types; at run time they load on first use
    from goniorig.api import (
        FitOutcome,
        PhotometricFile,
        Run,
        convert,
        dry_run,
        open_run,
        open_store,
        read_file,
        resume,
        runs,
        scan,
        scan_config,
    )


def __getattr__(name: str) -> Any:
    if name in __all__:
        from goniorig import api  # deferred: would load colour, corner, …

        return getattr(api, name)
    raise AttributeError(f"module 'goniorig' has no attribute {name!r}")
