"""A campaign's interruption: what is kept and how to resume."""

import sys
from pathlib import Path

from harness.output.interrupts import EXIT_FAILED, Interrupted, interrupts
from harness.output.text import printable


def resumable(command: str, out_dir: Path, stored: str, fly):
    """``fly()``'s result, or, when it is interrupted or aborted, None and the exit status after
    saying how many finished runs (``out_dir/runs/<stored>``) are kept for the same command to resume."""
    from harness.campaigns.executors import CampaignAborted

    with interrupts():  # the executor stops its workers with further signals ignored
        try:
            return fly(), None
        except (Interrupted, CampaignAborted) as exc:
            done = len(list((out_dir / "runs").glob(stored)))
            why = f"stopped: {exc}" if isinstance(exc, CampaignAborted) else "interrupted"
            print(f"\nharness {command}: {why}; {done} finished runs are kept in {printable(out_dir / 'runs')}: run the same command to resume", file=sys.stderr)
            return None, EXIT_FAILED if isinstance(exc, CampaignAborted) else exc.status
