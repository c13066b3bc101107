"""Output folders: a command writes only into a folder that is new, empty, or its own output.

Every hybridgen output folder holds a ``manifest.json`` naming the generator, the ``kind`` of
output (``library`` for codegen, else the command) and the ``files`` it wrote. A command may
replace such a folder of its own kind; anything else (a file, a folder holding anything else,
the current folder or one above it, a symbolic link) is refused with :class:`OutputError`
before anything is written.

The new content is written into a hidden staging folder beside OUT, then swapped in by
rename, so an interrupted run leaves the previous OUT as it was. Entries of a previous OUT
that hybridgen did not write (notes, a build folder) are carried into the new one as hard
links before the swap, so they survive it. Folders and files get the user's umask.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from . import signals
from .version import __version__

MANIFEST = "manifest.json"
HELD = (signal.SIGINT, signal.SIGTERM)  # the signals a swap holds (hybridgen.base.signals)


class OutputError(ValueError):
    """OUT cannot be written without destroying something hybridgen did not create."""

    def __init__(self, out: Path, reason: str):
        super().__init__(f"{out}: {reason}")


def _owned(out: Path) -> dict | None:
    """The manifest of a previous hybridgen output in ``out``, or None."""
    try:
        spec = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(spec, dict) or not str(spec.get("generator", "")).startswith("hybridgen "):
        return None
    return spec


def _kind(spec: dict) -> str:
    return spec.get("kind", "library")


def owned_files(spec: dict) -> set[str]:
    """The entries of a previous output that hybridgen wrote."""
    if "files" not in spec and "name" in spec:  # a library from before manifests listed their files
        name = spec["name"]
        return {MANIFEST, f"{name}.c", f"{name}.h", f"{name}.mk", "CMakeLists.txt", f"lib{name}.so"}
    return {MANIFEST, *spec.get("files", ())}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def edited(out: Path, spec: dict) -> list[str]:
    """The files of a previous output whose content is no longer what its manifest's
    ``sha256`` recorded (a file since removed is not an edit)."""
    recorded = spec.get("sha256", {})
    return [
        name
        for name, digest in sorted(recorded.items())
        if (out / name).is_file() and not (out / name).is_symlink() and sha256(out / name) != digest
    ]


def check(out: Path, kind: str, force: bool = False) -> dict | None:
    """Raise :class:`OutputError` unless ``kind`` output may be written to ``out``; return the
    previous output's manifest (None if OUT does not exist or is empty). A previous output with
    a hand-edited file is refused, unless ``force`` (the edit is then discarded)."""
    here = Path.cwd().resolve()
    if out.is_symlink():
        raise OutputError(out, "is a symbolic link; name the folder itself")
    if not out.exists():
        return None
    resolved = out.resolve()
    if resolved == here or resolved in here.parents:
        # the output replaces the folder whole, which a process inside it cannot; rerunning from
        # inside a kit is what its header's regenerate line invites, so say where to run from
        raise OutputError(
            out,
            f"is the current folder or contains it, and the output replaces that folder whole; run the "
            f"command from {resolved.parent} with --out {resolved.name}, or name a new folder",
        )
    if not out.is_dir():
        raise OutputError(out, "is a file, not a folder; name a new folder for the output")
    entries = sorted(p.name for p in out.iterdir())
    if not entries:
        return None
    spec = _owned(out)
    if spec is None:
        inside = [name for name in entries if (out / name).is_dir() and _owned(out / name) is not None]
        if inside:
            raise OutputError(
                out,
                f"holds hybridgen outputs ({', '.join(inside)}), not one output; "
                f"name a folder inside it, e.g. {out / inside[0]}",
            )
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise OutputError(
            out,
            f"is not empty ({shown}) and is not an earlier hybridgen output; " "name a new or empty folder",
        )
    if _kind(spec) != kind:
        raise OutputError(
            out, f"holds a hybridgen {_kind(spec)} output, not a {kind} output; name another folder"
        )
    changed = [] if force else edited(out, spec)
    if changed:
        raise OutputError(
            out / changed[0],
            "was edited since hybridgen wrote it (not the sha256 in manifest.json)"
            + (f", and {len(changed) - 1} more" if len(changed) > 1 else "")
            + "; move your version away, or pass --force to discard the edit",
        )
    return spec


def make_parent(out: Path) -> None:
    """Create OUT's parent folder. Where it cannot be (a read-only or another user's folder, a
    file in the path) that is an OutputError naming OUT, one line, not a traceback."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        file = next((p for p in reversed(out.parents) if p.exists() and not p.is_dir()), None)
        reason = f"{file} is a file, not a folder" if file else f"{exc.strerror} ({exc.filename})"
        raise OutputError(out, f"cannot be written: {reason}") from None


@contextmanager
def replacing(out: str | Path, kind: str, force: bool = False) -> Iterator[Path]:
    """Yield a staging folder to write ``kind`` output into; on success it replaces ``out``.

    For ``library`` output the caller writes the manifest (with its ``files`` and the ``sha256``
    of those that must stay as written); for any other kind the manifest is written here,
    listing what the caller wrote and the sha256 of each file. ``force``: see :func:`check`.
    """
    out = Path(out)
    check(out, kind, force)
    make_parent(out)
    staging = _new_folder(out.parent, f".{out.name}.", out)
    try:
        yield staging
        if kind != "library":
            files = sorted(p.name for p in staging.iterdir())
            digests = {name: sha256(staging / name) for name in files if (staging / name).is_file()}
            spec = {"generator": f"hybridgen {__version__}", "kind": kind, "files": files, "sha256": digests}
            (staging / MANIFEST).write_text(json.dumps(spec, indent=2) + "\n")
        with _uninterrupted():  # carried over and swapped whole, or not at all
            previous = check(out, kind, force)  # again: OUT may have changed while we worked
            if previous is not None:
                _carry_over(out, staging, owned_files(previous))
            _swap(staging, out)
    finally:
        with _uninterrupted():
            shutil.rmtree(staging, ignore_errors=True)


