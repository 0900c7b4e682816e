"""What the page keeps between requests so that a repeated costly request costs a look-up: the
heat map's grids (as candidate sets of the live skill, with their last answer) and the last
download. Each is keyed by the store's revision and bounded in size, so no client can pile up
arrays or copies by asking for many variants.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable

import numpy as np

from ..gp.candidates import CandidateSet
from ..skill import Skill
from .limits import MAX_HEATMAP

__all__ = ["HeatmapGrids", "LastAnswer", "HEATMAP_CELLS"]

#: Most grid cells the heat-map cache holds in all (two grids of the largest size; a grid of
#: n x n cells holds a V of m x n^2 floats for m items).
HEATMAP_CELLS = 2 * MAX_HEATMAP**2


class HeatmapGrids:
    """The heat map's n x n grids as candidate sets of the live skill, least recently used
    dropped first once they hold more than :data:`HEATMAP_CELLS` cells in all.

    After a new item a grid's uncertainty costs O(n^2 m) (its candidate set follows the GP),
    not O(n^2 m^2); the same grid at the same store revision costs nothing (its answer is
    kept).
    """

    def __init__(self, max_cells: int = HEATMAP_CELLS) -> None:
        self.max_cells = max_cells
        # n -> (weak reference to the skill, its candidate set, (revision, answer) or None)
        self._grids: OrderedDict[int, list] = OrderedDict()

    def answer(self, skill: Skill, n: int, grid: np.ndarray, revision: Hashable,
               compute: Callable[[CandidateSet], dict]) -> dict:
        """The answer for the n x n ``grid`` (shape (n^2, 2)) at ``revision``: the kept one,
        or ``compute(candidate_set)``."""
        held = self._grids.get(n)
        if held is None or held[0]() is not skill:
            held = [weakref.ref(skill), skill.candidate_set(grid), None]
            self._grids[n] = held
        self._grids.move_to_end(n)
        while sum(size * size for size in self._grids) > self.max_cells and len(self._grids) > 1:
            self._grids.popitem(last=False)
        if held[2] is None or held[2][0] != revision:
            held[2] = (revision, compute(held[1]))
        return held[2][1]


class LastAnswer:
    """One kept answer and the revision it belongs to (e.g. the download of the store)."""

    def __init__(self) -> None:
        self._revision: Hashable | None = None
        self._value = None

    def get(self, revision: Hashable, compute: Callable[[], object]):
        """The kept value if it belongs to ``revision``, else ``compute()`` (then kept)."""
        if self._value is None or self._revision != revision:
            self._value, self._revision = compute(), revision
        return self._value
