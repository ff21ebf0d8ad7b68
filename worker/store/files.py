"""The store's file system (fsspec): local disk or an object store, and whole-file JSON writes."""

from __future__ import annotations

import json
import uuid

import fsspec
import fsspec.implementations.local


def _fs(url: str, storage_options: dict | None = None):
    fs, path = fsspec.core.url_to_fs(url, **(storage_options or {}))
    if not _local(fs):
        # object-store listings are cached per filesystem instance (shared by every
        # StudyStore of the process): markers written by workers must be seen
        fs.invalidate_cache()
    return fs, path.rstrip("/")


def _write_json_whole(fs: fsspec.AbstractFileSystem, final: str, value: object) -> None:
    """`value` as JSON at `final`, written under a temporary name and then renamed: a killed
    writer never leaves half a file, and readers see the old or the new one."""
    partial = f"{final}.partial-{uuid.uuid4().hex}"
    with fs.open(partial, "w") as f:
        f.write(json.dumps(value))
    fs.mv(partial, final)


def _local(fs) -> bool:
    return isinstance(fs, fsspec.implementations.local.LocalFileSystem)
