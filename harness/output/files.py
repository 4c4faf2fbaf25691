"""Output files written whole or not at all.

A file is written under a temporary name unique to the writer, beside its
target, then renamed over it: a reader sees the old file or the new one,
never a part, and two writers never share a temporary. A run's folder is
committed the same way, as one unit (:class:`RunFolder`).
"""

import contextlib
import json
import os
import secrets
import shutil
import signal
import threading
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: commits are not serialized between processes
    fcntl = None

PARTIAL = ".partial"  # every temporary ends so; a campaign clears stale ones on resume


def clear_partials(folder: Path) -> None:
    """Remove the temporaries of writes an interrupt cut short (a campaign redoes what they held)."""
    for stale in Path(folder).glob(f"*{PARTIAL}"):
        stale.unlink()


def unique_name(stem: str) -> str:
    """``stem`` made unique to its writer: the process and a random tag."""
    return f"{stem}.{os.getpid()}-{secrets.token_hex(4)}"


def replace_atomically(path: Path, write) -> None:
    """``write(tmp_path)`` then rename over ``path``; on any failure the temporary goes and ``path`` is untouched."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(unique_name(path.name) + PARTIAL)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    replace_atomically(path, lambda tmp: tmp.write_text(text))


def json_text(document) -> str:
    """The JSON the harness writes: indented, and never NaN or infinity (not JSON)."""
    return json.dumps(document, indent=2, allow_nan=False) + "\n"


def write_json_atomic(path: Path, document) -> None:
    write_text_atomic(path, json_text(document))


def save_figure(fig, path: Path) -> None:
    replace_atomically(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))


@contextlib.contextmanager
def signals_held():
    """SIGINT and SIGTERM wait until the block is done (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def _locked(directory: Path):
    if fcntl is None:
        yield
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


class RunFolder:
    """``OUT/<name>/``, the folder of one run, replaced as a unit.

    The run writes into a staging folder of its own beside the target
    (``OUT/.<name>.staging-<pid>-<random>``); :meth:`commit` swaps it in for
    the target under a lock on ``OUT``, with SIGINT and SIGTERM held off, so
    the target always holds the files of one run (a summary never sits
    beside another run's recording) and concurrent runs into one ``OUT``
    commit in turn. A run that does not finish calls :meth:`abandon`: the
    target stays as it was, apart from the files it is told to salvage.
    Nothing is written outside ``OUT``.
    """

    def __init__(self, out: Path, name: str):
        self.out = Path(out)
        self.name = name
        self.target = self.out / name
        self.out.mkdir(parents=True, exist_ok=True)
        self._clear_orphans()
        self.staging = self.out / f".{unique_name(name)}.staging"
        self.staging.mkdir()
        self.committed = False

    def _clear_orphans(self):
        """What killed processes left: their staging folders go; a folder set aside by a commit
        cut short (the target gone) is put back, so the last committed run is never lost."""
        with _locked(self.out):
            for path in self.out.glob(f".{self.name}.*.staging"):
                pid = path.name[len(self.name) + 2 :].split("-")[0]
                if pid.isdigit() and not _alive(int(pid)):
                    shutil.rmtree(path, ignore_errors=True)
            aside = sorted(self.out.glob(f".{self.name}.*.old"), key=lambda p: p.stat().st_mtime)
            if aside and not self.target.exists():
                os.rename(aside.pop(), self.target)
            for path in aside:
                shutil.rmtree(path, ignore_errors=True)

    def commit(self) -> None:
        with signals_held(), _locked(self.out):
            old = self.out / f".{unique_name(self.name)}.old"
            if self.target.exists() or self.target.is_symlink():
                os.rename(self.target, old)
            os.rename(self.staging, self.target)
            self.committed = True
            shutil.rmtree(old, ignore_errors=True)

    def abandon(self, salvage: dict[str, str] | None = None) -> list[Path]:
        """Drop the staging folder; first move ``{staged name: name in the target}`` into
        the target (replacing a file of that name). Returns the salvaged paths."""
        kept = []
        with signals_held(), _locked(self.out):
            for staged, name in (salvage or {}).items():
                source = self.staging / staged
                if source.is_file():
                    self.target.mkdir(exist_ok=True)
                    os.replace(source, self.target / name)
                    kept.append(self.target / name)
            shutil.rmtree(self.staging, ignore_errors=True)
        return kept


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
