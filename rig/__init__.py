"""goniorig: photometric rig controller, photometry core and file formats.

The Python API (:mod:`goniorig.api`) is available from the package itself::

    import goniorig
    run = goniorig.scan(sim=True, grid="30x10", db="runs.sqlite")
    print(run.flux().flux_lm)

Its names are imported when first used, so that ``import goniorig`` stays light.
"""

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


def __getattr__(name: str):
    if name in __all__:
        from goniorig import api

        return getattr(api, name)
    raise AttributeError(f"module 'goniorig' has no attribute {name!r}")
