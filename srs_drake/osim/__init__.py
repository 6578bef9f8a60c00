"""OpenSim models without OpenSim: read ``.osim`` files and build Drake models from them."""

from srs_drake.osim.drake_model import BuildOptions, build_spec
from srs_drake.osim.reader import OsimImportError, read_osim

__all__ = ["BuildOptions", "OsimImportError", "build_spec", "read_osim"]
