"""Checkpoints: the full state of a run in a folder beside its output (OUT.nc.ckpt/),
written so that a run killed at any moment resumes bit-for-bit and no finished result is
ever lost. The folder's layout (N{N}-b{i}-g{g}.npz batch files, manifest.json), how files
are written and what resume refuses: docs/long-runs.md.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import fcntl
import hashlib
import io
import json
import os
import shutil
import signal
import tempfile
from pathlib import Path

import jax
import numpy as np

from jaxshear._version import __version__

FORMAT = 1  # version of the state format; a checkpoint of another format is refused


class CheckpointError(Exception):
    """A checkpoint that cannot be used (missing, corrupted, or made by another run)."""


class LockHeld(CheckpointError):
    """Another process holds the output's lock (a run of it is going)."""


def fault_point(name: str) -> None:
    """Test hook: kill this process with SIGKILL at the named point when the environment
    variable JAXSHEAR_TEST_KILL_AT names it ("name" or "name:k" for its k-th passage)."""
    spec = os.environ.get("JAXSHEAR_TEST_KILL_AT")
    if not spec:
        return
    target, _, count = spec.partition(":")
    if target != name:
        return
    seen = _PASSAGES.get(name, 0) + 1
    _PASSAGES[name] = seen
    if seen >= int(count or 1):
        os.kill(os.getpid(), signal.SIGKILL)


_PASSAGES: dict[str, int] = {}


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write(path: Path, data: bytes) -> None:
    """Write bytes to ``path`` atomically (temporary file, fsync, rename, fsync folder)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        fault_point("before_rename")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _encode_arrays(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _decode_arrays(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


class Store:
    """The checkpoint folder of one output file."""

    def __init__(self, output: str | Path):
        self.output = Path(output)
        self.folder = self.output.with_name(self.output.name + ".ckpt")
        self.manifest_path = self.folder / "manifest.json"

    def exists(self) -> bool:
        return self.manifest_path.exists()

    # --- writing ----------------------------------------------------------------------
    def new_manifest(self, scene_toml: str, sample_range, batch_sizes: dict) -> dict:
        return {
            "format": FORMAT,
            "jaxshear_version": __version__,
            "jax_version": jax.__version__,
            "scene": scene_toml,
            "samples": None if sample_range is None else list(sample_range),
            "batch_sizes": {str(n): b for n, b in batch_sizes.items()},
            "batches": {},
            "finished": False,
            "created": _now(),
        }

    def save_batch(
        self, manifest: dict, size: int, index: int, arrays: dict, finished: bool
    ) -> None:
        """Write one batch file under a new name, then the manifest naming it (both
        atomically), then remove the file it replaces: a file the current manifest names is
        never overwritten, so a kill at any point leaves a valid checkpoint."""
        self.folder.mkdir(parents=True, exist_ok=True)
        data = _encode_arrays(arrays)
        manifest["generation"] = manifest.get("generation", 0) + 1
        name = f"N{size}-b{index}-g{manifest['generation']}.npz"
        atomic_write(self.folder / name, data)
        fault_point("batch_written")
        key = f"{size}/{index}"
        old = manifest["batches"].get(key, {}).get("file")
        manifest["batches"][key] = {
            "file": name,
            "sha256": _sha256(data),
            "t": int(arrays["t"]),
            "finished": bool(finished),
        }
        self.save_manifest(manifest)
        if old is not None and old != name:
            (self.folder / old).unlink(missing_ok=True)

    def remove_unreferenced(self, manifest: dict) -> None:
        """Delete batch files the manifest does not name (left by a killed run)."""
        named = {entry["file"] for entry in manifest["batches"].values()}
        for p in self.folder.glob("N*-b*-g*.npz"):
            if p.name not in named:
                p.unlink(missing_ok=True)

    def save_manifest(self, manifest: dict) -> None:
        manifest["updated"] = _now()
        body = {k: v for k, v in manifest.items() if k != "checksum"}
        text = json.dumps(body, sort_keys=True, indent=1)
        body["checksum"] = _sha256(text.encode())
        atomic_write(self.manifest_path, json.dumps(body, sort_keys=True, indent=1).encode())
        fault_point("manifest_written")

    def remove(self) -> None:
        """Delete the checkpoint folder (a finished run that keeps no state): the manifest
        first, so that a kill midway leaves no checkpoint that looks resumable."""
        if not self.folder.is_dir():
            return
        self.manifest_path.unlink(missing_ok=True)
        _fsync_dir(self.folder)
        shutil.rmtree(self.folder, ignore_errors=True)
        _fsync_dir(self.folder.parent)

    # --- reading ----------------------------------------------------------------------
    def verify(self, manifest: dict) -> None:
        """Check that every batch file the manifest names is present and intact (SHA-256);
        raises CheckpointError and changes nothing on disk otherwise."""
        for key in manifest["batches"]:
            size, _, index = key.partition("/")
            self.load_batch(manifest, int(size), int(index))

    def load_manifest(self) -> dict:
        if not self.manifest_path.exists():
            raise CheckpointError(f"no checkpoint to resume at {str(self.folder)!r}")
        try:
            manifest = json.loads(self.manifest_path.read_text())
        except (OSError, ValueError) as e:
            raise CheckpointError(
                f"checkpoint manifest {str(self.manifest_path)!r} is unreadable ({e})"
            ) from None
        body = {k: v for k, v in manifest.items() if k != "checksum"}
        if manifest.get("checksum") != _sha256(json.dumps(body, sort_keys=True, indent=1).encode()):
            raise CheckpointError(
                f"checkpoint manifest {str(self.manifest_path)!r} is corrupted (checksum mismatch)"
            )
        if manifest.get("format") != FORMAT:
            raise CheckpointError(
                f"checkpoint {str(self.folder)!r} has state format {manifest.get('format')} "
                f"(jaxshear {manifest.get('jaxshear_version')}); this jaxshear "
                f"({__version__}) reads format {FORMAT} only"
            )
        return manifest

    def load_batch(self, manifest: dict, size: int, index: int) -> dict:
        entry = manifest["batches"][f"{size}/{index}"]
        path = self.folder / entry["file"]
        try:
            data = path.read_bytes()
        except OSError as e:
            raise CheckpointError(f"checkpoint file {str(path)!r} is missing ({e})") from None
        if _sha256(data) != entry["sha256"]:
            raise CheckpointError(
                f"checkpoint file {str(path)!r} is corrupted or truncated (checksum mismatch)"
            )
        return _decode_arrays(data)


@contextlib.contextmanager
def output_lock(output: str | Path):
    """Hold an exclusive OS lock (flock) on ``.OUT.lock`` for writing ``output``; a second
    run refuses. The lock file is removed when the holder leaves (refused or failed runs
    included); a killed holder's lock is released by the kernel and its file is taken over
    by the next run."""
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    lock_path = output.with_name(f".{output.name}.lock")
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise LockHeld(
                    f"another jaxshear run (pid {holder}) is writing {str(output)!r}; "
                    "wait for it to finish or stop it"
                ) from None
            raise
        # the file may have been removed (and recreated) by a holder that left between our
        # open and flock: then this lock guards nothing; take the lock again
        try:
            same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield lock_path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)  # still holding the lock: nobody else owns this file
        os.close(fd)


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
