"""Command-line values, checked before any work: whole numbers, ``--out`` paths, ``--scheduler``.

Each bad value is refused with one line that names the flag, says what is allowed and echoes at
most a short prefix of what was given (a 100,000-character argument stays out of the message).
Whole numbers are ASCII digits only: Python's ``int`` would also read ``٣`` (an Arabic-Indic
three), ``1_000`` and a 5000-digit number (which it then refuses with its own traceback).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, Sequence

from tidyplan.errors import TidyplanError
from tidyplan.model.limits import quote

#: How much of a bad command-line value an error message repeats.
ECHO_CHARS = 40


def shown(value: object) -> str:
    """A bad value as an error message quotes it: its repr, at most ``ECHO_CHARS`` characters."""
    return quote(value, ECHO_CHARS)


def parse_whole(text: str, flag: str, lo: int, hi: int) -> int:
    """``text`` as a whole number in ``lo..hi``, written in the digits 0-9 (spaces around allowed)."""
    s = str(text).strip()
    if not (s.isascii() and s.isdigit()):
        raise TidyplanError(f"{flag}: expected a whole number {lo}..{hi} in the digits 0-9, got {shown(text)}")
    digits = s.lstrip("0") or "0"
    if len(digits) > len(str(hi)) or not lo <= int(digits) <= hi:
        raise TidyplanError(f"{flag}: {shown(text)} is out of range; expected a whole number {lo}..{hi}")
    return int(digits)


def whole_number(flag: str, lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type=`` for ``parse_whole`` (its ``TidyplanError`` reaches ``main`` as it is)."""

    def parse(text: str) -> int:
        return parse_whole(text, flag, lo, hi)

    parse.__name__ = flag.lstrip("-")  # argparse names the type in some messages
    return parse


def check_out_dir(value: str, flag: str = "--out") -> None:
    """``--out DIR`` of run and sweep: a directory name that is not an existing file."""
    if not value.strip():
        raise TidyplanError(f"{flag} {shown(value)}: expected a directory name (e.g. {flag} results/)")
    p = Path(value)
    if p.exists() and not p.is_dir():
        raise TidyplanError(f"{flag} {shown(value)}: this is a file, not a directory; give a directory name")
    _check_parents(p, value, flag)


def check_out_file(value: str, suffixes: Sequence[str], flag: str = "--out") -> None:
    """``--out FILE`` of show and animate: a file name with one of ``suffixes`` that is not an
    existing directory, in a directory that exists or can be made, checked before any planning."""
    example = f"floor{suffixes[0]}" if suffixes[0] == ".png" else f"clean{suffixes[0]}"
    want = " or ".join(suffixes)
    if not value.strip():
        raise TidyplanError(f"{flag} {shown(value)}: expected a {want} file name (e.g. {flag} {example})")
    p = Path(value)
    if p.is_dir():
        raise TidyplanError(f"{flag} {shown(value)}: this is a directory; give a {want} file name "
                            f"(in it, e.g. {example})")
    if not value.lower().endswith(tuple(suffixes)):
        raise TidyplanError(f"{flag} {shown(value)}: expected a {want} file name (e.g. {flag} {example})")
    _check_parents(p.parent, value, flag)


def _check_parents(p: Path, value: str, flag: str) -> None:
    """The nearest existing ancestor of ``p`` must be a directory this process may write in."""
    for q in [p, *p.parents]:
        if q.exists():
            if not q.is_dir():
                raise TidyplanError(f"{flag} {shown(value)}: {shown(str(q))} is a file, not a directory")
            if not os.access(q, os.W_OK | os.X_OK):
                raise TidyplanError(f"{flag} {shown(value)}: cannot write in {shown(str(q))} (permission denied); "
                                    f"choose another place")
            return


#: What ``--scheduler`` takes, for its messages and help.
SCHEDULER_FORMS = "tcp://host:port, host:port, or the JSON file `dask scheduler --scheduler-file FILE` writes"


def scheduler_address(value: str, flag: str = "--scheduler") -> str:
    """The Dask scheduler address of ``--scheduler``: an address Dask accepts (its own parser says
    so, without connecting), or a scheduler file, whose ``address`` is read and checked the same way."""
    try:
        from distributed.comm import registry
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        raise TidyplanError(f"{flag} needs Dask distributed: pip install 'tidyplan[dask]'") from None
    text = value.strip()
    source = ""
    if text and "://" not in text and os.path.isfile(text):
        text, source = _address_in_file(text, flag), f" (read from the scheduler file {shown(value)})"
    elif text.lower().endswith(".json"):
        raise TidyplanError(f"{flag} {shown(value)}: no such scheduler file; expected {SCHEDULER_FORMS}")
    what = f"{flag} {shown(value)}: "
    try:
        scheme, loc = parse_address(text)
        registry.get_backend(scheme)
    except ValueError as exc:
        raise TidyplanError(f"{what}{_short(exc)}{source}; expected {SCHEDULER_FORMS}") from None
    if scheme in ("tcp", "tls", "ws", "wss"):
        try:
            host, port = parse_host_port(loc)
        except ValueError:
            host, port = "", None
        if not host or port is None or not 1 <= int(port) <= 65535:
            raise TidyplanError(f"{what}expected a host and a port 1..65535{source}, as in {SCHEDULER_FORMS}")
    return text


def _address_in_file(path: str, flag: str) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.loads(fh.read(1 << 20))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TidyplanError(f"{flag} {shown(path)}: not a Dask scheduler file ({_short(exc)}); expected "
                            f"{SCHEDULER_FORMS}") from None
    address = data.get("address") if isinstance(data, dict) else None
    if not isinstance(address, str):
        raise TidyplanError(f"{flag} {shown(path)}: not a Dask scheduler file (no \"address\" in it); expected "
                            f"{SCHEDULER_FORMS}")
    return address


def _short(exc: BaseException) -> str:
    """An exception's message on one line, cut to a length a one-line error can carry."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 120 else text[:117] + "..."
