"""Safe output: every file and folder tunedimpact writes, replaces or deletes goes through here.

The rules (the user guide's "Output safety" section says the same for users):

* An output path is checked *before* any computation (:func:`check_file`, :func:`check_folder`,
  :func:`check_store`): its parent folder exists and is writable, its suffix fits the format,
  a folder is not given where a file is expected or the other way round.
* tunedimpact replaces or deletes only what it wrote itself. A single file (netCDF, PNG, PDF,
  SVG, Markdown, HTML) that already exists is replaced only if it carries tunedimpact's
  signature (:func:`written_by_us`); a study store is recognised by its marker, the
  attribute :data:`STORE_MARKER` of its root group (in the store's ``zarr.json``); a
  ``reproduce`` folder by its manifest :data:`MANIFEST`, which lists the files written there. ``.``, ``~``, ``/``, the home and the current directory (and the
  folders above them) are never an output folder.
* Replacement is atomic: the new file (or store) is written beside the old one under a
  temporary name and renamed over it only when complete, so an interruption or failure
  midway leaves the old result as it was.
* Files get the permissions of the user's umask (``0o666 & ~umask``), as ``open()`` would
  give them; temporary files from :func:`tempfile.mkstemp` would otherwise stay ``0600``.
* Interrupts: :func:`install_signal_handlers` makes SIGINT and SIGTERM raise
  :class:`Interrupted` (exit code 130 / 143); :func:`hold_interrupts` defers them out of
  sections that must not be torn (a block being stored, a Dask call in progress).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .structures.parameters import ParameterError

__all__ = [
    "MANIFEST",
    "STORE_MARKER",
    "SIGNATURE",
    "Interrupted",
    "OutputError",
    "allow_interrupts",
    "atomic_path",
    "check_file",
    "check_folder",
    "check_store",
    "file_mode",
    "hold_interrupts",
    "image_metadata",
    "install_signal_handlers",
    "interrupt_caught",
    "interrupt_cause",
    "interrupt_pending",
    "read_manifest",
    "remove_store",
    "store_marker_attrs",
    "saved",
    "take_interrupt",
    "write_manifest",
    "store_marker",
    "write_text",
    "written_by_us",
]

#: Attribute of every study store's root group (kept in the store's own ``zarr.json``, so that
#: Zarr readers see nothing foreign in the folder): tool, version, spec digest.
STORE_MARKER = "tunedimpact_store"
#: Manifest of a ``reproduce`` folder (JSON: the files written and their inputs' digests).
MANIFEST = ".tunedimpact-manifest.json"
#: What tunedimpact writes into each file's metadata (netCDF attribute ``created_by``, image
#: ``Software``/``Creator``), so that it can tell its own files from a user's.
SIGNATURE = "tunedimpact"

#: Suffixes allowed per output format.
FORMATS: dict[str, tuple[str, ...]] = {
    "netcdf": (".nc",),
    "image": (".png", ".pdf", ".svg"),
    "zarr": (".zarr",),
}


class OutputError(ParameterError):
    """An output path that cannot or must not be used; reported as one line (exit code 2).

    Parameters
    ----------
    option : str
        The option or argument that gave the path (``--out``).
    value : path
        The path as given.
    allowed : str
        What would be accepted.
    problem : str
        What is wrong with it.
    """

    def __init__(self, option: str, value: Any, allowed: str, *, problem: str = "is refused"):
        super().__init__(option, str(value), allowed, problem=problem)


class Interrupted(KeyboardInterrupt):
    """The command was interrupted by SIGINT (exit code 130) or SIGTERM (143).

    A :class:`KeyboardInterrupt`, so code that cleans up on Ctrl-C does so for SIGTERM too.
    Long-running functions re-raise it with ``detail`` saying what was saved.

    Parameters
    ----------
    detail : str
        What is saved, e.g. ``"12/16 blocks saved in fig11.zarr; run the same command to
        resume"``.
    code : int
        Exit code: 128 + the signal number (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, detail: str = "", code: int = 130):
        super().__init__(detail)
        self.detail = detail
        self.code = code


# -- interrupts --------------------------------------------------------------------------
_hold_depth = 0
_pending: int | None = None  # exit code of a signal that arrived while held
_unhandled = 0  # signals raised as Interrupted and not yet caught by our code
_RESEND_S = 0.5


