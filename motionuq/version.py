"""The package's version and the result-file format version it writes (a base module:
importable from every layer, unlike the package root, which reaches up to the API)."""

__version__ = "0.1.0"
RESULT_FORMAT_VERSION = 1
