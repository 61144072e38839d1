"""A progress bar for sweeps and searches: tqdm on a terminal, nothing otherwise."""

from __future__ import annotations

import sys


class Progress:
    """A progress bar on a terminal (tqdm), nothing otherwise."""

    def __init__(self, total: int, initial: int) -> None:
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="ep", file=sys.stderr)

    def update(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
