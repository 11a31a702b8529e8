"""The report folder: fdi writes only where it may and replaces only what it wrote.

A report folder carries a marker file, :data:`MARKER`, listing the files fdi wrote into it. An
existing folder given to ``fdi design --out`` or used by ``fdi batch`` is replaced only when

* it is empty, or
* every entry in it is listed in its marker, or
* it has no marker but holds nothing but the files of a report written before the marker existed
  (``result.json`` written by fdi, ``report.md``, ``report.html``, ``*.png``).

Anything else — a user's file, a sub-folder, a marker that does not list an entry — is refused with
exit 2 naming the entries, before any computation (:func:`check_out_folder`) and again just before
the rename (:func:`replace_folder`), so that nothing fdi did not write is ever deleted.

The report is written into a temporary sibling ``.NAME.tmp-PID-XXXX`` (:func:`temporary_folder`) and
renamed onto the target when complete. Temporary siblings whose process is no longer alive (a killed
run) are removed on the next write into the same parent folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from fdi_cli.errors import UsageError

#: Marker file of a report folder: JSON ``{"fdi": version, "files": [names fdi wrote]}``.
MARKER = ".fdi-report"
#: Files a report written before the marker existed may hold (see the module docstring).
_LEGACY_FILES = re.compile(r"(result\.json|report\.md|report\.html|[A-Za-z0-9_.\-]+\.png)\Z")
#: Longest file name most file systems accept (bytes); the temporary sibling adds its suffix.
NAME_MAX = 255
_TMP_SUFFIX = ".tmp-{pid}-"
_TMP_RESERVE = 32  # ".tmp-" + a pid + "-" + tempfile's 8 random characters, with room to spare


def _refuse(folder: Path, why: str) -> UsageError:
    return UsageError(f"report folder {folder}: {why}")


def _name_limit(parent: Path) -> int:
    try:
        return os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def _existing_ancestor(folder: Path) -> Path:
    p = folder.absolute()
    while not os.path.exists(p):  # unlike Path.exists, False (not OSError) for an over-long name
        if p.parent == p:
            break
        p = p.parent
    return p


def foreign_entries(folder: Path) -> list[str]:
    """Entries of the existing folder ``folder`` that fdi did not write (empty: safe to replace)."""
    entries = sorted(e.name for e in folder.iterdir())
    marker = folder / MARKER
    if marker.is_file():
        try:
            listed = set(json.loads(marker.read_text(encoding="utf-8"))["files"])
        except (OSError, ValueError, KeyError, TypeError):
            listed = set()
        return [e for e in entries if e != MARKER and (e not in listed or (folder / e).is_dir())]
    if not _is_legacy_report(folder):
        return entries
    return [e for e in entries if not (_LEGACY_FILES.match(e) and (folder / e).is_file())]


def _is_legacy_report(folder: Path) -> bool:
    try:
        res = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(res, dict) and {"spec", "design", "requirements_met"} <= res.keys()


def check_out_folder(folder) -> Path:
    """Refuse (:class:`~fdi_cli.errors.UsageError`, exit 2) a report folder fdi may not write.

    Checked: the folder is not a file and holds nothing fdi did not write (module docstring); its
    first existing ancestor is a writable folder (not a file); its name fits the file system.
    Returns ``folder`` as a :class:`~pathlib.Path`.
    """
    folder = Path(folder)
    ancestor = _existing_ancestor(folder)
    limit = _name_limit(ancestor if ancestor.is_dir() else ancestor.parent)
    for part in folder.absolute().relative_to(ancestor).parts or (folder.name,):
        if len(part.encode()) + _TMP_RESERVE > limit:
            raise _refuse(Path(folder.name[:40] + "…"),
                          f"the name has {len(part.encode())} bytes; the file system allows {limit} (fdi needs "
                          f"{_TMP_RESERVE} more for its temporary folder): use a shorter --out or spec name")
    if folder.exists() and not folder.is_dir():
        raise _refuse(folder, "exists and is not a folder")
    if folder.is_dir():
        foreign = foreign_entries(folder)
        if foreign:
            shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise _refuse(folder, f"holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} that fdi did "
                                  f"not write ({shown}); fdi replaces only its own reports: choose another --out "
                                  "or move those files")
    if not ancestor.is_dir():
        raise _refuse(folder, f"{ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise _refuse(folder, f"cannot write in {ancestor}")
    return folder


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: Path) -> list[Path]:
    """Remove temporary siblings of ``folder`` left by fdi processes that are no longer alive."""
    removed = []
    pattern = re.compile(re.escape(f".{folder.name}") + r"\.(tmp-(\d+)-[^/]+|old-(\d+))\Z")
    if not folder.parent.is_dir():
        return removed
    for p in folder.parent.iterdir():
        m = pattern.match(p.name)
        if m and p.is_dir() and not _alive(int(m.group(2) or m.group(3))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def temporary_folder(folder: Path) -> Path:
    """A new temporary sibling of ``folder`` to write a report into (stale ones removed first)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(folder)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}{_TMP_SUFFIX.format(pid=os.getpid())}",
                                dir=folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # mkdtemp's 0700 would make the report private to its writer
    return tmp


def replace_folder(tmp: Path, folder: Path, version: str) -> None:
    """Write the marker into ``tmp`` and rename it onto ``folder``, replacing an fdi report there.

    The folder is checked again (:func:`check_out_folder`): a file put there while the design ran
    is not deleted.
    """
    files = sorted(e.name for e in tmp.iterdir())
    (tmp / MARKER).write_text(json.dumps({"fdi": version, "files": files}, indent=1) + "\n", encoding="utf-8")
    check_out_folder(folder)
    if not folder.exists():
        tmp.rename(folder)
        return
    old = folder.with_name(f".{folder.name}.old-{os.getpid()}")
    if old.exists():
        shutil.rmtree(old)
    folder.rename(old)
    tmp.rename(folder)
    shutil.rmtree(old)
