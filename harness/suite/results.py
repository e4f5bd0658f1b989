"""Monte Carlo suite files: ``results.jsonl`` and JSON written safely.

:func:`read_results` reads (and repairs) the resumable ``results.jsonl``; :func:`strip_timings`
removes the :data:`TIMING_KEYS`, the only fields that differ between reruns. The helpers
``result_line`` (one record as a JSON line, through :func:`harness.jsondata.jsonable`) and
``atomic_write`` are how the suite writes its files; ``FolderLock`` keeps a second process
out of a suite's folder.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

from harness.jsondata import jsonable
from harness.suite.config import SuiteError

__all__ = [
    "TIMING_KEYS",
    "FolderLock",
    "atomic_write",
    "read_results",
    "result_line",
    "strip_timings",
]

TIMING_KEYS = frozenset(
    {
        "wall_time_s",
        "learning_wall_time_s",
        "run_wall_time_s",
        "cpu_time_s",
        "run_cpu_time_s",
    }
)
"""Keys whose values are timings (wall clock, CPU): the only fields that differ between
reruns."""


def result_line(record: Mapping[str, object]) -> str:
    """One ``results.jsonl`` line: the record as strict JSON, newline-terminated."""
    return json.dumps(jsonable(record), allow_nan=False, separators=(",", ":")) + "\n"


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file of a unique name and
    ``os.replace`` (two writers never share a temporary file).
    """
    descriptor, temporary = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(descriptor, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise


LOCK_NAME = ".lock"
"""The lock file of a suite folder, held (``flock``) by the one process writing it."""


class FolderLock:
    """An exclusive ``fcntl.flock`` on ``DIR/.lock`` for a suite's life: a second
    ``mtepp montecarlo`` on the same folder is refused. The kernel drops the lock when the
    process ends, however it ends, so a lock file left behind is never stale. The holder's pid
    is written into the file to name it in the refusal. Where ``fcntl`` is missing (Windows)
    the folder is not locked; where the file system refuses locks, a note on stderr says so
    and the folder is not locked.
    """

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK_NAME
        self.handle = None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not on POSIX
            return
        try:
            handle = open(self.path, "a+")
        except OSError as exc:
            raise SuiteError(
                f"--out {folder}: cannot create its lock file {self.path.name} "
                f"({exc.strerror or exc}); choose a writable folder"
            ) from None
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                handle.close()  # a file system without locks: go on, and say so
                print(
                    f"mtepp: note: --out {folder} cannot be locked ({exc.strerror or exc}); "
                    "make sure no other mtepp montecarlo writes there",
                    file=sys.stderr,
                )
                return
            handle.seek(0)
            holder = handle.read().strip()
            handle.close()
            who = f" (pid {holder})" if holder.isdigit() else ""
            raise SuiteError(
                f"--out {folder} is in use by another mtepp montecarlo{who}; wait for it to "
                "finish, stop it, or choose another --out folder"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self.handle = handle

    def release(self) -> None:
        """Drop the lock (the file stays: removing it would race with a new holder)."""
        if self.handle is not None:
            self.handle.close()
            self.handle = None


def strip_timings(value: object) -> object:
    """``value`` without the :data:`TIMING_KEYS` (at any depth): what reruns must reproduce."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value


def read_results(path: str | Path, *, repair: bool = False) -> list[dict[str, object]]:
    """Read ``results.jsonl``; a torn last line (an interrupted write) is dropped, and cut
    from the file if ``repair``. A damaged line elsewhere raises :class:`SuiteError`.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    records: list[dict[str, object]] = []
    good_end = 0
    for number, raw in enumerate(lines, start=1):
        last = number == len(lines)
        if not raw.strip():
            good_end += len(raw) + (0 if last else 1)
            continue
        try:
            record = json.loads(raw)
            if last or not isinstance(record, dict) or not isinstance(record.get("run"), int):
                raise ValueError("incomplete")
        except ValueError:
            if last or (number == len(lines) - 1 and lines[-1] == b""):
                break  # torn tail
            raise SuiteError(
                f"{path}: line {number} is not a run record; the file was edited or damaged "
                "(remove that line, or start a new --out folder)"
            ) from None
        records.append(record)
        good_end += len(raw) + 1
    if repair and good_end < len(data):
        with open(path, "r+b") as handle:
            handle.truncate(good_end)
    return records
