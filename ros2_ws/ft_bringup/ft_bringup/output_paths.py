"""Output paths checked before any work: a directory we can create and write, confined where it must
be. Every problem is one ``OutputPathError`` line (exit 2)."""

from __future__ import annotations

import os
from pathlib import Path

DEFAULT_ROOT = Path("runs")


class OutputPathError(ValueError):
    """A bad output path, one line naming the option and the path."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        if p.is_symlink():  # a dangling link: its target does not exist
            break
        p = p.parent
    return p


def check_out_dir(path: str | os.PathLike, option: str = "--out", create: bool = True) -> Path:
    """``path`` as an output directory: not a file, not under a file, writable; created if ``create``."""
    out = Path(path)
    if str(path) == "":
        raise OutputPathError(f"{option}: empty path")
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"{option} {out}: exists and is not a directory")
    base = _nearest_existing(out.absolute())
    if not base.is_dir():
        raise OutputPathError(f"{option} {out}: {base} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {out}: {base} is not writable")
    if create:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputPathError(f"{option} {out}: cannot create it ({exc.strerror or exc})") from None
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputPathError(f"{option} {out}: not writable")
    return out


def check_out_file(path: str | os.PathLike, option: str = "-o") -> Path:
    """``path`` as an output file: not a directory, its directory existing (or creatable) and writable."""
    out = Path(path)
    if str(path) == "":
        raise OutputPathError(f"{option}: empty path")
    if out.is_dir():
        raise OutputPathError(f"{option} {out}: is a directory")
    if out.exists() and not os.access(out, os.W_OK):
        raise OutputPathError(f"{option} {out}: not writable")
    check_out_dir(out.parent if str(out.parent) else Path("."), option=f"{option} {out}: directory")
    return out


def default_out_dir(name: str, root: Path = DEFAULT_ROOT) -> Path:
    """``runs/<name>``; a name that would leave ``runs/`` (``..``, ``/``, absolute) is refused."""
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name or name.startswith("~"):
        raise OutputPathError(f"scenario name {name!r}: not usable as a directory name under {root}/ "
                              f"(give --out, or a name without '/' or '..')")
    out = root / name
    if root.resolve() not in out.resolve().parents:
        raise OutputPathError(f"scenario name {name!r}: {out} would be outside {root}/ (give --out)")
    return out
