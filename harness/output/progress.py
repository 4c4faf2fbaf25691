"""Progress of long work, on stderr: a live line on a terminal, a line per tenth in a log."""

import sys
import time


def progress_printer(label: str):
    """``show(fraction)`` on a terminal's stderr; None elsewhere (logs and CI stay clean)."""
    if not sys.stderr.isatty():
        return None
    start = time.monotonic()

    def show(fraction: float):
        elapsed = time.monotonic() - start
        sys.stderr.write(f"\r{label}: {fraction:6.1%}  {elapsed:6.1f} s")
        sys.stderr.flush()
        if fraction >= 1.0:
            sys.stderr.write("\n")

    return show


def campaign_progress(label: str, unit: str = "runs"):
    """``show(done, total, failed)``: a live line on a terminal, a line per tenth otherwise; ``unit`` names what is counted."""
    start = time.monotonic()
    tty = sys.stderr.isatty()
    last = [-1]

    def show(done: int, total: int, failed: int):
        elapsed = time.monotonic() - start
        tenth = (10 * done) // max(total, 1)
        if not tty and tenth == last[0] and done < total:
            return
        last[0] = tenth
        text = f"{label}: {done}/{total} {unit} ({failed} failed or in error)  {elapsed:6.1f} s"
        sys.stderr.write(("\r" + text) if tty else text + "\n")
        if tty and done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
