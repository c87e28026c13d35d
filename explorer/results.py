"""Read a study's HDF5 file lazily: ``open(path) -> Results``.

Datasets are read on demand (explorer.store.Reader) and cached once read. Axes: ``x_flex``,
``x_circ`` (1), ``w0`` (mm); metrics over (x_flex, x_circ, w0): clearances in µm, ψ in degrees,
``engaged_teeth`` with a fourth ``threshold`` axis (µm), ``feasible`` int8 (−1 = not computed).

The tooth-strength datasets (issue 18), where the file has them: ``tip_land_flex``,
``tip_land_circ``, ``root_thickness_flex`` (mm), ``backlash_arcmin``, ``rim_strain`` (1), ``rim_stress``
(MPa), ``engaged_near_min`` (per threshold, like ``engaged_teeth``), ``constraints_met`` (int8 like
``feasible``). A file written before them simply lacks them.

Names for queries (:meth:`Results.resolve`): a metric as stored (``min_gap``) or with its unit suffix
(``min_gap_um``, ``psi_gap_deg``, ``tip_land_flex_mm``, ``rim_stress_mpa``); an axis (``x_flex``, ``w0``,
``w0_mm``); ``engaged_teeth`` / ``engaged_near_min`` (the first threshold) or ``engaged_teeth[T]`` /
``engaged_near_min[T]`` (threshold T µm). ``backlash_arcmin`` carries its unit in its name.
"""
from __future__ import annotations

import re

import numpy as np

from . import store as S
from .study import AXES

SUFFIX = {"um": "_um", "degree": "_deg", "mm": "_mm", "MPa": "_mpa"}
PER_THRESHOLD = ("engaged_teeth", S.NEAR_MIN)      # datasets with a fourth, threshold axis
_INDEXED = re.compile(r"^(\w+)\[\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*\]$")


def _s(v):
    return v.decode() if isinstance(v, bytes) else v


