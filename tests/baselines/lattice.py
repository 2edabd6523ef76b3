"""A search registered at run time, as a user's would be: a lattice of the design space's
corners and centre, in one module with its method record (tests register it, and workers find
it through its record's path)."""

from __future__ import annotations

import itertools

import numpy as np

from baselines.methods import SEARCH, Method


class LatticeSearch:
    """The centre of ``[-1, 1]^dim``, then its corners at +-0.5, in order (not adaptive)."""

    adaptive = False
    log = None

    def __init__(self, dim, *, seed, n_trials, **options):
        corners = itertools.product((-0.5, 0.5), repeat=dim)
        self._points = [np.zeros(dim)] + [np.array(c) for c in corners]

    def ask(self, n):
        asked, self._points = self._points[:n], self._points[n:]
        return asked

    def tell(self, points, values):
        pass


LATTICE = Method(
    name="lattice", kind=SEARCH, search=LatticeSearch, budget_factor=1, color="C9",
    description="the centre and corners of the designs, one policy each; the best re-evaluated",
    shows_designs=True, path="tests.baselines.lattice:LATTICE",
)  # fmt: skip
