"""Series storage: a repetition's columns as a Parquet file under the series folder, written
atomically (temporary name, fsync, rename, fsync the folder) and checked by SHA-256 (a mixin of
:class:`SessionStore`)."""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ...errors import StoreError
from .records import RepetitionRecord


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be fsynced
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes, read in 1 MiB chunks.

    Args:
        path: the file.

    Returns:
        The digest as 64 hex digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class _SeriesFiles:
    """:class:`SessionStore`'s series files (needs ``series_root``)."""

    def series_file(self, rep: RepetitionRecord) -> Path:
        """Where a repetition's series file is.

        Args:
            rep: the repetition.

        Returns:
            Its Parquet file under the store's series folder (the file need not exist).
        """
        return self.series_root / rep.series_path

    def load_series(self, rep: RepetitionRecord, verify: bool = True) -> dict[str, np.ndarray]:
        """The repetition's columns.

        Args:
            rep: the repetition.
            verify: check the file's SHA-256 against the recorded one first.

        Returns:
            Column name → values.

        Raises:
            StoreError: the file is missing, cannot be read, or (``verify``) its SHA-256
                differs from the recorded one.
        """
        path = self.series_file(rep)
        if not path.is_file():
            raise StoreError(
                f"series file {path} of repetition {rep.index} (session {rep.session_id}) "
                "is missing"
            )
        if verify and sha256_file(path) != rep.series_sha256:
            raise StoreError(
                f"series file {path} of repetition {rep.index} (session {rep.session_id}) was "
                "changed after it was recorded (SHA-256 differs)"
            )
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as exc:
            raise StoreError(f"series file {path} cannot be read: {exc}") from exc
        return {name: table.column(name).to_numpy() for name in table.column_names}

    def _write_series(self, rel: str, cols: dict[str, np.ndarray]) -> tuple[str, int]:
        """Atomic write: temp name → fsync → rename → fsync the folder. Returns the SHA-256
        and the number of rows."""
        final = self.series_root / rel
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f"{final.name}.tmp-{os.getpid()}")
        try:
            pq.write_table(pa.table(cols), tmp, compression="zstd")
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            digest = sha256_file(tmp)
            os.replace(tmp, final)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        _fsync_dir(final.parent)
        return digest, len(next(iter(cols.values())))
