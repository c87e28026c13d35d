"""Warp device code, a launch's inputs: ``expand_rows_kernel`` makes the rows of a batch of runs of one
gear's engagements (kernels.inputs.RowRuns) on the device from the runs' rows and each row's place, so
that the host uploads a run once instead of once per engagement (kernels.warp_kernels._upload). A copy
of values, no arithmetic: the rows are those of kernels.inputs.RowRuns.expand, bit for bit."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's kernel for ``real``; ``ns`` unused. Returns the locals."""

    @wp.kernel(module="unique", enable_backward=False)
    def expand_rows_kernel(heads: wp.array2d(dtype=real), run: wp.array(dtype=wp.int32),
                           places: wp.array2d(dtype=real), first_place: int,
                           rows: wp.array2d(dtype=real)):
        """rows[i, j] = heads[run[i], j], but columns first_place … first_place + places.shape[1] − 1,
        which are row i's place: places[i, j − first_place] (none where places has no column)."""
        i, j = wp.tid()
        k = j - first_place
        if k >= 0 and k < places.shape[1]:
            rows[i, j] = places[i, k]
        else:
            rows[i, j] = heads[run[i], j]

    return locals()
