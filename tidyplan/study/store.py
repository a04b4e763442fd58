"""The result store of a study directory (``--out DIR``).

``records.jsonl`` gets one line per finished run, appended and flushed as the run completes, so
a killed study loses nothing; re-running with the same directory skips the runs already there.
``records.csv`` is rebuilt from all the JSON lines at the end of each study (one row per
scenario x episode x planner x budget ever stored there, with improvement and gap columns).

One writer at a time: a writer holds an exclusive, non-blocking ``flock`` on ``DIR/.lock``
(which also names its pid), so a second run on the same directory is refused at once instead of
computing the same runs twice. The kernel drops the lock when the holder exits, ``kill -9``
included. Reading (``load``) needs no lock.

Nothing is written through a link: the files a study writes in ``DIR`` (the lock, the records,
the figures) are refused when they are symbolic links (or, for the two opened in place, the lock
and ``records.jsonl``, hard links); ``records.csv`` and the figures are written to a fresh
temporary name in ``DIR`` (``mkstemp``: ``O_EXCL``) and moved into place with ``os.replace``.
``DIR`` itself may be a link the user chose.

A torn *last* line (no trailing newline: the writer was killed mid-write) is ignored and cut
away before the next append; any other line that is not a valid record (``record_from_json``:
types, finite numbers) means the file was damaged or edited, and ``load`` reports it (file,
line and field) rather than silently dropping runs.
"""

from __future__ import annotations

import csv
import json
import os
import stat
import tempfile
import weakref
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional

from tidyplan.errors import TidyplanError
from tidyplan.study.records import Record, jsonable, record_from_json
from tidyplan.study.runner import enrich

CSV_FIELDS = ["scenario", "episode", "planner", "budget_label", "t_total", "t_travel", "t_handling", "plan_s",
              "optimal", "valid", "refused", "failure_kind", "failure", "improvement_pct", "gap_pct", "reference",
              "lb_gap_pct", "seed", "n_objects", "n_toss", "grid", "path_length_m", "n_actions", "scenario_hash", "file",
              "tidyplan_version", "planner_name", "params", "stats"]

LOCK_NAME = ".lock"
JSONL_NAME, CSV_NAME = "records.jsonl", "records.csv"
#: the figures the CLI writes beside the records (each as .png and .svg)
FIGURE_STEMS = ("budget_curves", "budget_gap", "improvement", "scaling_size", "scaling_objects")
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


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
        fd = open_in_place(self.dir, LOCK_NAME, os.O_RDWR | os.O_CREAT)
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


def _link_refusal(directory: Path, name: str, what: str) -> TidyplanError:
    return TidyplanError(f"--out {directory}: {name} is {what}; tidyplan writes no file through a link: "
                         f"remove it, or use another --out")


def refuse_link(directory: Path, name: str) -> None:
    """Raise a one-line ``TidyplanError`` when ``directory/name`` is a symbolic link."""
    if os.path.islink(directory / name):
        raise _link_refusal(directory, name, "a symbolic link")


def open_in_place(directory: Path, name: str, flags: int) -> int:
    """Open ``directory/name`` for writing in place (the lock, ``records.jsonl``): never through
    a symbolic link (``O_NOFOLLOW``), only a regular file with no other name (no hard link).
    Returns the descriptor; any problem is a one-line ``TidyplanError`` naming the file."""
    path = directory / name
    refuse_link(directory, name)
    try:
        fd = os.open(path, flags | _NOFOLLOW, 0o644)
    except OSError as exc:
        if os.path.islink(path):  # planted between the check and the open
            raise _link_refusal(directory, name, "a symbolic link") from None
        raise TidyplanError(f"--out {directory}: cannot open {name}: {exc.strerror or exc}") from None
    problem = _not_plain(os.fstat(fd))
    if problem:
        os.close(fd)
        raise _link_refusal(directory, name, problem)
    return fd


def _not_plain(st: os.stat_result) -> Optional[str]:
    if not stat.S_ISREG(st.st_mode):
        return "not a regular file"
    return f"a hard link ({st.st_nlink} names)" if st.st_nlink > 1 else None


