"""An independent brute-force exact kinematics (MODEL.md §2.1) for the tests: the deformed neutral curve
sampled densely, its length by periodic trapezoid sums and its cumulative arc length by Simpson's rule on
the samples (scipy.integrate), tangents and normals by finite differences of the curve, the length
constants (c, b_c, δ) by Brent's method on the sampled length, and the material point s = r_m ψ found by
interpolating the cumulative length, then Newton.

Nothing here imports ``kernels``; a wave generator is a plain dict: cam ("cosine" or "ellipse"), waves,
w0 [mm], r_m [mm], cam_offset [mm] (ellipse only) and harmonics [(k, a_k, b_k)] [mm] added to the nominal
curve's polar radius. Coordinates: x along the major axis, angles counter-clockwise from it (a rotation of
MODEL.md's frame, which changes no angle difference).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import cumulative_simpson
from scipy.optimize import brentq

N = 1 << 18          # samples of the curve over its parameter's full turn
H_FD = 1e-3          # step [rad of the parameter] of the finite differences of the curve function
TWO_PI = 2.0 * math.pi


def _wrap(a):
    return (a + math.pi) % TWO_PI - math.pi


def _fd(f, u, h=H_FD):
    """dP/du of a curve function f(u) -> (x, y) by the five-point central difference."""
    xp, yp = f(u + h)
    xm, ym = f(u - h)
    xp2, yp2 = f(u + 2 * h)
    xm2, ym2 = f(u - 2 * h)
    return ((8 * (xp - xm) - (xp2 - xm2)) / (12 * h), (8 * (yp - ym) - (yp2 - ym2)) / (12 * h))


def _fd_sampled(v, h):
    """Derivative of periodic samples v (uniform step h) by the five-point central difference."""
    return (8 * (np.roll(v, -1) - np.roll(v, 1)) - (np.roll(v, -2) - np.roll(v, 2))) / (12 * h)


class Brute:
    """Brute-force exact kinematics of one wave generator (see the module docstring)."""

    def __init__(self, des):
        self.cam = des.get("cam", "cosine")
        self.n_w = int(des["waves"])
        self.w0 = float(des["w0"])
        self.r_m = float(des["r_m"])
        self.t = float(des.get("cam_offset", 0.0))
        self.harm = [(int(k), float(a), float(b)) for k, a, b in des.get("harmonics", ())]
        self.polar = self.cam == "cosine" or bool(self.harm)
        self.h = TWO_PI / N
        self.u = self.h * np.arange(N)
        target = TWO_PI * self.r_m
        self.c = self.b = math.nan
        self.delta = 0.0
        if self.cam == "ellipse":
            self.a = self.r_m + self.w0 - self.t
            # the offset ellipse's sampled length; b by Brent's method on it
            self.b = brentq(lambda b: self._sampled_length(*self._offset_samples(b)) - target,
                            0.5 * self.a, self.a, xtol=1e-14, rtol=1e-15)
        else:
            self.a = math.nan
            c0 = -self.n_w**2 * self.w0**2 / (4 * self.r_m)
            cn = np.cos(self.n_w * self.u)

            def length_c(c):
                rho = self.r_m + c + (self.w0 - c) * cn
                return self._sampled_length(rho * np.cos(self.u), rho * np.sin(self.u)) - target

            self.c = brentq(length_c, 4 * c0 - 1e-12, 0.0, xtol=1e-15, rtol=1e-15) if self.w0 else 0.0
        if self.harm:
            rho0 = self._rho0(self.u)                            # nominal polar radius, φ grid
            hh = self._h(self.u)
            cu, su = np.cos(self.u), np.sin(self.u)

            def length_d(d):
                rho = rho0 + hh + d
                return self._sampled_length(rho * cu, rho * su) - target

            span = 0.1 * self.r_m
            self.delta = brentq(length_d, -span, span, xtol=1e-15, rtol=1e-15)
        # the cumulative arc length on the samples (Simpson), closed at u = 2π
        x, y = self.point(self.u)
        speed = np.hypot(_fd_sampled(x, self.h), _fd_sampled(y, self.h))
        self.length = self.h * speed.sum()
        self.s_table = cumulative_simpson(np.append(speed, speed[0]), dx=self.h, initial=0.0)
        self.u_table = np.append(self.u, TWO_PI)

    # ---------------------------------------------------------------- the curve
    def _sampled_length(self, x, y):
        return self.h * np.hypot(_fd_sampled(x, self.h), _fd_sampled(y, self.h)).sum()

    def _offset_samples(self, b):
        """Offset ellipse sampled on the parameter grid, its normal from the sampled ellipse."""
        ex, ey = self.a * np.cos(self.u), b * np.sin(self.u)
        tx, ty = _fd_sampled(ex, self.h), _fd_sampled(ey, self.h)
        nrm = np.hypot(tx, ty)
        return ex + self.t * ty / nrm, ey - self.t * tx / nrm

    def _ellipse_offset(self, u):
        """The offset ellipse at parameter u: ellipse point + t × outward unit normal (from f.d.)."""
        f = lambda v: (self.a * np.cos(v), self.b * np.sin(v))
        ex, ey = f(u)
        tx, ty = _fd(f, u)
        nrm = np.hypot(tx, ty)
        return ex + self.t * ty / nrm, ey - self.t * tx / nrm

    def _h(self, phi):
        return sum(a * np.cos(k * phi) + b * np.sin(k * phi) for k, a, b in self.harm) + 0.0 * phi

    def _rho0(self, phi):
        """Nominal polar radius at polar angle φ: cosine formula, or the offset ellipse's point whose
        polar angle is φ (its parameter interpolated from a table of polar angles, then Newton with a
        finite-difference derivative)."""
        phi = np.asarray(phi, dtype=float)
        if self.cam == "cosine":
            return self.r_m + self.c + (self.w0 - self.c) * np.cos(self.n_w * phi)
        if not hasattr(self, "_ptab"):
            px, py = self._ellipse_offset(self.u)
            self._ptab = np.append(np.unwrap(np.arctan2(py, px)), TWO_PI)
        q = np.mod(phi, TWO_PI)
        u = np.interp(q, self._ptab, self.u_grid_closed())

        def ang(v):
            px, py = self._ellipse_offset(v)
            return v + _wrap(np.arctan2(py, px) - v)

        for _ in range(4):
            d = (ang(u + 1e-6) - ang(u - 1e-6)) / 2e-6
            u = u - (ang(u) - q) / d
        return np.hypot(*self._ellipse_offset(u))

    def u_grid_closed(self):
        return np.append(self.u, TWO_PI)

    def point(self, u):
        """The neutral curve's point (x, y) [mm] at parameter u (polar angle for a polar curve)."""
        u = np.asarray(u, dtype=float)
        if not self.polar:
            return self._ellipse_offset(u)
        rho = self._rho0(u) + self._h(u) + self.delta
        return rho * np.cos(u), rho * np.sin(u)

    def speed(self, u):
        return np.hypot(*_fd(self.point, u))

    # ---------------------------------------------------------------- the material point
    def arc_parameter(self, psi):
        """The curve parameter where the arc length from u = 0 is r_m ψ (ψ reduced to one turn)."""
        psi = np.asarray(psi, dtype=float)
        turns = np.floor(psi / TWO_PI)
        s = self.r_m * (psi - TWO_PI * turns) * self.length / (TWO_PI * self.r_m)
        u = np.interp(s, self.s_table, self.u_table)
        for _ in range(3):
            i = np.clip(np.searchsorted(self.u_table, u) - 1, 0, N - 1)
            u0 = self.u_table[i]
            mid = 0.5 * (u0 + u)
            s_u = self.s_table[i] + (u - u0) / 6 * (self.speed(u0) + 4 * self.speed(mid) + self.speed(u))
            u = u - (s_u - s) / self.speed(u)
        return u + TWO_PI * turns

    def placement_terms(self, psi):
        """(ρ − r_m [mm], φ_P − ψ [rad], φ_N − ψ [rad]) at the material points ψ."""
        psi = np.asarray(psi, dtype=float)
        u = self.arc_parameter(psi)
        x, y = self.point(u)
        tx, ty = _fd(self.point, u)
        return (np.hypot(x, y) - self.r_m, _wrap(np.arctan2(y, x) - psi),
                _wrap(np.arctan2(-tx, ty) - psi))