@contextmanager
def _uninterrupted() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) and SIGTERM until the block is done, then raise the first: a swap is
    never left halfway and a staging folder is always removed. Outside the main thread, signals
    are not ours."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {n: signal.signal(n, lambda number, frame: held.append(number)) for n in HELD}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if held:
        raise signals.raised_for(held[0])


def _new_folder(parent: Path, prefix: str, out: Path) -> Path:
    """A new folder in ``parent``, named for ``out`` (which a refusal names)."""
    while True:
        path = parent / f"{prefix}{secrets.token_hex(4)}.tmp"
        try:
            path.mkdir()  # mode 0777 less the umask, unlike tempfile.mkdtemp's 0700
            return path
        except FileExistsError:
            continue
        except OSError as exc:  # a folder we may not write in
            raise OutputError(out, f"cannot be written: {exc.strerror} ({parent})") from None


def _carry_over(old: Path, new: Path, owned: set[str]) -> None:
    """Hard-link every entry of ``old`` that hybridgen did not write into ``new``."""
    for entry in old.iterdir():
        if entry.name in owned:
            continue
        target = new / entry.name
        if target.exists() or target.is_symlink():
            raise OutputError(
                old,
                f"{entry.name} was not written by hybridgen and the new output has "
                "a file of that name; move it away first",
            )
        _link_tree(entry, target)


def _link_tree(source: Path, target: Path) -> None:
    if source.is_symlink():
        target.symlink_to(os.readlink(source))
    elif source.is_dir():
        target.mkdir()
        shutil.copystat(source, target)
        for child in source.iterdir():
            _link_tree(child, target / child.name)
    else:
        os.link(source, target)


def _swap(new: Path, out: Path) -> None:
    if not out.exists():
        new.rename(out)
        return
    if not any(out.iterdir()):
        new.rename(out)  # rename(2) replaces an empty folder in one step
        return
    old = _new_folder(out.parent, f".{out.name}.old.", out)
    old.rmdir()
    out.rename(old)
    new.rename(out)
    shutil.rmtree(old)


def write_file(out: Path, text: str) -> None:
    """Write ``out`` whole or not at all (a new file beside it, renamed over it), with the umask;
    its folder is created if need be."""
    make_parent(out)
    while True:
        staging = out.with_name(f".{out.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(staging, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(out, f"cannot be written: {exc.strerror} ({out.parent})") from None
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(staging, out)
    finally:
        with _uninterrupted():
            if staging.exists():
                staging.unlink()


@dataclass(frozen=True)
class Stamp:
    """The first line of a one-file output (import's arm file, mjcf's model): the sha256 of every
    line after it, inside the file's comment syntax, so a later write can tell a hand edit."""

    command: str  # "hybridgen import": who wrote the file, in the refusals
    opening: str  # the comment's opening: "# " (YAML), "<!-- " (XML)
    closing: str = ""  # and its closing: "", " -->"

    def line(self, digest: str) -> str:
        return f"{self.opening}{self.command} output, content sha256 {digest}{self.closing}"


IMPORT_STAMP = Stamp("hybridgen import", "# ")
MJCF_STAMP = Stamp("hybridgen mjcf", "<!-- ", " -->")


def mjcf_origin(path: Path) -> str | None:
    """None unless ``path`` is a MuJoCo model (its root element is <mujoco>); for one, the file
    ``hybridgen mjcf`` made it from, as its provenance comment gives it ('panda.yaml', 'ur10.urdf
    (the chain base_link -> tool0)'), or '' when that is not known. For the refusals of commands
    that want an arm file, a URDF or a generated folder, and are handed a model."""
    try:
        head = path.read_bytes()[:65536].decode(errors="replace")
    except OSError:
        return None
    root = re.search(r"<([A-Za-z_][\w.:-]*)", re.sub(r"<!--.*?-->|<\?.*?\?>", "", head, flags=re.S))
    if root is None or root[1] != "mujoco":
        return None
    made = re.search(r"GENERATED by hybridgen from (.*?), sha256", head)
    return made[1] if made else ""


def stamped(text: str, stamp: Stamp) -> str:
    """``text`` with a first line recording its sha256, so a later write can tell an edit."""
    return f"{stamp.line(hashlib.sha256(text.encode()).hexdigest())}\n{text}"


def check_stamped(out: Path, stamp: Stamp, force: bool = False) -> None:
    """Raise :class:`OutputError` unless ``out`` is new, or a :func:`stamped` file whose content
    is still what its stamp records (``force``: also when it was edited since)."""
    if out.is_symlink():
        raise OutputError(out, "is a symbolic link; name the file itself")
    if not out.exists():
        return
    if not out.is_file():
        raise OutputError(out, "is not a file; name a new file for the output")
    data = out.read_bytes()
    first, _, rest = data.partition(b"\n")
    prefix = stamp.line("").encode()[: -len(stamp.closing) or None]
    if not (first.startswith(prefix) and first.endswith(stamp.closing.encode())):
        raise OutputError(out, f"exists and was not written by {stamp.command}; name a new file")
    if not force and first.decode(errors="replace") != stamp.line(hashlib.sha256(rest).hexdigest()):
        raise OutputError(
            out,
            f"was edited since {stamp.command} wrote it (its content is not the sha256 on its first line); "
            "move your version away, or pass --force to replace it",
        )
