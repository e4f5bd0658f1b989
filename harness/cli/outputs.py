"""Checks of a command's output paths, done before any work so a long run is never lost to a
path that cannot be written.

Every ``mtepp`` command that writes files (``run --json/--trajectory/--video/--frames/--plots/
--mcap``, ``reference --json/--trajectory``, ``replay --plots``) describes them as
:class:`Output` and calls :func:`check_outputs` first. It refuses, with one line naming the flag,
the path and the fix:

* a file output that is an existing folder or an existing file it may not write, or whose
  folder is missing, not a folder, or not writable (probed by creating and deleting a
  temporary file there);
* a folder output that is an existing file, or that cannot be created in its nearest existing
  folder;
* a file name whose extension the writer does not know (``--video run.avi``);
* ``-`` (standard output) where the output is not text;
* an output that is one of the command's inputs (the scenario ``FILE``, the log) or another
  output (compared as resolved paths, and with :func:`os.path.samefile` for existing files).

What is not checked: free disk space, and files that change between the check and the write.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["STDOUT", "Output", "OutputError", "check_outputs"]

STDOUT = "-"
"""The path that means standard output, for the outputs that allow it."""


class OutputError(ValueError):
    """An output path cannot be written, or would overwrite an input or another output."""


@dataclass(frozen=True)
class Output:
    """One path a command will write.

    Attributes
    ----------
    flag : str
        The option that names it, for messages (``"--json"``).
    path : str
        As the user gave it.
    folder : bool
        A folder the command fills (created if missing) rather than a file.
    suffixes : tuple of str
        The file extensions the writer knows (lower case, with the dot); empty: any.
    stdout : bool
        ``-`` means standard output.
    appended_suffix : str or None
        An extension the writer appends when the name lacks it (numpy's ``savez`` adds
        ``.npz``), so the file written is ``path + appended_suffix``.
    example : str
        A file name for messages (``"run.json"``).
    """

    flag: str
    path: str
    folder: bool = False
    suffixes: tuple[str, ...] = ()
    stdout: bool = False
    appended_suffix: str | None = None
    example: str = "out"

    @property
    def target(self) -> Path:
        """The path that will be written."""
        suffix = self.appended_suffix
        if suffix and not self.path.lower().endswith(suffix):
            return Path(self.path + suffix)
        return Path(self.path)

    @property
    def is_stdout(self) -> bool:
        """Whether the path is ``-``, standard output, where the output allows it."""
        return self.stdout and self.path == STDOUT


def _writable_folder(folder: Path, output: Output) -> None:
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise OutputError(
            f"{output.flag} {output.path}: cannot write in folder {folder} "
            f"({exc.strerror or exc}); choose a writable place"
        ) from None


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(path.anchor or ".")


def _check_file(output: Output) -> None:
    target = output.target
    if target.is_dir():  # first: a folder's "missing extension" would be the wrong fix
        example = target / output.example
        raise OutputError(
            f"{output.flag} {output.path}: is a folder; give a file name (e.g. {example})"
        )
    suffix = target.suffix.lower()
    if output.suffixes and suffix not in output.suffixes:
        raise OutputError(
            f"{output.flag} {output.path}: unknown extension {suffix or '(none)'!r}; "
            f"use one of {', '.join(output.suffixes)}"
        )
    parent = target.resolve().parent
    if not parent.is_dir():
        existing = _nearest_existing(parent)
        if existing.is_dir():
            raise OutputError(
                f"{output.flag} {output.path}: folder {parent} does not exist (create it first)"
            )
        raise OutputError(f"{output.flag} {output.path}: {existing} is a file, not a folder")
    if not target.exists():
        _writable_folder(parent, output)
    elif not os.access(target, os.W_OK):
        raise OutputError(
            f"{output.flag} {output.path}: the file exists and is not writable (remove it or "
            "choose another name)"
        )


def _check_folder(output: Output) -> None:
    folder = Path(output.path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(
            f"{output.flag} {output.path}: is a file, not a folder; give a folder name"
        )
    existing = _nearest_existing(folder.resolve())
    if not existing.is_dir():
        raise OutputError(
            f"{output.flag} {output.path}: {existing} is a file, so the folder cannot be created"
        )
    _writable_folder(existing, output)


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(
    outputs: Sequence[Output | None],
    *,
    inputs: Mapping[str, str | os.PathLike[str]] | None = None,
) -> None:
    """Check every output before the command does any work.

    Parameters
    ----------
    outputs : sequence of Output or None
        ``None`` entries (options not given) are skipped.
    inputs : mapping of str to path
        What the command reads, by the name messages use (``{"the scenario FILE": path}``).

    Raises
    ------
    OutputError
        The first problem found, naming the flag, the path and the fix.
    """
    given = [o for o in outputs if o is not None]
    for output in given:
        if output.path == "":
            raise OutputError(f"{output.flag}: the path is empty; give a file name")
        if output.path == STDOUT:
            if not output.stdout:
                raise OutputError(
                    f"{output.flag} -: cannot write to standard output; give a file name"
                )
            continue
        (_check_folder if output.folder else _check_file)(output)
        for name, path in (inputs or {}).items():
            if _same(output.target, Path(path)):
                raise OutputError(
                    f"{output.flag} {output.path}: is {name}; writing would overwrite it "
                    "(give another name)"
                )
    files = [o for o in given if not o.is_stdout]
    for k, first in enumerate(files):
        for second in files[k + 1 :]:
            if first.folder and second.folder:
                continue  # two kinds of files in one folder: distinct names
            if _same(first.target, second.target):
                raise OutputError(
                    f"{first.flag} {first.path} and {second.flag} {second.path} are the same "
                    "path; give each its own name"
                )
