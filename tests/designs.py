"""Seeded random valid designs shared by the tests and benchmarks/check_device.py (no shapely here)."""
from __future__ import annotations

import math

import numpy as np

from kernels import model as M


MODEL_KEYS = ("kinematics", "cam", "cam_offset")   # one per batch (kernels.model.MODEL_FIELDS)


def random_designs(seed, count, kinematics="exact", cam="cosine", cam_offset=0.0):
    """Valid random designs (dicts for the brute force, Designs for the product), mostly near the
    feasible region, some interfering deeply; both wave-generator kinds (cosine cam, with n = 4).

    kinematics ("exact", the Design's default, or "first-order"), cam ("cosine" or "ellipse") and
    cam_offset [mm] (ellipse only) are the same for every design drawn (one model per batch); each dict
    carries them under the same keys as the Design (tests/polygon_reference.placement reads them).
    They draw nothing from the generator: for a seed the gears, w0 and harmonics are those of the
    default model, except where a design is valid under one model only (then the next draw is used)."""
    M.check_kinematics(M.Design(z_flex=20, z_circ=22, module=1.0, kinematics=kinematics, cam=cam,
                                cam_offset=cam_offset))      # a model no design can have: say so now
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
        des.update(kinematics=kinematics, cam=cam, cam_offset=float(cam_offset))
        d = to_design(des)
        try:
            M.validate(d)
        except M.InputError:
            continue
        out.append((des, d))
    return out


def mixed_symmetry_batch(seed=77, count=30, asymmetric=10):
    """One batch of ``count`` seeded designs (all mirror-symmetric: cosine terms only) and, after them,
    the first ``asymmetric`` of them again with a sine term (no mirror symmetry); for the tests of the
    half sweep against the whole."""
    designs = [d for _, d in random_designs(seed, count)]
    designs += [d.with_(harmonics=tuple(d.harmonics) + ((2, 0.0, 0.02 * float(d.module)),))
                for d in designs[:asymmetric]]
    batch = M.stack_designs(designs)
    assert M.symmetric_flags(batch, len(designs)).sum() == count
    return batch


def to_design(des):
    """The kernels.model.Design of a design dict (the brute force's keys, MODEL_KEYS included; a
    "cs_shift" pair becomes cs_shift_x, cs_shift_y)."""
    kw = {k: v for k, v in des.items() if k not in ("harmonics", "cs_shift")}
    if "cs_shift" in des:
        kw["cs_shift_x"], kw["cs_shift_y"] = (float(v) for v in des["cs_shift"])
    return M.Design(**kw, harmonics=tuple(des.get("harmonics", ())))


def shared_motion_batch(kinematics="exact"):
    """A batch whose designs share motions (kernels.pipeline.motions; reference.Clearance.motions), for
    the tests of the shared kinematics: five groups of the same 4 × 4 grid of profile shifts (200/202,
    m 0.2), in this order: w0 = 0.2 mm; w0 = 0.22 mm; w0 = 0.2 mm with a harmonic (4, 0.004 mm, 0);
    w0 = 0.2 mm centred at ψ_centre = 0.3 rad; w0 = 0.2 mm with its circular spline turned by 2e-4 rad
    and moved by (3, −2) µm. The last group shares the first one's motion (the shift comes after the
    placement), so the 80 designs have 4 motions; the motion varies slowest."""
    base = dict(z_flex=200, z_circ=202, module=0.2, w0=0.2, kinematics=kinematics)
    groups = [{}, dict(w0=0.22), dict(harmonics=((4, 0.004, 0.0),)), dict(psi_centre=0.3),
              dict(cs_turn=2e-4, cs_shift_x=0.003, cs_shift_y=-0.002)]
    designs = [M.Design(**{**base, **extra}, x_flex=float(xr), x_circ=float(xg))
               for extra in groups for xr in np.linspace(0.2, 1.0, 4) for xg in np.linspace(0.4, 1.4, 4)]
    return M.stack_designs(designs)


def perturbed_gears(seed, kinematics="exact", n=3):
    """(design, errors): ``n`` gears 40/42 (m 0.5) as made, every field a tolerance moves perturbed
    (profile shifts, w0, two harmonics, both thermal scales), with their circular spline errors
    (kernels.teeth.CircularSplineErrors: eccentricity and 42 pitch errors, each ≈ 3 µm)."""
    from kernels import teeth as T
    rng = np.random.default_rng(seed)
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3 + 0.01 * rng.standard_normal(n),
                 x_circ=0.8 + 0.01 * rng.standard_normal(n), w0=0.5 + 0.002 * rng.standard_normal(n),
                 harmonics=((1, 0.003 * rng.standard_normal(n), 0.003 * rng.standard_normal(n)),
                            (3, 0.002 * rng.standard_normal(n), 0.001 * rng.standard_normal(n))),
                 scale_flex=1 + 2e-4 * rng.standard_normal(n), scale_circ=1 + 2e-4 * rng.standard_normal(n),
                 kinematics=kinematics)
    M.validate(d)
    err = T.CircularSplineErrors(0.003 * rng.standard_normal(n), 0.003 * rng.standard_normal(n),
                                 0.003 * rng.standard_normal((n, 42)))
    return d, err


def two_eccentric_gears(seed):
    """The engagement rows (2 × 84) of two 40/42 gears with eccentric circular splines and pitch
    errors (kernels.teeth), and their options (each gear one group, 121 ψ)."""
    from kernels import reference as R
    from kernels import teeth as T
    rng = np.random.default_rng(seed)
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3 + 0.01 * rng.standard_normal(2),
                 x_circ=0.5 + 0.01 * rng.standard_normal(2), w0=0.5 + 0.002 * rng.standard_normal(2))
    err = T.CircularSplineErrors(0.003 * rng.standard_normal(2), 0.003 * rng.standard_normal(2),
                                 0.003 * rng.standard_normal((2, 42)))
    return T.engagement_rows(d, err), T.gear_options(d, R.Options(psi_samples=121))


def overlapping_states(designs, count, seed, per_design):
    """(Clearance, ψ (1, 1), candidate gap) at states where the bodies overlap: ``per_design`` ψ drawn
    (seed ``seed``) over each design's cycle in turn, until ``count`` are found."""
    from kernels import reference as R
    rng = np.random.default_rng(seed)
    out = []
    for d in designs:
        cl = R.Clearance(d)
        for p in rng.uniform(-cl.period / 2, cl.period / 2, per_design):
            psi = np.array([[p]])
            _, _, gc = cl.sweep(psi)
            if gc[0, 0] < 0.0:
                out.append((cl, psi, gc))
        if len(out) >= count:
            break
    return out[:count]
