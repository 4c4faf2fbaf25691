"""Plain-text tables for the terminal: first column left, the others right-aligned."""

import math


def cell(value, spec: str = ".3g") -> str:
    """A table cell: floats to ``spec`` ("-" for missing or NaN, "inf" stays), anything else as text."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return format(value, spec)
    return str(value)


def text_table(headers, rows) -> list[str]:
    """Lines of a table of strings: header, a rule, the rows."""
    widths = [max(len(h), *(len(r[c]) for r in rows)) if rows else len(h) for c, h in enumerate(headers)]
    line = lambda cells: "  ".join(c.rjust(w) if n else c.ljust(w) for n, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
    return [line(headers), line(["-" * w for w in widths]), *(line(r) for r in rows)]


def markdown_table(headers, rows) -> list[str]:
    """Lines of a Markdown table; a ``|`` inside a cell is escaped so it cannot end the cell."""
    def esc(c):
        return str(c).replace("|", "\\|")

    return ["| " + " | ".join(map(esc, headers)) + " |", "|" + "---|" * len(headers), *("| " + " | ".join(map(esc, r)) + " |" for r in rows)]
