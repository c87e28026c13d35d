"""Tolerance Monte Carlo samples per second of each backend and precision (each sample: every tooth of a
200/202-tooth gear over a whole turn, i.e. Z_G · n_w = 404 engagements of ``--psi`` samples with
their refinement), against the NumPy reference run in the same process.

    python benchmarks/mc_speed.py [--backends warp:cpu,opencl] [--samples 64] [--psi 361] [--batch 64]

``--batch 0`` (the default): each backend's own (explorer.montecarlo.batch_size: 2048 samples a call
on a GPU, 64 on a CPU).

The gear: Z 200/202, m = 0.2 mm, α0 = 20°, ξ_R = 0.3, ξ_G = 0.75, w0 = 0.2 mm, every tolerance of
explorer.montecarlo active (studies/tolerance-mc.toml's values). NumPy runs ``--numpy-samples``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from explorer import montecarlo as MC  # noqa: E402
from kernels import model as M  # noqa: E402
from kernels import reference as R  # noqa: E402
from kernels.backends import BackendError, get_backend  # noqa: E402

TOLERANCES = {
    "x_flex": {"dist": "normal", "sigma": 0.005}, "x_circ": {"dist": "normal", "sigma": 0.005},
    "w0_um": {"dist": "normal", "sigma": 2.0}, "wg_eccentricity_um": {"dist": "normal", "sigma": 3.0},
    "wg_harmonic3_um": {"dist": "uniform", "half_width": 2.0},
    "wg_harmonic4_um": {"dist": "uniform", "half_width": 2.0},
    "cs_eccentricity_um": {"dist": "normal", "sigma": 5.0}, "cs_pitch_um": {"dist": "normal", "sigma": 2.0},
    "temperature_K": {"dist": "uniform", "half_width": 30.0},
}


NOMINAL = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.75, w0=0.2)   # the benchmark gear


def mc_parser(backends: str, samples: int, batch: int) -> argparse.ArgumentParser:
    """The arguments the Monte Carlo benchmarks share, with their defaults."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--backends", default=backends)
    ap.add_argument("--precisions", default="float32,float64")
    ap.add_argument("--samples", type=int, default=samples)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--batch", type=int, default=batch, help="samples per backend call (0: the backend's)")
    return ap


def each_backend(specs: str, precisions: str):
    """Every backend of the comma lists ``specs`` × ``precisions`` that starts (a line for each that
    does not)."""
    for spec in specs.split(","):
        for prec in precisions.split(","):
            try:
                yield get_backend(spec, prec)
            except BackendError as e:
                print(f"{spec} {prec}: skipped: {e}")


def main():
    ap = mc_parser("warp:cpu,opencl", 64, 0)
    ap.add_argument("--numpy-samples", type=int, default=2)
    a = ap.parse_args()
    nominal = NOMINAL
    M.validate(nominal)
    settings = MC.parse_settings({"samples": a.samples, **({"batch": a.batch} if a.batch else {}), "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    points = 202 * 2 * a.psi
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"NumPy {np.__version__}; {points} engagement·ψ points per sample ({a.psi} ψ per lobe), batch {a.batch or 'per backend'}")
    t = time.perf_counter()
    ref = MC.evaluate_rows("mc", nominal, settings, 0, a.numpy_samples, None, opts)
    t_np = (time.perf_counter() - t) / a.numpy_samples
    print(f"{'backend':<34}{'batch':>6}{'samples/s':>12}{'points/s':>12}{'×NumPy':>9}{'max |Δ min gap| µm':>20}")
    print(f"{'numpy (reference), float64':<34}{MC.batch_size(settings, None):>6}{1 / t_np:>12.3g}{points / t_np:>12.3g}{1.0:>9.1f}{'':>20}")
    for be in each_backend(a.backends, a.precisions):
        size = MC.batch_size(settings, be)
        MC.evaluate_rows("mc", nominal, settings, 0, min(size, a.samples), be, opts)   # warm-up
        t = time.perf_counter()
        out = MC.evaluate_rows("mc", nominal, settings, 0, a.samples, be, opts)
        dt = (time.perf_counter() - t) / a.samples
        err = float(np.max(np.abs(out["min_gap"][:a.numpy_samples] - ref["min_gap"]))) * 1000
        print(f"{be.describe():<34}{size:>6}{1 / dt:>12.3g}{points / dt:>12.3g}{t_np / dt:>9.1f}{err:>20.2e}",
              flush=True)


if __name__ == "__main__":
    main()
