"""Progress bars of the command line: tqdm's when it is installed (``teachable[progress]``),
none otherwise; the work is the same either way."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

__all__ = ["tqdm"]

try:
    from tqdm import tqdm
except ImportError:
    def tqdm(iterable: Iterable, *args, **kwargs) -> Iterator:  # type: ignore[no-redef]
        """``iterable`` itself: without tqdm, no bar (its arguments are ignored)."""
        return iter(iterable)
