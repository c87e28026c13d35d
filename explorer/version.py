"""The explorer's version (one definition; the package, the files it writes and the cluster's
version check read it)."""
__version__ = "0.1.0"
