"""`StudyStore`: one study's Zarr store, made of its layout, its campaign's progress and its
integrity checks (`layout`, `progress`, `integrity`), with its creation and the reading of
its attributes and spec here."""

from __future__ import annotations

import os
import uuid
from dataclasses import dataclass

import zarr

from api import views
from api.spec import StudySpec

from ..study import Study
from .files import _fs, _local
from .integrity import StoreIntegrity
from .layout import StoreLayout
from .progress import StoreProgress
from .schema import CREATING, FORMAT_VERSION, SAME_CELLS, _jsonable


@dataclass(frozen=True)
class StudyStore(StoreLayout, StoreProgress, StoreIntegrity):
    url: str
    storage_options: dict | None = None

    # -- creation ---------------------------------------------------------------------------
    def create(self, study: Study) -> None:
        """Lay out every array (no data yet) with the spec and model choices in attrs.

        On local disk the layout is written in a sibling folder and renamed into place: a
        process killed while laying out (a SIGTERM at study creation) leaves no store that
        looks like a study with arrays missing, only the sibling, removed by the next create.
        Object stores have no atomic rename: there a partial layout is completed by
        `complete_layout`, which `verify` (and so every resume) runs against the spec."""
        fs, path = _fs(self.url, self.storage_options)
        if self.has_data():  # mode "w" below would delete whatever blocks are there
            raise FileExistsError(f"{self.url} already holds a study (use resume)")
        if not _local(fs):
            self._lay_out(study)
            return
        for stale in fs.glob(f"{path}{CREATING}*"):  # a creation killed before its rename
            fs.rm(stale, recursive=True)
        staging = f"{path}{CREATING}{uuid.uuid4().hex[:12]}"
        try:
            StudyStore(staging)._lay_out(study)
            if fs.exists(path):  # nothing of a study (has_data above): a flag, an empty folder
                fs.rm(path, recursive=True)
            os.rename(staging, path)
        except BaseException:
            if fs.exists(staging):
                fs.rm(staging, recursive=True)
            raise

    def _mapper(self):
        fs, path = _fs(self.url, self.storage_options)
        if _local(fs):
            return zarr.storage.LocalStore(path)
        return zarr.storage.FsspecStore.from_url(self.url, storage_options=self.storage_options)

    # -- access -----------------------------------------------------------------------------
    def group(self, mode: str = "r+") -> zarr.Group:
        return zarr.open_group(self._mapper(), mode=mode, zarr_format=3, use_consolidated=False)

    def attrs(self) -> dict:
        """The root attributes with JSON text decoded (`spec_json` also as `spec`): the same
        for every store format."""
        return views.decoded_attrs(dict(self.group("r").attrs))

    def spec(self) -> StudySpec:
        return StudySpec.model_validate(self.attrs()["spec"])

    def format_version(self) -> int:
        return int(self.group("r").attrs.get("pgt_study_format", 1))

    def study(self) -> Study:
        """The study to compute into this store; stores of an older format are read-only
        (their cells were classified by another method and cannot be extended)."""
        version = self.format_version()
        if version != FORMAT_VERSION:
            how = ("`pgt migrate` renames it to the current format (its cells are computed as now)"
                   if version in SAME_CELLS else "recompute the study")
            raise ValueError(f"{self.url}: store format {version}, this version writes format {FORMAT_VERSION}; "
                             f"it can be read (xarray.open_zarr, queries) but not resumed: {how}")
        study = Study.from_spec(self.spec())
        stored = self.attrs().get("base_params")
        if stored is not None:
            now = _jsonable(study.base.to_dict())
            changed = sorted(k for k in set(now) | set(stored) if now.get(k) != stored.get(k))
            if changed:
                # e.g. a store written before a model field existed: resuming would compute
                # its remaining cells with another model than its finished ones
                raise ValueError(f"{self.url}: the model this code resolves from the stored spec differs from the one "
                                 f"the store was computed with ({', '.join(changed[:6])}); it can be read but not "
                                 "resumed: recompute the study")
        return study

    def exists(self) -> bool:
        """Whether the store holds a study (its root metadata was written)."""
        fs, path = _fs(self.url, self.storage_options)
        return fs.exists(f"{path}/zarr.json")

    def delete(self) -> None:
        fs, path = _fs(self.url, self.storage_options)
        if fs.exists(path):
            fs.rm(path, recursive=True)
        if _local(fs):
            for stale in fs.glob(f"{path}{CREATING}*"):  # a creation killed before its rename
                fs.rm(stale, recursive=True)

    def read_key(self, key: str) -> bytes:
        """One object of the store by its store-relative key (FileNotFoundError if absent).
        Keys with empty, '.' or '..' segments are refused: callers pass client input."""
        parts = key.split("/")
        if not key or any(p in ("", ".", "..") for p in parts) or "\\" in key:
            raise FileNotFoundError(key)
        fs, path = _fs(self.url, self.storage_options)
        if fs.isdir(f"{path}/{key}"):
            raise FileNotFoundError(key)
        return fs.cat_file(f"{path}/{key}")

    # -- the root metadata ------------------------------------------------------------------
    def root_readable(self) -> bool:
        try:
            return "spec" in self.attrs()  # format 4 keeps it as JSON text (spec_json)
        except Exception:  # noqa: BLE001 -- whatever a damaged zarr.json raises: not readable
            return False

    def has_data(self) -> bool:
        """Whether anything of a study is here (its root metadata or its progress): a store
        that lost its zarr.json still holds finished blocks and must not be created anew."""
        fs, path = _fs(self.url, self.storage_options)
        if fs.exists(f"{path}/zarr.json"):
            return True
        try:
            return bool(fs.ls(f"{path}/progress", detail=False))
        except (FileNotFoundError, NotADirectoryError):
            return False