def refuse_unless_plain(directory: Path, name: str) -> None:
    """Raise a one-line ``TidyplanError`` when ``directory/name`` exists and is a link (symbolic or
    hard) or not a regular file: what ``open_in_place`` would refuse, checked before any work."""
    try:
        st = os.lstat(directory / name)
    except FileNotFoundError:
        return
    problem = "a symbolic link" if stat.S_ISLNK(st.st_mode) else _not_plain(st)
    if problem:
        raise _link_refusal(directory, name, problem)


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
        self.jsonl = self.dir / JSONL_NAME
        self.csv = self.dir / CSV_NAME
        self.lock = DirLock(self.dir)

    # -- the writer lock
    def acquire(self) -> None:
        """Become the directory's one writer, or raise ``StoreInUseError`` (a TidyplanError); a
        file the study would write that is a link is refused here, before any work."""
        self.lock.acquire()
        try:
            refuse_unless_plain(self.dir, JSONL_NAME)  # appended in place
            for name in (CSV_NAME,) + tuple(f"{s}{ext}" for s in FIGURE_STEMS for ext in (".png", ".svg")):
                refuse_link(self.dir, name)  # replaced: a link there would be silently dropped
        except TidyplanError:
            self.lock.release()
            raise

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
            return record_from_json(json.loads(raw))
        except (ValueError, RecursionError) as exc:
            snippet = raw[:60].decode(errors="replace")
            raise CorruptStoreError(
                f"{self.jsonl}: line {no}: not a valid record ({exc}): {snippet!r}; the file is damaged: "
                "fix or delete that line (its run is then recomputed), or use another --out") from None

    def repair(self) -> None:
        """Drop a torn final line so that appends start on a fresh line."""
        if not self.jsonl.exists() and not self.jsonl.is_symlink():
            return
        fd = open_in_place(self.dir, JSONL_NAME, os.O_RDWR)
        try:
            data = self.jsonl.read_bytes()
            if data and not data.endswith(b"\n"):
                os.ftruncate(fd, data.rfind(b"\n") + 1)
        finally:
            os.close(fd)

    def append(self, rec: Record) -> None:
        """Append one record as a JSON line, flushed to disk before returning."""
        line = (json.dumps(jsonable(rec.as_dict())) + "\n").encode()
        fd = open_in_place(self.dir, JSONL_NAME, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        try:
            os.write(fd, line)
            os.fsync(fd)
        except OSError as exc:
            raise TidyplanError(f"--out {self.dir}: cannot append to {JSONL_NAME}: {exc.strerror or exc}") from None
        finally:
            os.close(fd)

    def write_csv(self) -> Path:
        """Rebuild ``records.csv`` from every record in ``records.jsonl`` (all the studies run
        here, not only the last), via a fresh temporary file and ``os.replace``."""
        rows = enrich(self.load())

        def write(f) -> None:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
            w.writeheader()
            for d in rows:
                d["grid"] = "x".join(str(v) for v in d["grid"])
                d["stats"] = json.dumps(d["stats"])
                d["params"] = json.dumps(d["params"])
                w.writerow(d)

        return self.replace_file(CSV_NAME, write, newline="")

    def replace_file(self, name: str, write: Callable, *, newline: Optional[str] = None) -> Path:
        """Write ``DIR/name`` safely: ``write(f)`` fills a fresh temporary file in DIR (text mode),
        which then replaces ``name`` (a link there is refused). A failure is one ``TidyplanError``
        line, and leaves no temporary file behind."""
        refuse_link(self.dir, name)
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(dir=self.dir, prefix=f".{name}.", suffix=".tmp")
            if hasattr(os, "fchmod"):
                os.fchmod(fd, 0o644)  # mkstemp makes it private; the records are as readable as before
            with os.fdopen(fd, "w", newline=newline) as f:
                write(f)
            os.replace(tmp, self.dir / name)
            tmp = None
        except OSError as exc:
            raise TidyplanError(f"--out {self.dir}: cannot write {name}: {exc.strerror or exc}"
                                + ("; the records are safe in records.jsonl" if name != JSONL_NAME else "")) from None
        finally:
            if tmp is not None:
                _remove_quietly(tmp)
        return self.dir / name

    def write_figures(self, draw: Callable[[Path], list], stem: str) -> list[Path]:
        """Draw figures into a private temporary directory in DIR (``draw(tmp / stem)`` returns
        the files it wrote), then move each into DIR under its own name (a link there is refused)."""
        out = []
        try:
            with tempfile.TemporaryDirectory(dir=self.dir, prefix=".figures.") as tmp:
                for f in draw(Path(tmp) / stem):
                    f = Path(f)
                    refuse_link(self.dir, f.name)
                    os.replace(f, self.dir / f.name)
                    out.append(self.dir / f.name)
        except OSError as exc:
            raise TidyplanError(f"--out {self.dir}: cannot write the {stem} figure: {exc.strerror or exc}; "
                                "the records are safe in records.jsonl") from None
        return out


def _remove_quietly(path) -> None:
    try:
        os.unlink(path)
    except OSError:  # pragma: no cover - nothing more to do
        pass
