"""The REST service (issue 14): FastAPI over :func:`monitor.classifier.classify_window`, the same path as
``epg classify``; native routes under ``/v1``, the Open Inference Protocol (KServe v2) under ``/v2``."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("epg")  # the distribution's, as ``epg --version`` says (service may not import epg)
except PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0+unknown"
