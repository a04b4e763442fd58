"""The result store of a study directory (``--out DIR``).

``records.jsonl`` gets one line per finished run, appended and flushed as the run completes, so
a killed study loses nothing; re-running with the same directory skips the runs already there.
``records.csv`` is rewritten from the JSON lines at the end (one row per scenario x episode x
planner x budget, with improvement and gap columns).

One writer at a time: a writer holds an exclusive, non-blocking ``flock`` on ``DIR/.lock``
(which also names its pid), so a second run on the same directory is refused at once instead of
computing the same runs twice. The kernel drops the lock when the holder exits, ``kill -9``
included. Reading (``load``) needs no lock.

A torn *last* line (no trailing newline: the writer was killed mid-write) is ignored and cut
away before the next append; any other line that is not a record means the file was damaged
or edited, and ``load`` reports it (file and line) rather than silently dropping runs.
"""

from __future__ import annotations

import csv
import json
import os
import weakref
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional, Sequence

from tidyplan.errors import TidyplanError
from tidyplan.study.runner import Record, enrich

CSV_FIELDS = ["scenario", "episode", "planner", "budget_label", "t_total", "t_travel", "t_handling", "plan_s",
              "optimal", "valid", "refused", "improvement_pct", "gap_pct", "reference", "lb_gap_pct", "seed", "n_objects",
              "n_toss", "grid", "path_length_m", "n_actions", "scenario_hash", "file", "tidyplan_version", "stats"]

LOCK_NAME = ".lock"


class StoreInUseError(TidyplanError):
    """Another tidyplan run holds the lock of this ``--out`` directory."""


class CorruptStoreError(TidyplanError):
    """A line of ``records.jsonl`` other than a torn last line is not a record."""


class DirLock:
    """An exclusive, non-blocking lock on ``DIR/.lock`` (``fcntl.flock``; ``msvcrt`` on Windows).

    The lock file holds the holder's pid so the refusal can name it. Re-acquiring through the
    same object is a no-op; ``release`` (or process exit) frees it. A forked child (a pool
    worker) closes its inherited copy at once, so only the holder's own death frees the lock."""

    def __init__(self, directory: Path):
        self.dir = Path(directory)
        self.path = self.dir / LOCK_NAME
        self._fd: Optional[int] = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> None:
        if self._fd is not None:
            return
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise TidyplanError(f"--out {self.dir}: cannot create the lock file {self.path.name}: {exc}") from None
        if not _try_lock(fd):
            holder = _read_pid(fd)
            os.close(fd)
            who = f"pid {holder}" if holder else "pid unknown"
            raise StoreInUseError(f"{self.dir} is in use by another tidyplan run ({who}); "
                                  "wait for it or use another --out")
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        _HELD.add(self)

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        _HELD.discard(self)
        try:
            os.ftruncate(fd, 0)
        except OSError:  # pragma: no cover - the lock goes with the descriptor anyway
            pass
        _unlock(fd)
        os.close(fd)

    def __del__(self) -> None:  # a forgotten store must not keep its directory locked
        try:
            self.release()
        except Exception:  # noqa: BLE001 - interpreter shutdown; the OS frees the lock anyway
            pass


_HELD: "weakref.WeakSet[DirLock]" = weakref.WeakSet()


def _forget_in_child() -> None:
    """After fork: drop the child's copies of held lock descriptors (closing, not unlocking, which
    would free the parent's lock), so a worker that outlives its parent cannot keep DIR locked."""
    for lk in list(_HELD):
        fd, lk._fd = lk._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:  # pragma: no cover
                pass
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


def _try_lock(fd: int) -> bool:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
            return True
        except OSError:
            return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def _unlock(fd: int) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        import msvcrt

        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
        return
    fcntl.flock(fd, fcntl.LOCK_UN)


def _read_pid(fd: int) -> Optional[int]:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 32).decode().strip()
        return int(text) if text else None
    except (OSError, ValueError, UnicodeDecodeError):
        return None


class ResultStore:
    """Append-only JSON-lines record store in ``out_dir``.

    ``run_study`` locks it while it writes; ``with ResultStore(dir) as store:`` holds the lock for
    the whole block (e.g. until the plots are written too)."""

    def __init__(self, out_dir):
        self.dir = Path(out_dir)
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TidyplanError(f"--out {out_dir}: cannot create the directory: {exc}") from None
        self.jsonl = self.dir / "records.jsonl"
        self.csv = self.dir / "records.csv"
        self.lock = DirLock(self.dir)

    # -- the writer lock
    def acquire(self) -> None:
        """Become the directory's one writer, or raise ``StoreInUseError`` (a TidyplanError)."""
        self.lock.acquire()

    def release(self) -> None:
        self.lock.release()

    @contextmanager
    def writing(self) -> Iterator["ResultStore"]:
        """Hold the writer lock for a block; re-entrant (an outer holder keeps it afterwards)."""
        outer = self.lock.held
        self.acquire()
        try:
            yield self
        finally:
            if not outer:
                self.release()

    def __enter__(self) -> "ResultStore":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    # -- records
    def load(self) -> list[Record]:
        """Every complete record stored, first of each key. A torn last line (no trailing newline)
        is ignored; any other malformed line raises ``CorruptStoreError`` naming file and line."""
        if not self.jsonl.exists():
            return []
        data = self.jsonl.read_bytes()
        lines = data.split(b"\n")
        lines.pop()  # the bytes after the last newline: b"" or a torn line
        out = []
        for no, raw in enumerate(lines, 1):
            if not raw.strip():
                continue
            out.append(self._parse(raw, no))
        # keep the first record of each key (duplicates come from stores written before the lock)
        seen, uniq = set(), []
        for r in out:
            if r.key not in seen:
                seen.add(r.key)
                uniq.append(r)
        return uniq

    def _parse(self, raw: bytes, no: int) -> Record:
        try:
            d = json.loads(raw)
            if not isinstance(d, dict):
                raise TypeError(f"a JSON {type(d).__name__}, not an object")
            for k in ("scenario_hash", "planner", "budget_label"):
                if not isinstance(d.get(k), str):
                    raise TypeError(f"field {k!r} missing or not a string")
            return Record.from_dict(d)
        except (ValueError, TypeError) as exc:
            snippet = raw[:60].decode(errors="replace")
            raise CorruptStoreError(
                f"{self.jsonl}: line {no}: not a valid record ({exc}): {snippet!r}; the file is damaged: "
                "fix or delete that line (its run is then recomputed), or use another --out") from None

    def repair(self) -> None:
        """Drop a torn final line so that appends start on a fresh line."""
        if not self.jsonl.exists():
            return
        data = self.jsonl.read_bytes()
        if data and not data.endswith(b"\n"):
            with self.jsonl.open("r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def append(self, rec: Record) -> None:
        with self.jsonl.open("a") as f:
            f.write(json.dumps(rec.as_dict()) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def write_csv(self, records: Sequence[Record]) -> Path:
        tmp = self.csv.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
            w.writeheader()
            for d in enrich(records):
                d["grid"] = "x".join(str(v) for v in d["grid"])
                d["stats"] = json.dumps(d["stats"])
                w.writerow(d)
        tmp.replace(self.csv)
        return self.csv