class Results:
    """A lazy view of one study file. Use as a context manager or call :meth:`close`."""

    def __init__(self, path: str):
        self.path = str(path)
        self._f = S.Reader(self.path)
        missing = [n for n in AXES if n not in self._f]
        if missing:
            kind = _s(self._f.attrs.get("kind"))
            self._f.close()
            if kind == "swg montecarlo":
                raise KeyError("is a swg mc file, not a study file (swg info and swg plot mc read it)")
            raise KeyError(f"not a swg study file: no {', '.join(missing)} axis")
        self._cache: dict[str, np.ndarray] = {}
        self.axes = {n: self._f.read(n) for n in AXES}
        self.thresholds = self._f.read("threshold") if "threshold" in self._f else np.array([])
        self.metrics = tuple(n for n in S.ALL_DATASETS if n in self._f)
        self.shape = tuple(a.size for a in self.axes.values())

    # --- basics -------------------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self._f:
            self._f.close()
            self._f = None

    @property
    def attrs(self) -> dict:
        return {k: _s(v) for k, v in self._f.attrs.items()}

    @property
    def n_designs(self) -> int:
        return int(np.prod(self.shape))

    def units(self, name: str) -> str:
        """The units attribute of a metric or axis as stored (``um``, ``degree``, ``mm``, ``1``)."""
        if name not in self._f:
            raise KeyError(name)
        return _s(self._f.units(name))

    def array(self, name: str) -> np.ndarray:
        """A metric over the whole grid (x_flex, x_circ, w0[, threshold]) as a NumPy array."""
        if name not in self.metrics:
            raise KeyError(f"unknown metric {name!r}; valid: {', '.join(self.metrics)}")
        if name not in self._cache:
            self._cache[name] = self._f.read(name)     # a damaged chunk: DamagedData naming it
        return self._cache[name]

    def flat(self, name: str) -> np.ndarray:
        """A metric as 1-D over the designs in C order (shape (n,) or (n, thresholds))."""
        a = self.array(name)
        return a.reshape((self.n_designs,) + a.shape[3:])

    def computed(self) -> np.ndarray:
        """Boolean mask over (x_flex, x_circ, w0) of the designs computed so far (``feasible`` ≥ 0;
        every design of a file without the flag)."""
        if "feasible" not in self.metrics:
            return np.ones(self.shape, dtype=bool)
        return self.array("feasible") >= 0

    @property
    def n_computed(self) -> int:
        return int(np.count_nonzero(self.computed()))

    def grid(self) -> dict[str, np.ndarray]:
        """Each axis broadcast to the full 3-D grid."""
        g = np.meshgrid(*self.axes.values(), indexing="ij")
        return dict(zip(AXES, g))

    # --- names for queries ----------------------------------------------------------------------
    def names(self) -> list[str]:
        """Every name :meth:`resolve` accepts (indexed engaged_teeth shown once per threshold)."""
        out = []
        for n in AXES:
            out.append(n)
            u = self.units(n)
            if u in SUFFIX:
                out.append(n + SUFFIX[u])
        for n in self.metrics:
            if n in PER_THRESHOLD:
                out.append(n)
                out += [f"{n}[{t:g}]" for t in self.thresholds]
                continue
            out.append(n)
            u = self.units(n)
            if u in SUFFIX:
                out.append(n + SUFFIX[u])
        return out

    def canonical(self, name: str) -> tuple[str, int | None] | None:
        """(stored name, threshold index or None) for a query name, or None if unknown."""
        m = _INDEXED.match(name.strip())
        if m:
            base, t = m.group(1), float(m.group(2))
            if base not in PER_THRESHOLD or base not in self.metrics:
                return None
            hit = np.flatnonzero(np.isclose(self.thresholds, t))
            return (base, int(hit[0])) if hit.size else None
        if name in AXES or name in self.metrics:
            return (name, 0 if name in PER_THRESHOLD else None)
        for n in tuple(AXES) + self.metrics:
            u = self.units(n)
            if u in SUFFIX and name == n + SUFFIX[u]:
                return (n, None)
        return None

    def resolve(self, name: str) -> np.ndarray:
        """A query name as a 3-D array over (x_flex, x_circ, w0)."""
        c = self.canonical(name)
        if c is None:
            raise KeyError(name)
        base, k = c
        if base in AXES:
            return self.grid()[base]
        a = self.array(base)
        return a[..., k] if k is not None else a

    def label(self, name: str) -> str:
        """The display name of a query name: stored name with its unit suffix (``min_gap_um``)."""
        c = self.canonical(name)
        if c is None:
            return name
        base, k = c
        if base in PER_THRESHOLD:
            return f"{base}[{self.thresholds[k]:g}]"
        u = self.units(base)
        return base + SUFFIX.get(u, "")

    # --- tables -------------------------------------------------------------------------------
    def columns(self) -> list[str]:
        """Column labels of :meth:`design_table`."""
        cols = [n + ("_mm" if n == "w0" else "") for n in AXES]
        for n in self.metrics:
            if n in PER_THRESHOLD:
                cols += [f"{n}[{t:g}]" for t in self.thresholds]
            else:
                cols.append(n + SUFFIX.get(self.units(n), ""))
        return cols

    def design_table(self, mask=None) -> dict[str, np.ndarray]:
        """Axis values and every metric of the selected designs (``mask``: boolean over the grid or
        flat, an index array over the flat designs, or None for all), as columns in C order."""
        n = self.n_designs
        if mask is None:
            idx = np.arange(n)
        else:
            m = np.asarray(mask)
            if m.dtype == bool:
                if m.size != n:
                    raise ValueError(f"mask has {m.size} elements, the grid {n}")
                idx = np.flatnonzero(m.reshape(-1))
            else:
                idx = m.reshape(-1).astype(np.int64)
        ii = np.unravel_index(idx, self.shape)
        out = {"index": idx}
        for (n_, ax), i in zip(self.axes.items(), ii):
            out[n_ + ("_mm" if n_ == "w0" else "")] = ax[i]
        for name in self.metrics:
            v = self.flat(name)[idx]
            if name in PER_THRESHOLD:
                for k, t in enumerate(self.thresholds):
                    out[f"{name}[{t:g}]"] = v[:, k]
            else:
                out[name + SUFFIX.get(self.units(name), "")] = v
        return out


def open(path) -> Results:  # noqa: A001 - the public name asked for
    r"""Open a study's results file (HDF5, written by ``swg run``) lazily.

    Parameters
    ----------
    path : str or os.PathLike
        The results file.

    Returns
    -------
    Results
        A context manager; its axes (ξ_R, ξ_G, w0 [mm], ...) and metrics are read on demand, lengths in
        mm in the file (µm where a name says ``_um``).

    Raises
    ------
    KeyError
        Not a study file (a Monte Carlo file says so).

    Examples
    --------
    A two-design study run with the NumPy reference, then read back:

    >>> import pathlib, tempfile
    >>> from explorer import results
    >>> from explorer.cli import main
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "s.toml").write_text(
    ...     "[gear]\nz_flex = 200\nz_circ = 202\nmodule = 0.2\n"
    ...     "[grid]\nx_flex = { start = 0.2, stop = 0.4, num = 2 }\n"
    ...     "x_circ = { values = [0.7] }\nw0_mm = { values = [0.2] }\n"
    ...     "[psi]\nsamples = 31\n[evaluation]\nbackend = \"numpy\"\n"
    ...     "[output]\npath = \"s.h5\"\n")
    >>> main(["run", str(d / "s.toml"), "--no-progress"])         # doctest: +ELLIPSIS
    wrote ...s.h5: 2 designs (2 computed now, 1 chunk) in ... s on numpy (cpu (NumPy), float64); ...
    0
    >>> with results.open(d / "s.h5") as r:
    ...     r.n_designs, r.array("min_gap").shape
    (2, (2, 1, 1))
    """
    return Results(path)
