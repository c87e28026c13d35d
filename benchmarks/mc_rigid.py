"""The Monte Carlo's engagements bounded by the rigid motion of their circular spline's errors
(kernels.teeth.evaluate_teeth's ``rigid``: an engagement whose minima cannot be its gear's least is
evaluated at its fixed ψ only) against every engagement evaluated (as each gear's group), side by
side in one process, alternating (benchmarks/mc_groups.side_by_side): samples per second and how
many of each reduced key differ. The gear and tolerances of benchmarks/mc_speed.py.

    python benchmarks/mc_rigid.py [--backends warp:cpu] [--precisions float32,float64]
        [--samples 256] [--batch 64] [--psi 361] [--repeat 2]
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))

from kernels import teeth as T               # noqa: E402
from mc_groups import side_by_side           # noqa: E402
from mc_speed import mc_parser               # noqa: E402


def main():
    ap = mc_parser("warp:cpu", 256, 64)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    every = lambda d, e, be, opts: T.evaluate_teeth(d, e, be, opts, rigid=False)
    bounded = lambda d, e, be, opts: T.evaluate_teeth(d, e, be, opts, rigid=True)
    side_by_side(a, (every, bounded), ("every engagement", "rigid bounds"))


if __name__ == "__main__":
    main()
