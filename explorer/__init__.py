"""Everything that organises studies around the clearance kernels: the ``swg`` command line, and
(later) study files, the grid runner, the HDF5 store, queries, Pareto fronts, Monte Carlo and plots."""

__version__ = "0.1.0"
