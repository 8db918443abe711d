"""How the command line shows things: tables that fit the terminal, progress."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any

import click


def keep_numbers_whole(table: Any) -> Any:
    """Right-aligned (number) columns never shrink below their widest cell: on a narrow
    terminal the text columns fold instead, and no number is cut (``0.96...``)."""
    from rich.text import Text

    for column in table.columns:
        if column.justify == "right":
            cells = [*column._cells, column.header]
            widest = max(
                (Text.from_markup(c).cell_len if isinstance(c, str) else 1 for c in cells),
                default=1,
            )
            column.min_width = widest
            column.no_wrap = True
    return table


def narrowest(table: Any) -> int:
    """The width of a table with every column at its minimum, padding and rules."""
    return sum((c.min_width or 1) + 2 for c in table.columns) + len(table.columns) + 1


def print_fitted(build: Callable[[list[str]], Any], keys: list[str], keep: int) -> None:
    """Print ``build(keys)``, leaving out the last keys (beyond the first ``keep``) while
    the table, its numbers kept whole, would be wider than the terminal."""
    console = terminal()
    shown = list(keys)
    while True:
        table = keep_numbers_whole(build(shown))
        if narrowest(table) <= console.width or len(shown) <= keep:
            break
        shown.pop()
    left_out = keys[len(shown) :]
    if left_out:
        note = f"left out at this width: {', '.join(left_out)} (--json has them)"
        table.caption = f"{table.caption}; {note}" if table.caption else note
        table.caption_justify = "left"
    console.print(table)


def terminal(stderr: bool = False) -> Any:
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    # outside a terminal (logs, CI) rich would assume 80 columns: too narrow for tables
    width = None if stream.isatty() else 160
    return Console(stderr=stderr, highlight=False, width=width)


class ProgressLine:
    """A long command's progress on standard error: a live bar in a terminal; in a log
    (no terminal), a plain line at most every ``every`` seconds and one at the end."""

    def __init__(self, label: str, every: float = 30.0) -> None:
        self.label = label
        self.every = every
        self.console = terminal(stderr=True)
        self.bar: Any = None
        self.task: Any = None
        self.start = 0.0
        self.printed = 0.0
        self.last: tuple[int, int | None, str | None] | None = None

    def __enter__(self) -> ProgressLine:
        import time

        self.start = self.printed = time.monotonic()
        if self.console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            columns = (
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                TextColumn("{task.fields[note]}"),
            )
            self.bar = Progress(self.label, *columns, console=self.console, transient=True)
            self.bar.__enter__()
            self.task = self.bar.add_task(self.label, total=None, note="")
        return self

    def update(self, done: int, total: int | None, note: str | None = None) -> None:
        """``done`` of ``total`` (None, or fewer than done: the count alone); ``note``,
        a few words more (say, the best score so far)."""
        import time

        known = total if total is not None and total >= done else None
        self.last = (done, known, note)
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=known, note=note or "")
            return
        now = time.monotonic()
        if now - self.printed >= self.every:
            self.printed = now
            self._line(done, known, now, note)

    def _line(self, done: int, total: int | None, now: float, note: str | None = None) -> None:
        elapsed = now - self.start
        share = f"/{total} ({100 * done / total:.0f} %)" if total else ""
        line = f"{self.label}: {done}{share}, {_clock(elapsed)}"
        if total and 0 < done < total:
            line += f", about {_clock(elapsed / done * (total - done))} left"
        click.echo(line + (f"; {note}" if note else ""), err=True)

    def __exit__(self, *exc: object) -> None:
        import time

        if self.bar is not None:
            self.bar.__exit__(*exc)
        elif self.last is not None:
            done, total, note = self.last
            self._line(done, total, time.monotonic(), note)


def _clock(seconds: float) -> str:
    minutes, rest = divmod(int(seconds), 60)
    return f"{minutes}m{rest:02d}s"


def fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def number(text: str) -> float:
    """A CSV field as a number; an empty one (a configuration whose run died has no
    cost) is NaN, not a ValueError."""
    return float(text) if text.strip() else math.nan