def _on_signal(signum, _frame) -> None:
    global _pending, _unhandled
    code = 128 + int(signum)
    if _hold_depth > 0:
        if _pending is None:
            _pending = code
        return
    # The exception may land in a finalizer or weakref callback, where Python prints it
    # ("Exception ignored in ...") and goes on: unless our code has caught it by then, the
    # signal is sent again.
    _unhandled += 1
    timer = threading.Timer(_RESEND_S, _resend, args=(int(signum), _unhandled))
    timer.daemon = True
    timer.start()
    raise Interrupted(code=code)


def _resend(signum: int, token: int) -> None:
    if _unhandled == token:
        os.kill(os.getpid(), signum)


def interrupt_caught() -> None:
    """Say that an :class:`Interrupted` reached code that handles it (no resend needed).

    Called where an interrupt is turned into its message: the study and ``reproduce`` loops
    and the CLI's entry point.
    """
    global _unhandled
    _unhandled = 0


def install_signal_handlers() -> Callable[[], None]:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` (codes 130 and 143).

    Only possible in the main thread; elsewhere nothing is changed.

    Returns
    -------
    callable
        Restores the previous handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    import sys

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    hook = sys.unraisablehook

    def quiet_hook(unraisable) -> None:
        # an interrupt that landed in a finalizer: it is sent again, so no traceback here
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            hook(unraisable)

    sys.unraisablehook = quiet_hook

    def restore() -> None:
        interrupt_caught()  # no resend once these handlers are gone
        for s, h in previous.items():
            signal.signal(s, h)
        sys.unraisablehook = hook

    return restore


def interrupt_pending() -> int | None:
    """The exit code of a signal held by :func:`hold_interrupts`, or None.

    Returns
    -------
    int or None
    """
    return _pending


@contextlib.contextmanager
def hold_interrupts(*, swallow: bool = False) -> Iterator[None]:
    """Defer SIGINT/SIGTERM to the end of the block, then raise :class:`Interrupted`.

    Inside, a signal only sets :func:`interrupt_pending` (a polling loop may check it and
    stop early). Outside the main thread this does nothing. When the CLI's handlers are not
    installed (a library call), SIGINT is handled this way inside the block too and SIGTERM
    keeps its own disposition.

    Parameters
    ----------
    swallow : bool
        Drop a signal that arrives inside instead of raising it at the end (for clean-up
        that already runs because of an interrupt: a second Ctrl-C must not cut it short).
    """
    global _hold_depth, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    installed = None
    if _hold_depth == 0 and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        installed = signal.signal(signal.SIGINT, _on_signal)
    _hold_depth += 1
    try:
        yield
    finally:
        _hold_depth -= 1
        if installed is not None:
            signal.signal(signal.SIGINT, installed)
        if _hold_depth == 0 and _pending is not None:
            code, _pending = _pending, None
            if not swallow:
                raise Interrupted(code=code)


@contextlib.contextmanager
def allow_interrupts() -> Iterator[None]:
    """Inside a :func:`hold_interrupts` block, let signals raise at once again.

    For work that may be cut anywhere (a computation whose result is not stored yet). A
    signal held before entering is raised on entry.
    """
    global _hold_depth, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    depth, _hold_depth = _hold_depth, 0
    try:
        if _pending is not None:
            code, _pending = _pending, None
            raise Interrupted(code=code)
        yield
    finally:
        _hold_depth = depth


def take_interrupt() -> Interrupted | None:
    """The held signal as an :class:`Interrupted` (and no longer held), or None.

    Returns
    -------
    Interrupted or None
    """
    global _pending
    if _pending is None:
        return None
    code, _pending = _pending, None
    return Interrupted(code=code)


def interrupt_cause(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The interrupt behind ``exc``: ``exc`` itself or one it was raised from, or None.

    A signal handler that raises while compiled (Numba) code calls back into Python does not
    surface as the interrupt itself but as a ``SystemError`` ("returned a result with an
    exception set") chained to it; such an error is the interrupt, not a failure.

    Parameters
    ----------
    exc : BaseException or None
        The exception caught.

    Returns
    -------
    KeyboardInterrupt or None
        The first :class:`KeyboardInterrupt` (an :class:`Interrupted` for SIGINT/SIGTERM)
        along ``__cause__`` / ``__context__``.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


# -- what was saved (for the interrupt message) ------------------------------------------
_saved: list[Path] = []


def saved(reset: bool = False) -> list[Path]:
    """The files written by this process so far (by :func:`atomic_path`).

    Parameters
    ----------
    reset : bool
        Forget them (the CLI does so when a command starts).

    Returns
    -------
    list of Path
    """
    if reset:
        _saved.clear()
    return list(_saved)


# -- permissions -------------------------------------------------------------------------
def file_mode() -> int:
    """Permission bits a new file gets from the user's umask: ``0o666 & ~umask``.

    Returns
    -------
    int
    """
    try:  # Linux shows the umask without changing it (no race with other threads)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return 0o666 & ~int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


# -- checks ------------------------------------------------------------------------------
def _protected() -> list[Path]:
    """Folders that are never output folders: /, home, cwd (and what lies above them)."""
    out = {Path("/")}
    for p in (Path.home(), Path.cwd()):
        with contextlib.suppress(OSError):
            p = p.resolve()
            out.add(p)
            out.update(p.parents)
    return sorted(out)


def _is_protected(path: Path) -> bool:
    try:
        resolved = path.expanduser().resolve()
    except OSError:
        return False
    return resolved in _protected()


def _check_parent(path: Path, option: str) -> None:
    parent = path.parent
    if not parent.exists():
        raise OutputError(option, path, "a path in an existing folder (create "
                          f"{str(parent)!r} first)", problem="is in a folder that does not exist")
    if not parent.is_dir():
        raise OutputError(option, path, "a path in a folder",
                          problem=f"is below {str(parent)!r}, which is a file")
    if not _writable(parent):
        raise OutputError(option, path, "a path in a folder you can write to",
                          problem=f"is in {str(parent)!r}, which is not writable")


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (tried, not guessed from the mode bits,
    which say nothing for root or on a read-only file system)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".tunedimpact-probe-", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def _check_suffix(path: Path, option: str, fmt: str | None, what: str) -> None:
    if fmt is None:
        return
    allowed = FORMATS[fmt]
    if path.suffix.lower() not in allowed:
        raise OutputError(option, path, f"a {what} name ending in {' or '.join(allowed)}",
                          problem="has the wrong suffix")


def written_by_us(path: str | Path) -> bool:
    """Whether an existing file carries tunedimpact's signature.

    A file listed in its folder's manifest (:func:`read_manifest`) is ours; otherwise netCDF
    files are recognised by their ``created_by`` attribute and PNG, PDF and SVG files by the
    ``Software``/``Creator`` metadata of :func:`image_metadata`. Nothing else is.

    Parameters
    ----------
    path : path

    Returns
    -------
    bool
    """
    path = Path(path)
    if not path.is_file() or path.is_symlink():
        return False
    if path.name in read_manifest(path.parent).get("files", []):
        return True
    suffix = path.suffix.lower()
    if suffix == ".nc":
        try:
            import xarray as xr

            with xr.open_dataset(path) as ds:
                return str(ds.attrs.get("created_by", "")).startswith(SIGNATURE)
        except Exception:  # not a netCDF file we can read: not ours
            return False
    pattern = _IMAGE_SIGNATURES.get(suffix)
    if pattern is None:
        return False
    try:
        with path.open("rb") as fh:
            head = fh.read(65536)
            fh.seek(max(0, path.stat().st_size - 65536))
            tail = fh.read()
    except OSError:
        return False
    return pattern in head or pattern in tail


#: How each image format carries the signature (matplotlib's metadata keys).
_IMAGE_SIGNATURES = {
    ".png": b"tEXtSoftware\x00" + SIGNATURE.encode(),
    ".pdf": b"/Creator (" + SIGNATURE.encode(),
    ".svg": b"<dc:title>" + SIGNATURE.encode(),
}


def image_metadata(path: str | Path) -> dict[str, str]:
    """The ``metadata`` argument of ``savefig`` that signs an image as tunedimpact's.

    Parameters
    ----------
    path : path
        The image file (its suffix decides the key).

    Returns
    -------
    dict
    """
    from . import __version__

    key = "Software" if Path(path).suffix.lower() == ".png" else "Creator"
    return {key: f"{SIGNATURE} {__version__}"}


def check_file(path: str | Path, option: str, fmt: str | None = None) -> Path:
    """Check a single-file output path before any work is done.

    Parameters
    ----------
    path : path
        Where the file will be written.
    option : str
        The option that gave it, for the message (``--out``).
    fmt : str, optional
        A key of :data:`FORMATS` (``"netcdf"``, ``"image"``); the suffix must match.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        A folder where a file is expected, a wrong suffix, a missing or unwritable parent
        folder, or an existing file that tunedimpact did not write.
    """
    path = Path(path).expanduser()
    if path.is_dir():
        raise OutputError(option, path, "a file name, not a folder", problem="is a folder")
    _check_suffix(path, option, fmt, "file")
    _check_parent(path, option)
    if path.is_symlink():
        raise OutputError(option, path, "a plain file, not a symbolic link",
                          problem="is a symbolic link")
    if path.exists() and not written_by_us(path):
        raise OutputError(option, path, "a new file or one tunedimpact wrote (remove it or "
                          "choose another name)", problem="exists and was not written by "
                          "tunedimpact")
    return path


def _check_real_folder(path: Path, option: str, what: str) -> None:
    """Refuse a symbolic link, or an existing file, where ``what`` (a folder) is wanted."""
    if path.is_symlink():
        raise OutputError(option, path, "a real folder, not a symbolic link",
                          problem="is a symbolic link")
    if path.exists() and not path.is_dir():
        raise OutputError(option, path, f"{what}, not a file", problem="is a file")


def check_folder(path: str | Path, option: str, *, own: bool = False,
                 names: list[str] | None = None) -> Path:
    """Check an output folder (of figures, of a ``reproduce`` run) before any work is done.

    Parameters
    ----------
    path : path
        The folder; created later if missing (its parent must exist).
    option : str
        The option that gave it.
    own : bool
        The folder belongs to tunedimpact (``reproduce``): it is not ``.``, ``~``, ``/``, the
        home or the current directory, and an existing non-empty folder must carry the
        :data:`MANIFEST`. Otherwise (``figure``) any folder will do: only the files in
        ``names`` are written, and only tunedimpact's are replaced.
    names : list of str, optional
        Files that will be written there; any that exist must be tunedimpact's.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
    """
    path = Path(path).expanduser()
    if own and _is_protected(path):
        raise OutputError(option, path, "a folder of its own (not '.', '~', '/', your home or "
                          "the current directory, nor a folder above them)")
    _check_real_folder(path, option, "a folder")
    _check_parent(path, option)
    if path.is_dir():
        if not _writable(path):
            raise OutputError(option, path, "a folder you can write to",
                              problem="is not writable")
        if own and any(path.iterdir()) and not (path / MANIFEST).is_file():
            raise OutputError(option, path, f"a new or empty folder, or one tunedimpact "
                              f"wrote (with its {MANIFEST})", problem="is a folder with other "
                              "files in it")
        listed = set(read_manifest(path).get("files", []))
        for name in names or []:
            f = path / name
            if f.is_symlink() or f.is_dir():
                raise OutputError(option, path, f"a folder where {name} can be written",
                                  problem=f"has {name} as a link or folder")
            if f.exists() and name not in listed and not written_by_us(f):
                raise OutputError(option, path, f"a folder where {name} is new or "
                                  "tunedimpact's (move your file away)",
                                  problem=f"holds a {name} that tunedimpact did not write")
    return path


def _links_out(root: Path) -> Path | None:
    """A symbolic link under ``root`` that points outside it, if any."""
    base = root.resolve()
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            if p.is_symlink():
                target = p.resolve()
                if target != base and base not in target.parents:
                    return p
    return None


def check_store(path: str | Path, option: str, *, overwrite: bool = False,
                fmt: str | None = None) -> Path:
    """Check a study store path before any work is done.

    Parameters
    ----------
    path : path
        The Zarr folder.
    option : str
        The option that gave it.
    overwrite : bool
        The store will be replaced: it must carry the marker :data:`STORE_MARKER` and hold
        no link pointing out of it.
    fmt : str, optional
        ``"zarr"`` to require the ``.zarr`` suffix (the CLI does).

    Returns
    -------
    Path

    Raises
    ------
    OutputError
    """
    path = Path(path).expanduser()
    if _is_protected(path):
        raise OutputError(option, path, "a store folder of its own, e.g. results.zarr (not "
                          "'.', '~', '/', your home or the current directory)")
    _check_real_folder(path, option, "a store folder (Zarr)")
    _check_suffix(path, option, fmt, "store")
    _check_parent(path, option)
    if path.is_dir() and any(path.iterdir()):
        marked = store_marker(path) is not None
        if not marked and not (overwrite is False and _legacy_store(path)):
            raise OutputError(option, path, "a new path, or a store tunedimpact wrote",
                              problem="is an existing folder that is not a tunedimpact study "
                              "store")
        if overwrite:
            link = _links_out(path)
            if link is not None:
                raise OutputError(option, path, "a store without links to files outside it",
                                  problem=f"holds {str(link)!r}, a link out of the store")
    return path


def _root_attributes(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads((path / "zarr.json").read_text())
    except (OSError, ValueError):
        return {}
    attrs = meta.get("attributes", {}) if isinstance(meta, dict) else {}
    return attrs if isinstance(attrs, dict) else {}


def _legacy_store(path: Path) -> bool:
    """A store from a version before the marker: resumable, never deleted."""
    return "spec_sha256" in _root_attributes(path)


def store_marker(path: str | Path) -> dict[str, Any] | None:
    """The marker of a tunedimpact study store, or None if ``path`` is not one.

    Parameters
    ----------
    path : path
        A folder.

    Returns
    -------
    dict or None
        ``tool``, ``version``, ``kind`` and ``spec_sha256`` (the spec the store is made from).
    """
    path = Path(path)
    if path.is_symlink() or not path.is_dir():
        return None
    marker = _root_attributes(path).get(STORE_MARKER)
    if isinstance(marker, dict) and marker.get("tool") == SIGNATURE:
        return marker
    return None


def store_marker_attrs(digest: str) -> dict[str, Any]:
    """Root-group attributes that mark a new store as tunedimpact's.

    Parameters
    ----------
    digest : str
        SHA-256 of the spec the store is made from.

    Returns
    -------
    dict
        ``{STORE_MARKER: {...}}``, for ``zarr.Group.attrs.update``.
    """
    from . import __version__

    return {STORE_MARKER: {"tool": SIGNATURE, "version": __version__, "kind": "study-store",
                           "spec_sha256": digest}}


def remove_store(path: str | Path) -> None:
    """Delete a study store, only if it carries the marker and no link out of it.

    An empty folder (a store whose creation was cut short at once) is removed too.

    Parameters
    ----------
    path : path

    Raises
    ------
    OutputError
        The folder is not a tunedimpact store (nothing is removed).
    """
    path = Path(path)
    if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
        path.rmdir()
        return
    if store_marker(path) is None or _links_out(path):
        raise OutputError("store", path, "a tunedimpact study store", problem="is not removed")
    shutil.rmtree(path)


# -- manifests ---------------------------------------------------------------------------
def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of a folder tunedimpact wrote into (empty if none or unreadable).

    Parameters
    ----------
    folder : path

    Returns
    -------
    dict
        ``files`` (names written there) and whatever the writer recorded beside them.
    """
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("tool") != SIGNATURE:
        return {}
    data["files"] = [f for f in data.get("files", []) if isinstance(f, str)
                     and "/" not in f and f not in ("", ".", "..")]
    return data


def write_manifest(folder: str | Path, data: dict[str, Any]) -> None:
    """Write (atomically) the manifest of a folder.

    Parameters
    ----------
    folder : path
    data : dict
        Must contain ``files``: the names of the files tunedimpact wrote there.
    """
    from . import __version__

    write_text(Path(folder) / MANIFEST, json.dumps(
        {**data, "tool": SIGNATURE, "version": __version__}, indent=1, sort_keys=True) + "\n")


# -- atomic writing ----------------------------------------------------------------------
@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary name beside ``path``; on success it is renamed to ``path``.

    The temporary file has the same suffix (so writers that look at it pick the right
    format) and, once renamed, the permissions of the user's umask. On any error or
    interrupt the temporary file is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : path

    Yields
    ------
    Path
        Where to write.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
        _saved.append(path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file atomically, with the user's umask.

    Parameters
    ----------
    path : path
    text : str

    Returns
    -------
    Path
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
