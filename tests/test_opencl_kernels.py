"""The OpenCL kernel (kernels/clearance.cl via kernels/opencl_kernels.py) against the float64 NumPy
reference: h_RG, h_GR and the candidate gap gap_c of ``Clearance.sweep`` on random valid designs,
all designs of a run in one launch, in float64 and float32."""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from kernels import model as M
from kernels import reference as R

cl = pytest.importorskip("pyopencl")

from kernels import opencl_kernels as K  # noqa: E402

UM = 1000.0
TOL64 = 1e-3 / UM      # 1e-3 µm
TOL32 = 0.02 / UM      # 0.02 µm: met for pitch radii below 128 mm
TOL32_LARGE = 0.025 / UM   # r_R ≥ 128 mm: ≈ 1.6 float32 ulps of the radius (measured 0.021 µm), of
                           # which 0.013 µm is only the rounding of the inputs to float32


def _device():
    try:
        found = K.devices()
    except Exception as exc:  # no ICD loader, broken platform
        pytest.skip(f"no OpenCL platform: {exc}")
    if not found:
        pytest.skip("no OpenCL device")
    return found[0]


def random_designs(seed, count):
    """Valid random designs, as tests/test_reference.py::random_designs makes them (copied): mostly near
    the feasible region, some interfering deeply; a n = 4 harmonic on some, a neutral radius on some."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        zr = int(rng.integers(20, 320))
        m = float(rng.choice([0.1, 0.2, 0.25, 0.5, 1.0]))
        xr = float(rng.uniform(-0.4, 1.6))
        des = dict(z_flex=zr, z_circ=zr + 2, module=m, waves=2,
                   pressure_angle=math.radians(float(rng.choice([20.0, 20.0, 25.0, 30.0]))),
                   x_flex=xr, x_circ=float(xr + rng.uniform(-0.3, 1.0)),
                   w0=float(rng.uniform(0.6, 1.5)) * m,
                   ha_flex=float(rng.uniform(0.8, 1.0)), ha_circ=float(rng.uniform(0.8, 1.0)),
                   c_flex=float(rng.uniform(0.15, 0.35)), c_circ=float(rng.uniform(0.15, 0.35)))
        if rng.random() < 0.3:
            des["harmonics"] = [(4, float(rng.uniform(-0.08, 0.08)) * m, 0.0)]
        if rng.random() < 0.2:
            des["neutral_radius"] = m * zr / 2 - float(rng.uniform(0.5, 2.0)) * m
        d = to_design(des)
        try:
            M.validate(d)
        except M.InputError:
            continue
        out.append((des, d))
    return out


def to_design(des):
    kw = {k: v for k, v in des.items() if k != "harmonics"}
    return M.Design(**kw, harmonics=tuple(des.get("harmonics", ())))


N_DESIGNS = 2000
N_PSI = 40


@pytest.fixture(scope="module")
def case():
    device = _device()
    designs = [d for _, d in random_designs(4242, N_DESIGNS)]
    batch = K.stack_designs(designs)
    psi = np.random.default_rng(7).uniform(-math.pi / 2, math.pi / 2, (len(designs), N_PSI))
    psi[:, 0] = 0.0                       # the major axis
    psi[:, 1] = math.pi / 2               # the minor axis
    ref = R.Clearance(batch).sweep(psi)
    return device, designs, batch, psi, ref


def test_the_random_set_has_both_regimes_and_both_wave_generators(case):
    _, designs, _, _, ref = case
    assert sum(bool(d.harmonics) for d in designs) > 0.2 * len(designs)
    assert sum(d.neutral_radius is not None for d in designs) > 0.1 * len(designs)
    gap = ref[2]
    assert np.all(np.isfinite(gap))
    assert (gap < 0).any() and (gap > 0).any()


def test_batch_equals_single_designs_in_the_reference(case):
    """stack_designs (merged harmonics, filled-in neutral radius) changes no design's values."""
    _, designs, batch, psi, ref = case
    for i in range(0, len(designs), 97):
        one = R.Clearance(designs[i]).sweep(psi[i:i + 1])
        for a, b in zip(one, ref):
            np.testing.assert_allclose(a[0], b[i], rtol=0, atol=1e-12)


@pytest.mark.parametrize("precision, tol", [("float64", TOL64), ("float32", TOL32)])
def test_kernel_matches_reference(case, precision, tol):
    device, designs, batch, psi, ref = case
    if precision == "float64" and not K.has_fp64(device):
        pytest.skip("device without cl_khr_fp64")
    out = K.sweep(batch, psi, device=device, precision=precision)
    r_r = (np.asarray(batch.module) * np.asarray(batch.z_flex) / 2)[:, None]
    limit = tol if precision == "float64" else np.where(r_r < 128.0, TOL32, TOL32_LARGE)
    worst = []
    for name, a, b in zip(("h_rg", "h_gr", "gap_c"), out, ref):
        assert a.shape == b.shape == psi.shape
        err = np.abs(a - b)
        i, j = np.unravel_index(np.argmax(err), err.shape)
        small = err[(r_r < 128.0)[:, 0]].max()
        worst.append(f"{name} {err.max() * UM:.3g} µm (r_R = {float(r_r[i, 0]):g} mm; "
                     f"{small * UM:.3g} µm for r_R < 128 mm)")
        bad = err > limit
        assert not bad.any(), (precision, name, err.max() * UM, i, psi[i, j])
    print(f"\n{precision} max |kernel − reference| over {psi.size} points: " + "; ".join(worst),
          file=sys.stderr)


def test_shared_psi_row_and_single_design():
    """psi of shape (k,) is used for every design; a plain single Design works."""
    device = _device()
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    psi = np.linspace(-math.pi / 2, math.pi / 2, 181)
    ref = R.Clearance(d).sweep(psi[None, :])
    prec = "float64" if K.has_fp64(device) else "float32"
    out = K.sweep(d, psi, device=device, precision=prec)
    for a, b in zip(out, ref):
        assert a.shape == (1, 181)
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL64 if prec == "float64" else TOL32)


def test_float64_on_a_device_without_fp64_is_a_clear_error(monkeypatch):
    device = _device()
    monkeypatch.setattr(K, "has_fp64", lambda dev: False)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
    with pytest.raises(RuntimeError, match="float64"):
        K.sweep(d, np.zeros(3), device=device, precision="float64")


def test_importing_the_module_does_not_import_pyopencl():
    import subprocess
    code = ("import sys; import kernels.opencl_kernels; "
            "sys.exit(1 if 'pyopencl' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_pocl_cache_dir_is_set():
    import os
    _device()
    d = M.Design(z_flex=100, z_circ=102, module=0.5, w0=0.5)
    K.sweep(d, np.zeros(2), precision="float32")
    assert os.environ.get("POCL_CACHE_DIR")
