"""goniorig: photometric rig controller, photometry core and file formats."""

__version__ = "0.1.0"
