"""Everything that organises studies around the clearance kernels: the ``swg`` command line, study
files, the chunked grid runner and its HDF5 store, queries, Pareto fronts and plots.

``explorer.open(path)`` gives a lazy results object over a study's HDF5 file
(:class:`explorer.results.Results`)."""

from .version import __version__  # noqa: F401


def open(path):  # noqa: A001 - the public name of the API
    """A lazy results object over the study file at ``path`` (see explorer.results)."""
    from .results import open as _open
    return _open(path)
