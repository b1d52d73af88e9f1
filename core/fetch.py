"""One way to find, check and download the files the harness needs (task data in `core.assets`, VLM weights in
`vlm.backbones.weights`), so both follow one lookup order, one check and one set of messages.

A `FileTable` holds `FileSpec` entries and what they share. `FileTable.locate` looks at an explicit path, the entry's
environment variable, the table's override folder, a copy shipped in an installed package, then the cache
``$MVR_HARNESS_CACHE/<kind>/`` (default ``~/.cache/mvr-harness``); an explicit path or a set variable naming no file
is an error at once. A file found is checked (`verify`: sha256 where known, else size; and its fetch-time sidecar
record); a missing one raises `MissingFileError`, naming every place tried and the fetch command. `FileTable.fetch`
downloads (a URL with a progress bar, or the Hugging Face hub), verifies, and only then puts the file in place.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
import urllib.request
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

CACHE_ENV = "MVR_HARNESS_CACHE"


def cache_root() -> Path:
    """The harness cache root: ``$MVR_HARNESS_CACHE`` or ``~/.cache/mvr-harness``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mvr-harness"


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in blocks (assets, weights and checkpoint files all use this one)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=64)
def _digest(path: str, size: int, mtime_ns: int) -> str:
    return sha256_file(Path(path), 1 << 22)


def file_digest(path: Path) -> str:
    """sha256 of ``path``, hashed once per file version (path, size, mtime) in a process."""
    return _digest(str(path.resolve()), path.stat().st_size, path.stat().st_mtime_ns)


@dataclass(frozen=True, kw_only=True)
class FileSpec:
    """One file of a table: where it comes from, what it must be, what it is for, and where it is kept."""

    kind: str
    """Its table (``assets``, ``weights``): the cache folder ``<cache>/<kind>/<folder>`` and ``harness <kind>``."""
    name: str
    filename: str
    folder: str = ""
    description: str
    licence: str = ""
    url: str | None = None
    """Direct download URL (None: from the Hugging Face hub)."""
    repo_id: str | None = None
    """Hugging Face hub repository (None with no ``url``: the table's ``hub_repo`` finds it at fetch time)."""
    revision: str | None = None
    sha256: str | None = None
    """Exact sha256, checked on every load and download when known."""
    size: int | None = None
    """Exact size in bytes, checked when known and no sha256 is."""
    approx_size: int | None = None
    """Expected size within ``tolerance`` (parameters x 4 bytes for fp32 weights); a download off by more warns."""
    tolerance: float = 0.10
    env_var: str | None = None
    """A variable holding this file's path, looked at before any copy of the harness's own."""
    alt_filenames: tuple[str, ...] = ()
    """Other names the same file may be kept under (e.g. open_clip's .bin beside .safetensors)."""
    shipped: bool = False
    """True: a copy ships with mvr-harness (a missing one is a broken install)."""

    @property
    def relpath(self) -> str:
        return f"{self.folder}/{self.filename}" if self.folder else self.filename

    @property
    def cache_folder(self) -> Path:
        return cache_root() / self.kind / self.folder

    @property
    def cache_path(self) -> Path:
        return self.cache_folder / self.filename

    @property
    def cache_paths(self) -> list[Path]:
        return [self.cache_folder / f for f in (self.filename, *self.alt_filenames)]

    @property
    def fetch_command(self) -> str:
        return f"harness {self.kind} fetch {self.name}"

    @property
    def source(self) -> str:
        if self.url:
            return self.url
        if self.repo_id:
            return f"hf://{self.repo_id}/{self.filename}"
        return "(hub repository found at fetch time)"


class FetchError(RuntimeError):
    """A file that cannot be used: an unknown name, wrong bytes, a failed download."""


class MissingFileError(FetchError):
    """No file in any place looked; the message names each place tried and the command that fetches it."""

    def __init__(self, message: str, *, name: str, tried: list[str], fetch_command: str,
                 points_nowhere: bool = False) -> None:
        super().__init__(message)
        self.name, self.tried, self.fetch_command = name, tried, fetch_command
        self.points_nowhere = points_nowhere
        """True: an explicit path or a set variable names no file (a download would not be used)."""

    def __str__(self) -> str:
        return str(self.args[0])


