"""The files a Monte Carlo suite's scenario is built from, and their identity.

A scenario is more than its main file: ``<include>`` files are compiled into the same model,
and mesh, texture, height-field and skin files are read from disk. :func:`read_scenario_source`
collects them, in the order the scenario loader meets them (the includes are found by the
loader's own markup reader, so both agree on what a file includes), into a
:class:`ScenarioSource`. Its :attr:`~ScenarioSource.sha256` identifies the suite's model
(``suite.json``, the learned-policy cache key), :meth:`~ScenarioSource.file_hashes` names
which file changed when a resume is refused, and :meth:`~ScenarioSource.load` rebuilds the
exact model in a worker that does not have the files (a Dask worker on another machine).
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from harness.scenario import Scenario, load_scenario
from harness.scenario.findings import Findings
from harness.scenario.markup import read_markup

__all__ = ["ScenarioSource", "read_scenario_source"]

# elements whose file= MuJoCo reads from disk, and the <compiler> folder each is relative to
_ASSET_FOLDERS = {
    "mesh": "meshdir",
    "skin": "meshdir",
    "hfield": "meshdir",
    "texture": "texturedir",
}


@dataclass(frozen=True)
class ScenarioSource:
    """A scenario's files: ``files[0]`` is the main file, then every included and asset file.

    Attributes
    ----------
    path : str
        The main file's path as given.
    files : tuple of (str, bytes)
        ``(name, content)`` in the loader's order; names are relative to the main file's folder
        (an asset outside that folder keeps its absolute path).
    """

    path: str
    files: tuple[tuple[str, bytes], ...] = field(repr=False)

    @property
    def sha256(self) -> str:
        """The model's identity: the SHA-256 of the main file alone when nothing is included
        (the hash earlier versions stored), else of every file's name and content in order.
        """
        if len(self.files) == 1:
            return hashlib.sha256(self.files[0][1]).hexdigest()
        digest = hashlib.sha256()
        for name, content in self.files:
            encoded = name.encode()
            digest.update(len(encoded).to_bytes(8, "big") + encoded)
            digest.update(len(content).to_bytes(8, "big") + content)
        return digest.hexdigest()

    def file_hashes(self) -> dict[str, str]:
        """``{name: sha256}`` of every file but the main one (included and asset files)."""
        return {name: hashlib.sha256(content).hexdigest() for name, content in self.files[1:]}

    def load(self) -> Scenario:
        """The scenario: from ``path`` when the files there are still these, else from a
        temporary copy of these files (same layout).
        """
        return _load(self)


def _asset_files(main: Path, elements: list) -> list[Path]:
    folder = main.resolve().parent
    compiler: dict[str, str] = {}
    for element in elements:
        if element.tag == "compiler":
            compiler.update(element.attributes)
    found: list[Path] = []
    for element in elements:
        setting = _ASSET_FOLDERS.get(element.tag)
        if setting is None:
            continue
        subfolder = compiler.get(setting, compiler.get("assetdir", ""))
        # file=, and a cube texture's fileright= ... fileback=
        names = [v for k, v in element.attributes.items() if k.startswith("file") and v]
        for name in names:
            candidate = Path(name) if Path(name).is_absolute() else folder / subfolder / name
            if candidate.is_file():  # a missing asset is the loader's to report
                found.append(candidate.resolve())
    return found


def read_scenario_source(path: str | Path) -> ScenarioSource:
    """Read the main file at ``path`` and every file it includes or reads as an asset.

    A file that cannot be read (or an include the loader would refuse) is left out: loading
    the scenario then reports it, with the loader's message.
    """
    main = Path(path)
    try:
        files = [(main.name, main.read_bytes())]
    except OSError:
        return ScenarioSource(str(path), ((main.name, b""),))
    found = Findings()
    elements = read_markup(main, found)
    folder = main.resolve().parent
    names = list(dict.fromkeys(e.file for e in elements if e.file != main.name))
    paths = [folder / name for name in names] + _asset_files(main, elements)
    seen: set[str] = set()
    for file in paths:
        resolved = file.resolve()
        name = (
            str(resolved.relative_to(folder)) if resolved.is_relative_to(folder) else str(resolved)
        )
        if name in seen or name == main.name:
            continue
        seen.add(name)
        try:
            files.append((name, resolved.read_bytes()))
        except OSError:
            continue
    return ScenarioSource(str(path), tuple(files))


@lru_cache(maxsize=4)
def _load(source: ScenarioSource) -> Scenario:
    local = Path(source.path)
    if local.is_file() and read_scenario_source(local).sha256 == source.sha256:
        return load_scenario(local)
    with tempfile.TemporaryDirectory(prefix="mtepp-") as folder:
        root = Path(folder)
        for name, content in source.files:
            if Path(name).is_absolute():
                continue  # an asset outside the scenario's folder is read where it is
            copy = root / name
            copy.parent.mkdir(parents=True, exist_ok=True)
            copy.write_bytes(content)
        return load_scenario(root / source.files[0][0])
