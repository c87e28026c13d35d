"""Design constraints beyond clearance (issue 18): limits on the tooth-strength metrics of
:mod:`kernels.strength` that make a design infeasible rather than moving it.

Units as the user gives them: tip land and root thickness in units of the module m, rim strain
dimensionless (0.002 = 0.2 %), rim stress in MPa. A limit left None is not checked.

Examples
--------
>>> import numpy as np
>>> c = Constraints(min_tip_land_m=0.25)
>>> ok, why = c.check(0.2, {"tip_land_flex": np.array([0.06, 0.04]), "tip_land_circ": np.array([0.1, 0.1])})
>>> ok.tolist(), why
([True, False], [[], ['flexspline tip land 0.2 m < 0.25 m']])
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import UsageError


def check_rim_inputs(t, e, names, fail) -> None:
    """The rim's inputs, each where given: thickness ``t`` [mm] and Young's modulus ``e`` [GPa] > 0,
    the modulus only with a thickness (the strain it multiplies). ``names``: (the thickness's, the
    modulus's) as the caller's user writes them (CLI options or study keys); ``fail(name, message)``:
    the exception to raise (explorer.errors.UsageError, explorer.schema.StudyError)."""
    if t is not None and not t > 0:
        raise fail(names[0], f"must be > 0 mm (got {t:g})")
    if e is not None and not e > 0:
        raise fail(names[1], f"must be > 0 GPa (got {e:g})")
    if e is not None and t is None:
        raise fail(names[1], f"needs {names[0]} (the strain it multiplies)")


@dataclass(frozen=True)
class Constraints:
    """Limits: ``min_tip_land_m`` (both teeth's tip lands, in units of m), ``min_root_thickness_m``
    (the flexspline's chordal root thickness, in m), ``max_rim_strain`` (the rim's peak bending strain,
    needs a rim thickness), ``max_rim_stress_mpa`` (needs a Young's modulus too)."""
    min_tip_land_m: float | None = None
    min_root_thickness_m: float | None = None
    max_rim_strain: float | None = None
    max_rim_stress_mpa: float | None = None

    def validate(self, names: dict | None = None, rim_thickness=None, youngs_modulus_gpa=None) -> None:
        """UsageError (naming the option through ``names``: field → option or study key) for a limit
        that is not a finite number > 0, or a rim limit without the input it needs."""
        names = names or {}
        for f in ("min_tip_land_m", "min_root_thickness_m", "max_rim_strain", "max_rim_stress_mpa"):
            v = getattr(self, f)
            if v is not None and (isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0)):
                raise UsageError(names.get(f, f), f"must be a number > 0 (got {v!r})")
        if self.max_rim_strain is not None and rim_thickness is None:
            raise UsageError(names.get("max_rim_strain", "max_rim_strain"),
                             "needs the rim thickness (the strain is computed from it)")
        if self.max_rim_stress_mpa is not None and (rim_thickness is None or youngs_modulus_gpa is None):
            raise UsageError(names.get("max_rim_stress_mpa", "max_rim_stress_mpa"),
                             "needs the rim thickness and Young's modulus")

    @property
    def any(self) -> bool:
        return any(v is not None for v in (self.min_tip_land_m, self.min_root_thickness_m,
                                           self.max_rim_strain, self.max_rim_stress_mpa))

    def _limits(self, module, strength: dict):
        """(mask of violations (n,), text(i)) per limit given, in order."""
        n = len(np.atleast_1d(next(iter(strength.values()))))
        m = np.broadcast_to(np.asarray(module, dtype=float), (n,))
        fails = []
        def lo(key, limit, scale, what, unit):
            v = np.broadcast_to(np.atleast_1d(strength[key]) / scale, (n,))
            fails.append((~(v >= limit), lambda i, v=v: f"{what} {v[i]:.4g}{unit} < {limit:g}{unit}"))
        def hi(key, limit, scale, what, unit):
            v = np.broadcast_to(np.atleast_1d(strength[key]) / scale, (n,))
            fails.append((~(v <= limit), lambda i, v=v: f"{what} {v[i]:.4g}{unit} > {limit:g}{unit}"))
        if self.min_tip_land_m is not None:
            lo("tip_land_flex", self.min_tip_land_m, m, "flexspline tip land", " m")
            lo("tip_land_circ", self.min_tip_land_m, m, "circular spline tip land", " m")
        if self.min_root_thickness_m is not None:
            lo("root_thickness_flex", self.min_root_thickness_m, m, "flexspline root thickness", " m")
        if self.max_rim_strain is not None:
            hi("rim_strain", self.max_rim_strain, 1.0, "rim strain", "")
        if self.max_rim_stress_mpa is not None:
            hi("rim_stress", self.max_rim_stress_mpa, 1.0, "rim stress", " MPa")
        return n, fails

    def met(self, module, strength: dict) -> np.ndarray:
        """(n,) bool: every limit met (vectorised; :meth:`check` also says why not)."""
        n, fails = self._limits(module, strength)
        ok = np.ones(n, dtype=bool)
        for mask, _ in fails:
            ok &= ~mask
        return ok

    def check(self, module, strength: dict):
        """(ok, reasons) for the metrics ``strength`` (kernels.strength.metrics, mm) of a batch with
        module ``module`` [mm]: ``ok`` (n,) bool, ``reasons`` one list of strings per design (empty
        where ok); a metric that is not a number fails its limit."""
        n, fails = self._limits(module, strength)
        ok = np.ones(n, dtype=bool)
        for mask, _ in fails:
            ok &= ~mask
        bad = np.flatnonzero(~ok)
        reasons = [[] for _ in range(n)]
        for i in bad:
            reasons[i] = [text(i) for mask, text in fails if mask[i]]
        return ok, reasons
