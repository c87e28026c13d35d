"""The subcommands of ``swg``, one module each; explorer.cli parses the command line and dispatches.

Every module has ``add_parser(subparsers)``, which registers its subcommands (in the order of
``swg --help``) with ``set_defaults(handler=...)``; ``handler(args) -> int`` is the exit code, and bad
input raises explorer.errors.UsageError or a StudyError (one line, exit 2).

* check: every clearance metric of one design (table, JSON, curve CSV)
* run: a study file's grid into its HDF5 store (explorer.runner)
* info: what a study store or a swg mc file holds
* query: ``swg query`` and ``swg pareto`` over a study store
* plot: the figures (explorer.plots)
* mc: the tolerance Monte Carlo (explorer.montecarlo; its file: explorer.mcstore)

Shared by several: options (design, cluster and objective options), common (output files, a study
store opened for a query, number formatting).
"""
