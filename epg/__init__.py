"""epg, the product's face: the ``epg`` command line composed from each package's commands."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("epg")
except PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0+unknown"
