"""Terminal tables and numbers for reading.

Every table a command prints goes through :func:`print_table`: short column headers, a
legend line that spells each one out, and (when the columns do not fit the terminal) the
table split into column groups that each repeat the key column, so nothing is cut at 100
columns. Numbers are rounded for reading with :func:`fmt_number`; the files a command
writes (CSV, JSON, Markdown) keep the full values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["ZERO", "Column", "console", "fmt_number", "print_table", "split_columns"]

ZERO = 1e-12
"""Magnitudes below this print as ``0`` (round-off such as ``1.388e-17``)."""

DEFAULT_WIDTH = 100
"""Width used when the output is not a terminal (pipes, files, tests)."""


def fmt_number(x: Any, digits: int = 3) -> str:
    """``x`` rounded for reading.

    ``None`` and non-finite values print as ``-``, booleans as ``yes`` / ``no``, integers
    as they are, ``|x| < 1e-12`` as ``0``; other floats with ``digits`` significant digits
    (at least one decimal kept for magnitudes up to 1e4, scientific notation outside
    ``[1e-3, 1e5)``).
    """
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(v):
        return "-"
    if abs(v) < ZERO:
        return "0"
    a = abs(v)
    if a < 1e-3 or a >= 1e5:
        return f"{v:.{max(digits - 1, 0)}e}"
    decimals = max(digits - 1 - int(math.floor(math.log10(a))), 0)
    return f"{v:.{decimals}f}"


@dataclass(frozen=True)
class Column:
    """One printed column.

    Attributes:
        key: the row's key.
        short: the header printed (a few characters).
        legend: what the header means, with its unit (printed once under the table);
            empty for self-explaining headers.
        fmt: value -> text (default :func:`fmt_number`).
        key_column: repeated at the left of every column group when the table is split.
    """

    key: str
    short: str
    legend: str = ""
    fmt: Callable[[Any], str] = fmt_number
    key_column: bool = False


def console(width: int | None = None) -> Any:
    """A :class:`rich.console.Console`: the terminal's width, or :data:`DEFAULT_WIDTH`
    (or ``width``) when the output is not a terminal."""
    from rich.console import Console

    con = Console(width=width) if width else Console()
    if width is None and not con.is_terminal:
        con = Console(width=DEFAULT_WIDTH)
    return con


def split_columns(widths: Sequence[int], keys: Sequence[bool], total: int) -> list[list[int]]:
    """Group column indices so that each group (key columns first) fits ``total`` characters.

    ``widths`` are the rendered widths (content + padding + border) of the columns;
    ``keys[i]`` marks the columns repeated in every group. A single column wider than the
    space left still gets a group of its own.
    """
    key_idx = [i for i, k in enumerate(keys) if k]
    base = sum(widths[i] for i in key_idx) + 1
    groups: list[list[int]] = []
    cur: list[int] = []
    used = base
    for i, w in enumerate(widths):
        if keys[i]:
            continue
        if cur and used + w > total:
            groups.append(cur)
            cur, used = [], base
        cur.append(i)
        used += w
    if cur or not groups:
        groups.append(cur)
    return [key_idx + g for g in groups]


def print_table(
    title: str,
    columns: Sequence[Column],
    rows: Sequence[dict[str, Any]],
    *,
    con: Any = None,
    note: str = "",
) -> None:
    """Print ``rows`` as one or more rich tables that fit the console, then the legend.

    Args:
        title: printed above the (first) table.
        columns: the columns, in order.
        rows: dicts holding every column's key.
        con: the console (default :func:`console`).
        note: an extra line printed after the legend.
    """
    from rich.table import Table
    from rich.text import Text

    con = con or console()
    cells = [[c.fmt(r.get(c.key)) for c in columns] for r in rows]
    widths = [max([len(c.short)] + [Text.from_markup(row[j]).cell_len for row in cells]) + 3 for j, c in enumerate(columns)]
    groups = split_columns(widths, [c.key_column for c in columns], con.width - 2)
    for g, idx in enumerate(groups):
        part = f" ({g + 1}/{len(groups)})" if len(groups) > 1 else ""
        con.print(Text(title + part, style="bold"))
        t = Table(expand=False)
        for j in idx:
            c = columns[j]
            t.add_column(c.short, justify="left" if c.key_column else "right", no_wrap=True, overflow="fold")
        for row in cells:
            t.add_row(*[row[j] for j in idx])
        con.print(t)
    legend = "; ".join(f"{c.short}: {c.legend}" for c in columns if c.legend)
    if legend:
        con.print(Text(legend, style="dim"))
    if note:
        con.print(Text(note, style="dim"))
