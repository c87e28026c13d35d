"""Everything that computes clearance: the model (inputs, rules, geometry), the float64 NumPy
reference, and (later) the Warp and OpenCL kernels behind one backend interface.

Importing this package imports NumPy only; kernel frameworks are imported when a backend asks for them.
"""
from .model import MODEL_VERSION, Design, InputError, validate  # noqa: F401

__all__ = ["MODEL_VERSION", "Design", "InputError", "validate"]
