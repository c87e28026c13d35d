"""The stage timer of benchmarks, :class:`kernels.pipeline.StageClock` (defined there).

Kept importable from here for warp_kernels.py's import line (its device part, being split into
kernels/warp/ by another change): import it from kernels.pipeline.
"""
from .pipeline import StageClock  # noqa: F401
