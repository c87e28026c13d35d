"""The Warp device code of the clearance kernels, by concern (kernels/warp_kernels.py is the host side
and builds it: ``warp_kernels.build(precision)``). One ``@wp.func`` per function of
``kernels/reference.py``, with the same name where the reference has one, so that the two read side by
side. Lengths in mm, angles in rad, as in the reference. The modules, in the order they are built:

    geometry        the structs Geometry and Placement, polar-distance helpers, sd_circ, sd_flex
    placement       wave-generator kinematics: the struct Wave (the launch's wave generators and
                    its placement table), tooth_placement (first-order), exact_placement (exact),
                    placement, sample_placement (shared kinematics), the frame transforms
    distances       candidate points, gap_candidates and the corner clearances h_rg, h_gr
    deep            the deepest-overlap search over the outline pieces, gap
    backlash        the flank side gaps (flank_side_gap)
    minima          metric_at, golden_section; the structs Best3 (insert3) and Sample
                    (sample_values); ψ as reported
    sweep           sweep_kernel, sweep_min_kernel, sweep_tips_kernel
    evaluate        placement_table_kernel, evaluate_deep_kernel, evaluate_ceiling_kernel, evaluate_overlap_kernel,
                    evaluate_low_kernel, evaluate_skip_kernel, evaluate_odd_kernel (deep_sample),
                    evaluate_group_kernel, evaluate_refine_kernel, evaluate_finish_kernel
    evaluate_sweep  evaluate_sweep_kernel
    rows            expand_rows_kernel (a batch of one gear's engagements expanded on the device)

Per precision. The code is built once per scalar type ``real`` (wp.float32 or wp.float64): each
module's ``make(wp, real, ns)`` first binds what it uses from ``ns`` (the namespace of the modules
before it) to local names, so that Warp resolves them as closure variables of the functions it then
defines (closures over ``real``; every literal cast to it), and returns its locals; :func:`make` chains
them into one namespace. Nothing here imports Warp: the caller passes the module ``wp``.

Each kernel is a Warp module of its own (module="unique"), forward only (no adjoints, which would
double the generated code): the small sweep kernels then compile without the evaluation kernels, and a
kernel cache built ahead of time (benchmarks/aot_build.py) matches whatever a process builds.
"""
import math
import types

from . import backlash, deep, distances, evaluate, evaluate_sweep, geometry, minima, placement, rows, sweep

MODULES = (geometry, placement, distances, deep, backlash, minima, sweep, evaluate, evaluate_sweep, rows)


def scalars(real) -> dict:
    """The scalar constants of the device code in the type ``real``, made on the host and captured by
    the functions (a literal inside a Warp function is a float32 constant even in the float64 build)."""
    return dict(ZERO=real(0.0), ONE=real(1.0), TWO=real(2.0), FOUR=real(4.0), HALF=real(0.5),
                PI=real(math.pi), TWO_PI=real(2.0 * math.pi), INF=real(math.inf), TINY=real(1e-12))


def make(wp, real, eval_registers=None) -> types.SimpleNamespace:
    """Every struct, ``wp.func`` and kernel of the modules built for ``real``, in one namespace with
    ``wp``, ``real``, the scalar constants and EVAL_REGISTERS (``eval_registers``: the register cap of
    the CUDA evaluation kernels; None: the compiler's choice; CPU builds ignore it)."""
    ns = types.SimpleNamespace(wp=wp, real=real, EVAL_REGISTERS=eval_registers, **scalars(real))
    for module in MODULES:
        made = module.make(wp, real, ns)
        ns.__dict__.update({k: v for k, v in made.items() if not k.startswith("_") and k != "ns"})
    return ns