def verify(spec: FileSpec, path: Path, digest: str | None = None) -> str | None:
    """What in ``path`` contradicts ``spec`` (its sha256 where known, else its exact size), or None."""
    if spec.sha256 is not None:
        digest = digest or file_digest(path)
        return None if digest == spec.sha256.lower() else f"sha256 {digest}, expected {spec.sha256}"
    size = path.stat().st_size
    if spec.size is not None and size != spec.size:
        return f"{size} bytes, expected {spec.size}"
    return None


def sidecar(path: Path) -> Path:
    """The ``<file>.json`` record of a downloaded file whose sha256 the table does not know."""
    return path.with_name(path.name + ".json")


@dataclass(frozen=True, kw_only=True)
class FileTable:
    """A table of files of one kind and what they share: wording, error types, override places, hub lookup."""

    kind: str
    noun: str
    title: str
    """What the files are, for ``harness <kind> --help``."""
    subject: str
    """How a missing file is named, formatted with ``name`` (``"asset {name!r}"``)."""
    entries: Mapping[str, FileSpec]
    lookup: Callable[[str], FileSpec]
    """Name -> entry; an unknown name raises, naming the valid ones."""
    error: type[FetchError]
    missing: type[MissingFileError]
    explicit_flag: str
    """The ``harness <kind> path`` flag giving an explicit path (named in the missing-file hint)."""
    file_noun: str = "file"
    folder_env: str | None = None
    """A variable naming a folder that holds files at their ``relpath`` (a user's override folder)."""
    shipped_where: str = "package data"
    shipped_copy: Callable[[FileSpec], Path | str | None] | None = None
    """Entry -> the path of its copy inside an installed package, a note saying why there is none, or None."""
    hub_repo: Callable[[FileSpec], str] | None = None
    alternates: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Names that stand for several entries, looked for in turn (viclip-l: its .pth, then its -hf file)."""
    check_overrides: bool = True
    """False: a file given by an explicit path or its variable is used unchecked (a user's own weights)."""
    nowhere: str | None = None
    """Message for an explicit path that names no file (``where``, ``name``, ``path``); None: the missing form."""

    def spec(self, name: str) -> FileSpec:
        return self.lookup(name)

    def missing_error(self, spec: FileSpec, tried: list[str], *, name: str | None = None, nowhere: bool = False,
                      text: str | None = None) -> MissingFileError:
        """The missing-file error for ``spec`` (or the name ``name`` standing for it): each place tried, the fix."""
        name = name or spec.name
        if text is None:
            if nowhere:
                fix = f"Download it with: {spec.fetch_command}"
            else:
                lead = ("Its shipped copy is missing (a broken install: reinstall mvr-harness), or download it with: "
                        if spec.shipped else "Download it with: ")
                fix = f"{lead}{spec.fetch_command}  {self._override_hint(spec)}"
            text = f"{self.subject.format(name=name)} not found. Tried: {'; '.join(tried)}. {fix}"
        return self.missing(text, name=name, tried=tried, fetch_command=spec.fetch_command, points_nowhere=nowhere)

    def _override_hint(self, spec: FileSpec) -> str:
        if spec.env_var:
            return f"(or point ${spec.env_var} or {self.explicit_flag} at an existing file)"
        if self.folder_env:
            return f"(or set ${self.folder_env} to a folder holding {spec.relpath})"
        return f"(or give {self.explicit_flag} an existing file)"

    def _given(self, spec: FileSpec, path: Path, where: str) -> Path:
        """A file given by an explicit path or a variable; one that is not a file is an error at once."""
        if path.is_file():
            return self.check(spec, path) if self.check_overrides else path
        if path.is_dir():
            names = (spec.filename, *spec.alt_filenames)
            inside = next((path / n for n in names if (path / n).is_file()), None)
            hint = f"; it holds {inside}: give that path" if inside else ""
            why = f"is a directory; expected the {self.file_noun} itself, e.g. {' or '.join(names)}{hint}"
        else:
            why = "no such file"
        text = self.nowhere.format(where=where, name=spec.name, path=path) if self.nowhere else None
        raise self.missing_error(spec, [f"{path} ({where}: {why})"], nowhere=True, text=text)

    def check(self, spec: FileSpec, path: Path) -> Path:
        """``path`` if nothing known contradicts it (its sidecar record, then `verify`), else the table's error."""
        record = json.loads(sidecar(path).read_text()) if sidecar(path).is_file() else {}
        size = path.stat().st_size
        if record.get("size") is not None and size != record["size"]:
            raise self.error(f"{path} is {size} bytes but was {record['size']} when fetched (truncated or "
                             f"replaced?); delete it and run: {spec.fetch_command}")
        problem = verify(spec, path)
        if problem:
            raise self.error(f"{path} is not {self.noun} {spec.name!r}: {problem} (replace it, or re-download "
                             f"with: {spec.fetch_command})")
        return path

    def locate(self, name: str, explicit: str | os.PathLike | None = None) -> tuple[str, Path]:
        """(where, checked path) of entry ``name``: explicit path, its variable, the override folder, the shipped
        copy, the cache; `MissingFileError` when none holds it."""
        spec = self.spec(name)
        if explicit:
            return "explicit path", self._given(spec, Path(explicit).expanduser(), "explicit path")
        tried: list[str] = []
        if spec.env_var:
            if value := os.environ.get(spec.env_var):
                return f"${spec.env_var}", self._given(spec, Path(value).expanduser(), f"from ${spec.env_var}")
            tried.append(f"${spec.env_var} (not set)")
        places: list[tuple[str, Path]] = []
        if self.folder_env:
            if value := os.environ.get(self.folder_env):
                places.append((f"${self.folder_env}", Path(value).expanduser() / spec.relpath))
            else:
                tried.append(f"${self.folder_env} (not set)")
        shipped = self.shipped_copy(spec) if self.shipped_copy else None
        if isinstance(shipped, str):
            tried.append(shipped)
        elif shipped is not None:
            places.append((self.shipped_where, shipped))
        places += [("cache", p) for p in spec.cache_paths]
        for where, path in places:
            if path.is_file():
                return where, self.check(spec, path)
            tried.append(f"{path} ({where})")
        raise self.missing_error(spec, tried)

    def resolve(self, name: str, explicit: str | os.PathLike | None = None, download: bool = False) -> Path:
        """The file ``name`` stands for (each of its `alternates` in turn); ``download=True`` fetches the first
        into the cache when none is found, unless an explicit path or a set variable names no file."""
        names = self.alternates.get(name, (name,))
        if explicit:
            return self.locate(names[0], explicit)[1]
        tried: list[str] = []
        for n in names:
            try:
                return self.locate(n)[1]
            except MissingFileError as err:
                if err.points_nowhere:
                    raise
                tried += err.tried
        if download:
            return self.fetch(names[0])
        raise self.missing_error(self.spec(names[0]), tried, name=name)

    def fetch(self, name: str, *, url: str | None = None, force: bool = False, progress: bool = True) -> Path:
        """Download ``name`` into the cache (``url``, else its URL, else the hub), verify it, and return its path.

        A valid cached copy is kept unless ``force`` or ``url``; a damaged one is replaced. Where the table knows no
        sha256, the measured size and sha256 go to the file's sidecar, which later loads check.
        """
        spec = self.spec(name)
        if not force and url is None:
            for path in spec.cache_paths:
                if path.is_file():
                    try:
                        return self.check(spec, path)
                    except FetchError:
                        path.unlink()
                        sidecar(path).unlink(missing_ok=True)
        source = url or spec.url
        if source:
            path, digest = self._download_url(spec, source, progress)
        else:
            path, digest, source = self._download_hub(spec)
        size = path.stat().st_size
        if spec.approx_size and abs(size - spec.approx_size) > spec.tolerance * spec.approx_size:
            warnings.warn(f"{path}: {size / 1e6:.1f} MB, expected about {spec.approx_size / 1e6:.1f} MB for "
                          f"{spec.name}", stacklevel=2)
        if spec.sha256 is None:
            sidecar(path).write_text(json.dumps({"name": spec.name, "size": size, "sha256": digest, "source": source,
                                                 "fetched_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, indent=2))
        return path

    def _download_url(self, spec: FileSpec, url: str, progress: bool) -> tuple[Path, str]:
        """Stream ``url`` to a temporary file beside the destination, verify it, rename it into place."""
        dest = spec.cache_path
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".part")
        tmp = Path(tmp_name)
        try:
            h = hashlib.sha256()
            try:
                with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url) as resp:  # noqa: S310
                    total = int(resp.headers.get("Content-Length") or 0) or spec.size or spec.approx_size or 0
                    bar = progress_bar(total, dest.name) if progress else _PlainBar(total, dest.name, quiet=True)
                    while block := resp.read(1 << 20):
                        out.write(block)
                        h.update(block)
                        bar.update(len(block))
                    bar.close()
            except (OSError, ValueError) as err:  # no network, a bad or malformed URL, a full disk
                raise self.error(f"download of {spec.name!r} from {url} failed: {err}; nothing was saved") from err
            problem = verify(spec, tmp, h.hexdigest())
            if problem:
                raise self.error(f"download of {spec.name!r} from {url} has {problem}; nothing was saved")
            os.chmod(tmp, 0o644)
            os.replace(tmp, dest)
        finally:
            tmp.unlink(missing_ok=True)
        return dest, h.hexdigest()

    def _download_hub(self, spec: FileSpec) -> tuple[Path, str, str]:
        """Fetch the first of ``spec``'s file names its hub repository has into the cache folder, verified."""
        repo = spec.repo_id or (self.hub_repo(spec) if self.hub_repo else None)
        if not repo:
            raise self.error(f"{self.noun} {spec.name!r} has no URL and no hub repository to download from")
        folder = spec.cache_folder
        folder.mkdir(parents=True, exist_ok=True)
        errors = []
        for filename in (spec.filename, *spec.alt_filenames):
            try:
                got = hub_download(repo, filename, spec.revision, folder)
            except ImportError:
                raise
            except Exception as err:  # the hub's not-found errors differ between huggingface_hub versions
                errors.append(f"{filename}: {err}")
                continue
            dest, source = folder / filename, f"hf://{repo}/{filename}"
            if got.resolve() != dest.resolve():
                shutil.copyfile(got, dest)
            digest = sha256_file(dest, 1 << 22)
            problem = verify(spec, dest, digest)
            if problem:
                dest.unlink(missing_ok=True)
                raise self.error(f"download of {spec.name!r} from {source} has {problem}; nothing was saved")
            return dest, digest, source
        raise self.error(f"could not download {spec.name!r} from hf://{repo}: {'; '.join(errors)}")


def hub_download(repo_id: str, filename: str, revision: str | None, folder: Path) -> Path:
    """One file of a Hugging Face hub repository into ``folder`` (``huggingface_hub``, with its progress bar)."""
    try:
        from huggingface_hub import hf_hub_download
    except ImportError as e:
        raise ImportError("fetching from the Hugging Face hub needs huggingface_hub: "
                          "pip install huggingface_hub") from e
    return Path(hf_hub_download(repo_id=repo_id, filename=filename, revision=revision, local_dir=str(folder)))


class _PlainBar:
    """A minimal progress line on stderr where tqdm is not installed (``quiet``: none at all)."""

    def __init__(self, total: int, desc: str, quiet: bool = False) -> None:
        self.total, self.desc, self.n, self.quiet = total, desc, 0, quiet

    def update(self, n: int) -> None:
        self.n += n
        pct = 100.0 * self.n / self.total if self.total else 0.0
        if not self.quiet:
            print(f"\r{self.desc}: {self.n}/{self.total} bytes ({pct:.0f}%)", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if not self.quiet:
            print(file=sys.stderr)


def progress_bar(total: int, desc: str) -> Any:
    """A download progress bar: tqdm's where installed, else a plain line on stderr."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _PlainBar(total, desc)
    return tqdm(total=total or None, unit="B", unit_scale=True, desc=desc)
