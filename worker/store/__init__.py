"""The study store: one Zarr (format 3) group per study, readable with xarray.open_zarr.

Since store format 4 the store is written in the study's own names, the view of
`api.views.named`: the scan dimension after the scanned parameter (`omega`), the grid axes
after their state coordinates (`x_s1`, `v_s1`), index coordinates on `record`, `state`, ...,
CF attributes (`Conventions`, `long_name`, `units`, `flag_values`/`flag_meanings`) and every
root attribute storable in NetCDF (mappings as JSON text: `spec_json`, ...). So `xr.open_zarr`
of the store, or of the service's `/zarr`, shows what the client shows, and `to_netcdf` takes
it as it is. The writers address arrays by variable name only; `worker.queries.open_study`
gives readers the generic axes `scan`, `x`, `y` back (`api.views.unnamed`).

Arrays are chunked like the study's blocks, so every task writes whole chunks of its own
(chunk-aligned, idempotent). Block completion is recorded as one small marker object per
block under `progress/`, written after the block's data: a crash between the two only
recomputes that block.
"""

from __future__ import annotations

import json
import os
import uuid
import warnings
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata

import fsspec
import fsspec.implementations.local
import numpy as np
import zarr
from zarr.codecs import BloscCodec

import pgtcore
from pgtcore.vocabulary import STATE_COORDS, stored_codes

from api import views
from api.spec import SCAN_POINT, StudySpec

from ..study import Study

CELL_DIMS = ("scan", "x", "y")
# 6: the period a cell was judged past its horizon at (fate_entry), escape rates per chaotic set;
# 5: fates past the predictability horizon (fate, horizon, chaos_box, exit_label, fate tables);
# 4: the store in the study's names with CF attrs (cells as in 3); 3: staged chaos verdicts, escape rates;
# 2: shooting classification, multipliers, sections; 1: fixed transient
FORMAT_VERSION = 6
SAME_CELLS: dict[int, str] = {}  # older formats whose cells are computed as now: `pgt migrate` renames them
FLAGGED = {"motion": "motion_codes", "reason": "reason_codes", "fate": "fate_codes"}  # cell variables with a code table
SECTION_FIELDS = ("section", "period", "phase", "v_s1")
POSTPROCESSED = {"label", "exit_label"}  # cell variables written after the blocks, not by them
CHECKSUMS = "checksums.json"  # the seal of a finished study: its blocks and its other objects' checksums
CREATING = ".creating-"  # suffix of the sibling folder a local store is laid out in (StudyStore.create)
FINISHED_EVIDENCE = "attractor_scan"  # written by the labelling only, after every block (StudyStore.finished)

# name: (dtype, extra dims, fill value, description)
CELL_VARIABLES: dict[str, tuple[str, tuple[str, ...], object, str]] = {
    "poincare": ("f8", ("record", "coord"), np.nan,
                 "stroboscopic Poincare points, t = k T (Eq. 38); the converged orbit's points if periodic"),
    "final_state": ("f8", ("state",), np.nan, "state at the end of the record (on the orbit if periodic)"),
    "period": ("i2", (), -1, "n of a period-n response, 0 if not periodic, -1 not computed"),
    "motion": ("i1", (), -1, "pgtcore.Motion code, -1 not computed"),
    "reason": ("i1", (), -1, "pgtcore.Reason: why a cell is undetermined (0 otherwise)"),
    "lyapunov": ("f8", (), np.nan, "largest Lyapunov exponent per unit time (from the multipliers if periodic)"),
    "lyapunov_err": ("f8", (), np.nan, "standard error of the exponent over the record (8 blocks)"),
    "multiplier_re": ("f8", ("multiplier",), np.nan, "Floquet multipliers, real part, by decreasing modulus"),
    "multiplier_im": ("f8", ("multiplier",), np.nan, "Floquet multipliers, imaginary part"),
    "spectral_radius": ("f8", (), np.nan, "largest |Floquet multiplier| of the periodic orbit"),
    "residual": ("f8", (), np.nan, "Newton residual |P^p(x) - x| / max(1, |x|) of the orbit"),
    "orbit_distance": ("f4", (), np.nan, "relative distance of the cell from its orbit when assigned"),
    "captured": ("bool", (), False, "assigned through an orbit an earlier cell of the block had found"),
    "dsr": ("f8", (), np.nan, "dynamic stability rate of mesh s1 (Eq. 45), over the orbit's cycle if periodic"),
    "dir": ("f8", (), np.nan, "dynamic instability rate of mesh s1 (Eq. 42)"),
    "bdir": ("f8", (), np.nan, "back-side dynamic instability rate of mesh s1 (Eq. 46)"),
    "dsr_mesh": ("f4", ("mesh",), np.nan, "DSR of every mesh (s1..sN, r1..rN)"),
    "dir_mesh": ("f4", ("mesh",), np.nan, "DIR of every mesh"),
    "bdir_mesh": ("f4", ("mesh",), np.nan, "BDIR of every mesh"),
    "separation": ("bool", (), False, "time spent with |x_s1| < D1 (Pi_s crossed)"),
    "backside": ("bool", (), False, "time spent with x_s1 <= -D1 (Pi_b crossed)"),
    "n_separation": ("i4", (), -1, "crossings of Pi_s over the record (one orbit cycle if periodic)"),
    "n_backside": ("i4", (), -1, "crossings of Pi_b over the record (one orbit cycle if periodic)"),
    "sections": ("f4", ("section", "section_field"), np.nan,
                 "crossings of Pi_s (+1) / Pi_b (-1): section, period in the record, phase t/T, v_s1"),
    "xs1_min": ("f8", (), np.nan, "minimum of x_s1 over the record"),
    "xs1_max": ("f8", (), np.nan, "maximum of x_s1 over the record"),
    "graze_distance": ("f4", (), np.nan, "closest interior extremum of x_s1 to +-D1"),
    "grazing": ("bool", (), False, "periodic orbit whose extremum of x_s1 touches +-D1"),
    "transient_periods": ("i4", (), -1, "periods integrated: the capture time of a periodic cell (its transient), else the time of final_state (the end of the last record)"),
    "record_periods": ("i4", (), -1, "periods the rates are taken over (the cycle if periodic)"),
    "steps": ("i8", (), -1, "RK4 steps spent on the cell (tangent integrations included)"),
    "fate": ("i1", (), -1, "how the cell's asymptotic fate is known (fate_codes): predictable, its own label; "
             "followed or stopped past its predictability horizon on a chaotic set, the set's exit distribution"),
    "horizon": ("f4", (), np.nan, "predictability horizon ln(1/eps_machine) / lambda_lo on the chaotic set, from the "
                "cell's record (NaN: never chaotic)"),
    "invariant": ("i1", (), -1, "1: a periodic cell on the planet-symmetric invariant subspace, stable within it "
                  "but not to planet-asymmetric perturbations (its multipliers, in the whole space, say how unstable)"),
    "rotation": ("f8", (), np.nan, "rotation number of the map on a quasi-periodic cell's invariant curve "
                 "(pgtcore.torus; NaN otherwise)"),
    "chaos_onset": ("i4", (), -1, "start of the cell's first chaotic record (-1: none)"),
    "fate_entry": ("i4", (), -1, "period at which the cell was judged past its predictability horizon (-1: never): "
                   "a stopped cell stops there, a followed cell's time at risk of escape starts there"),
    "chaos_box": ("f4", ("box",), np.nan, "box [x_min, x_max, v_min, v_max] of the cell's chaotic record in the "
                  "section (x_s1, v_s1) when it passed its horizon: tells the chaotic sets apart"),
    "label": ("i4", (), -1, "attractor label within the scan value, -4 a chaotic transient past its horizon "
              "(fate: its set's exit distribution), -1 before labelling"),
    "exit_label": ("i4", (), -1, "where a cell followed past its horizon went (one draw of its set's exit "
                   "distribution): the attractor label, -2 unbounded, -3 still on the set at the budget; -1 otherwise"),
}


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


def code_version() -> str:
    try:
        return metadata.version("pgt-study")
    except metadata.PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class StudyStore:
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

    def _lay_out(self, study: Study) -> None:
        fs, path = _fs(self.url, self.storage_options)
        root = zarr.open_group(self._mapper(), mode="w", zarr_format=3)
        for name in CELL_VARIABLES:
            _create_cell_array(root, study, name)
        study.initial_values.create(root, _COMPRESSOR)
        _write_coordinates(root, study)
        root.attrs.update(root_attributes(study))
        with warnings.catch_warnings():  # consolidated metadata is a zarr-python extension for v3
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())
        fs.makedirs(f"{path}/progress", exist_ok=True)

    def layout_names(self, study: Study) -> set[str]:
        """The arrays `create` lays out for `study`: every one must be there before a block runs."""
        names = set(CELL_VARIABLES) | coordinate_names(study)
        if study.spec.samples is not None:
            names.add("initial_state")
        return names

    def missing_layout(self, study: Study) -> list[str]:
        """The arrays of the layout that are not in the store (their metadata absent), sorted."""
        fs, path = _fs(self.url, self.storage_options)
        present = {p.rstrip("/").rsplit("/", 2)[-2] for p in fs.glob(f"{path}/*/zarr.json")}
        return sorted(self.layout_names(study) - present)

    def complete_layout(self, study: Study) -> list[str]:
        """Lay out again the arrays of the layout that are missing (what a creation cut short
        left out), without touching any array that is there; returns their names. Their
        chunks, if any survived, are kept: the metadata is the one `create` writes."""
        missing = self.missing_layout(study)
        if not missing:
            return []
        root = self.group("r+")
        for name in missing:
            if name in CELL_VARIABLES:
                _create_cell_array(root, study, name)
        if "initial_state" in missing:
            study.initial_values.create(root, _COMPRESSOR)
        if set(missing) & coordinate_names(study):
            _write_coordinates(root, study)  # all of them follow from the spec
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())
        fs, path = _fs(self.url, self.storage_options)
        fs.makedirs(f"{path}/progress", exist_ok=True)
        return missing

    def finished(self) -> bool:
        """Whether the study was labelled (its seal, or the attractor catalogue that only the
        labelling writes, after every block): from then on every block the spec implies
        must have its marker and the seal must be there, whoever deleted them."""
        fs, path = _fs(self.url, self.storage_options)
        return fs.exists(f"{path}/{CHECKSUMS}") or fs.exists(f"{path}/{FINISHED_EVIDENCE}/zarr.json")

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

    # -- sampled initial values ---------------------------------------------------------------
    def write_samples(self, start: int, states: np.ndarray) -> None:
        """Store sampled states start .. start + len(states) - 1 (whole chunks: a round is a
        multiple of chunk_x, and the last one ends at the capacity)."""
        self.group("r+")["initial_state"][start:start + len(states)] = states

    def sampling_state(self) -> dict:
        """The campaign's progress through the rounds of a sampled study: samples drawn and
        stored, samples assigned per scan group, groups stopped and why (empty before the
        first round)."""
        fs, path = _fs(self.url, self.storage_options)
        try:
            state = json.loads(fs.cat_file(f"{path}/sampling.json"))
        except (FileNotFoundError, ValueError):
            return {}
        return state if isinstance(state, dict) else {}

    def save_sampling_state(self, state: dict) -> None:
        """Written under a temporary name, then renamed (a killed client never leaves half a file)."""
        fs, path = _fs(self.url, self.storage_options)
        _write_json_whole(fs, f"{path}/sampling.json", state)

    # -- cooperative cancellation ------------------------------------------------------------
    # The flag is an object in the store, not cluster state: every worker that can write the
    # study can read it, whatever the scheduler (local, external, restarted) or the store.
    def request_cancel(self) -> None:
        fs, path = _fs(self.url, self.storage_options)
        with fs.open(f"{path}/cancel", "w") as f:
            f.write("cancelled by request\n")

    def clear_cancel(self) -> None:
        fs, path = _fs(self.url, self.storage_options)
        try:
            fs.rm(f"{path}/cancel")
        except FileNotFoundError:
            pass

    def cancel_requested(self) -> bool:
        fs, path = _fs(self.url, self.storage_options)
        return fs.exists(f"{path}/cancel")

    # -- progress ---------------------------------------------------------------------------
    def _marker(self, block: tuple[int, ...]) -> str:
        _, path = _fs(self.url, self.storage_options)
        return f"{path}/progress/{'.'.join(map(str, block))}"

    def _chunk_keys(self, block: tuple[int, ...]) -> dict[str, str]:
        """Store-relative keys of the chunks a block writes: one per cell variable (the
        non-cell dims are chunked whole, so their chunk index is 0)."""
        keys = {}
        for name, (_, dims, _, _) in CELL_VARIABLES.items():
            if name in POSTPROCESSED:
                continue
            keys[name] = f"{name}/c/" + "/".join(map(str, tuple(block) + (0,) * len(dims)))
        return keys

    def mark_done(self, block: tuple[int, ...], info: dict) -> None:
        """Record a finished block with what it wrote: for every chunk its size and CRC-32
        as read back from the store (None: not stored, i.e. all fill values, which zarr
        does not write). Resume and `pgt verify` check the data against this.

        The marker is written under a temporary name, then renamed: a process killed while
        writing leaves a temporary object, never an empty or partial marker."""
        fs, path = _fs(self.url, self.storage_options)
        chunks = {}
        for key in self._chunk_keys(block).values():
            try:
                data = fs.cat_file(f"{path}/{key}")
            except FileNotFoundError:
                chunks[key] = None
                continue
            chunks[key] = [len(data), zlib.crc32(data)]
        info = {**info, "chunks": chunks}
        fs.makedirs(f"{path}/progress", exist_ok=True)  # a deleted progress/ must not fail the block
        _write_json_whole(fs, self._marker(block), info)

    def _block_grid(self) -> tuple[int, ...] | None:
        try:
            return tuple(self.attrs()["block_grid"])
        except (KeyError, FileNotFoundError, ValueError, TypeError):
            return None

    def _markers(self) -> dict[tuple[int, ...], dict]:
        """Finished blocks and their info. A marker that cannot be read, names a block that
        the study does not have, or disagrees with its own name counts as not done (its
        block is recomputed, which is harmless: blocks are idempotent)."""
        fs, path = _fs(self.url, self.storage_options)
        if not fs.exists(f"{path}/progress"):
            return {}
        grid = self._block_grid()
        found = {}
        for p in fs.ls(f"{path}/progress", detail=False):
            name = p.rsplit("/", 1)[-1]
            if ".partial-" in name:
                continue
            try:
                block = tuple(int(v) for v in name.split("."))
                info = json.loads(fs.cat_file(p))
            except (ValueError, OSError):
                continue
            if not isinstance(info, dict) or not isinstance(info.get("cells"), int) or info["cells"] < 0:
                continue
            if "block" in info and tuple(info["block"]) != block:
                continue
            if grid is not None and (len(block) != len(grid) or not all(0 <= b < n for b, n in zip(block, grid))):
                continue
            found[block] = info
        return found

    def done_blocks(self) -> set[tuple[int, ...]]:
        return set(self._markers())

    def block_info(self) -> list[dict]:
        return list(self._markers().values())

    # -- checksums of what the blocks did not write -------------------------------------------
    def _checked_keys(self) -> dict[str, int | None]:
        """Store-relative keys (with their sizes) that no block marker covers: the labels and
        tables the post-processing writes, the coordinates, the sampled states and every
        array's metadata. Progress, flags and the root metadata (rebuilt from a spec) are not
        data."""
        fs, path = _fs(self.url, self.storage_options)
        out = {}
        block_arrays = tuple(f"{name}/c/" for name in CELL_VARIABLES if name not in POSTPROCESSED)
        for p, d in fs.find(path, detail=True).items():
            key = p[len(path) + 1:] if p.startswith(path) else p.lstrip("/")
            if (key in ("zarr.json", "cancel", CHECKSUMS) or key.startswith(("progress/", "sampling.json"))
                    or ".partial-" in key or key.startswith(block_arrays)):
                continue
            out[key] = d.get("size")
        return out

    def record_checksums(self) -> None:
        """Seal a finished study: the blocks it is made of and the size and CRC-32 of every
        object no block marker covers (`_checked_keys`), in CHECKSUMS. Written last, when the
        labelling has finished: from then on a missing marker or a changed label is damage."""
        fs, path = _fs(self.url, self.storage_options)
        chunks = {}
        for key in sorted(self._checked_keys()):
            data = fs.cat_file(f"{path}/{key}")
            chunks[key] = [len(data), zlib.crc32(data)]
        manifest = {"blocks": [list(b) for b in sorted(self.done_blocks())], "chunks": chunks}
        _write_json_whole(fs, f"{path}/{CHECKSUMS}", manifest)

    def clear_checksums(self) -> None:
        """The study is being changed (resumed, relabelled): it is no longer sealed."""
        fs, path = _fs(self.url, self.storage_options)
        try:
            fs.rm(f"{path}/{CHECKSUMS}")
        except FileNotFoundError:
            pass

    def _checksums(self) -> tuple[dict | None, str | None]:
        """The seal (None before the study finished) or why it cannot be read."""
        fs, path = _fs(self.url, self.storage_options)
        try:
            manifest = json.loads(fs.cat_file(f"{path}/{CHECKSUMS}"))
        except FileNotFoundError:
            return None, None
        except (ValueError, OSError) as err:
            return None, f"{CHECKSUMS} cannot be read ({type(err).__name__})"
        if (not isinstance(manifest, dict) or not isinstance(manifest.get("blocks"), list)
                or not isinstance(manifest.get("chunks"), dict)):
            return None, f"{CHECKSUMS} is not a checksum table"
        return manifest, None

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

    def rebuild_root(self, study: Study) -> None:
        """Write the root metadata again from the study's spec (the registry keeps it): the
        attributes `create` wrote, then the consolidated metadata of the arrays as they are."""
        fs, path = _fs(self.url, self.storage_options)
        meta = {"zarr_format": 3, "node_type": "group", "attributes": root_attributes(study)}
        fs.pipe_file(f"{path}/zarr.json", json.dumps(meta).encode())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())

    def _restore(self, study: Study, keys: list[str]) -> None:
        """Lay out again what a repair removed and the spec determines: the coordinates, the
        label array's metadata (its values come back with the labelling), sampled states."""
        root = self.group("r+")
        names = {k.split("/", 1)[0] for k in keys}
        if names & coordinate_names(study):
            _write_coordinates(root, study)
        if "label/zarr.json" in keys:
            dtype, _, fill, doc = CELL_VARIABLES["label"]
            axis = study.spec.dimension_names()
            arr = root.create_array("label", shape=study.shape, chunks=study.chunks, dtype=dtype, fill_value=fill,
                                    compressors=BloscCodec(cname="zstd", clevel=5, shuffle="shuffle"),
                                    dimension_names=tuple(axis.get(d, d) for d in CELL_DIMS), overwrite=True)
            arr.attrs.update(zarr_attrs(variable_attrs("label", doc)))
        cx = study.chunks[1]
        for key in keys:
            parts = key.split("/")
            if parts[0] == "initial_state" and parts[1:2] == ["c"]:  # drawn from (seed, index): the same again
                start = int(parts[2]) * cx
                self.write_samples(start, study.initial_states(slice(start, start + cx), slice(0, 1)))

    # -- verification ---------------------------------------------------------------------
    def _study_of_layout(self) -> Study | None:
        """The study the root metadata describes, when it is of this format (older formats
        have another layout and are checked against their markers only)."""
        if not self.root_readable():
            return None
        try:
            if self.format_version() != FORMAT_VERSION:
                return None
            return Study.from_spec(self.spec())
        except Exception:  # noqa: BLE001 -- a spec this code cannot read: reported where it is used
            return None

    def verify(self, deep: bool = True, repair: bool = False, spec: StudySpec | dict | None = None,
               expect_blocks: set[tuple[int, ...]] | None = None) -> "Verification":
        """Check the store against what it recorded, so that every damage is seen:

        * the root metadata is readable (with `repair` and a `spec`, e.g. the registry's, it
          is rebuilt);
        * the data behind every marker: shallow, every recorded chunk exists with its
          recorded size (one listing); deep, its CRC-32 too (reads every chunk);
        * every block of the study is accounted for: a finished study (sealed by
          `record_checksums`, or `expect_blocks` from the registry) with a block that has no
          marker is damaged, not "in progress";
        * every object no marker covers (labels, tables, coordinates, sampled states, array
          metadata) against the seal's sizes (shallow) or CRC-32 (deep);
        * the layout: every array the spec implies is there (a creation cut short left some
          out); a repair lays the missing ones out again;
        * a finished study (labelled: `finished`) has its seal and every block the spec
          implies, whether or not the seal is there: deleting the seal hides nothing.

        With `repair`, the markers of damaged blocks, stray markers, damaged chunks and the
        seal are removed and what the spec determines is laid out again, so the next resume
        recomputes exactly the damaged blocks and labels the study again."""
        fs, path = _fs(self.url, self.storage_options)
        report = Verification()
        if not self.root_readable():
            if repair and spec is not None:
                self.rebuild_root(Study.from_spec(spec))
                report.repaired.append("root metadata rebuilt from the spec")
            else:
                report.problems.append("the root metadata (zarr.json) cannot be read: resume the study through the "
                                       "service (its registry keeps the spec) or `pgt verify --repair --spec FILE`")
        study = self._study_of_layout()
        if study is not None:
            missing = self.missing_layout(study)
            if missing:
                # a creation cut short (or arrays deleted): blocks would fail on the missing
                # arrays, so it is damage, completed from the spec by a repair (every resume)
                shown = ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else "")
                report.problems.append(f"the layout is incomplete: {len(missing)} of "
                                       f"{len(self.layout_names(study))} arrays missing ({shown}); a resume "
                                       "lays them out again")
                if repair:
                    self.complete_layout(study)
                    report.repaired.append(f"layout completed ({len(missing)} arrays laid out again)")
        if _local(fs) and not fs.exists(f"{path}/progress"):  # object stores have no empty folders
            report.problems.append("progress/ is missing: every block counts as not done")
            if repair:
                fs.makedirs(f"{path}/progress", exist_ok=True)
        markers = self._markers()
        names = set()
        if fs.exists(f"{path}/progress"):
            names = {p.rsplit("/", 1)[-1] for p in fs.ls(f"{path}/progress", detail=False)}
        stray = sorted(n for n in names if ".partial-" not in n
                       and n not in {".".join(map(str, b)) for b in markers})
        report.stray = stray
        sizes: dict[str, int | None] = {}
        if not deep:
            for p, d in fs.find(path, detail=True).items():
                sizes[p[len(path) + 1:] if p.startswith(path) else p.lstrip("/")] = d.get("size")

        def changed(key: str, expected: list) -> str | None:
            if deep:
                try:
                    data = fs.cat_file(f"{path}/{key}")
                except FileNotFoundError:
                    return f"{key} missing"
                return f"{key} checksum" if [len(data), zlib.crc32(data)] != list(expected) else None
            if key not in sizes:
                return f"{key} missing"
            return f"{key} size {sizes[key]} != {expected[0]}" if sizes[key] != expected[0] else None

        for block, info in sorted(markers.items()):
            chunks = info.get("chunks")
            if chunks is None:
                report.unverifiable.append(block)
                continue
            bad = [why for key, expected in chunks.items() if expected is not None
                   for why in [changed(key, expected)] if why]
            if bad:
                report.damaged[block] = bad
            else:
                report.ok += 1
        manifest, unreadable = self._checksums()
        if unreadable:
            report.problems.append(unreadable)
        expected_blocks = set(expect_blocks or ())
        finished = manifest is not None or self.finished()
        if study is not None and study.spec.samples is None:
            # every block the spec implies, seal or no seal: a finished study missing one is
            # damaged, an unfinished one has it still to compute (reported, not damage)
            implied = set(study.blocks())
            if finished:
                expected_blocks |= implied
            else:
                report.pending = len(implied - set(markers))
        if finished and manifest is None and not unreadable:
            report.problems.append(f"the study is finished (labelled) but its seal {CHECKSUMS} is missing: "
                                   "its labels and tables cannot be checked; a resume labels and seals it again")
        if manifest is not None:
            expected_blocks |= {tuple(b) for b in manifest["blocks"] if isinstance(b, list)}
            for key, expected in manifest["chunks"].items():
                why = changed(key, expected) if isinstance(expected, list) and len(expected) == 2 else f"{key} entry"
                if why:
                    report.postprocessed.append(why)
            report.sealed = True
        report.missing = sorted(expected_blocks - set(markers))
        if repair:
            for block, bad in report.damaged.items():
                for item in bad:
                    key = item.split(" ", 1)[0]
                    if not item.endswith("missing") and fs.exists(f"{path}/{key}"):
                        fs.rm(f"{path}/{key}")
                fs.rm(self._marker(block))
            for name in stray:
                fs.rm(f"{path}/progress/{name}")
            keys = [item.split(" ", 1)[0] for item in report.postprocessed]
            for key in keys:
                if fs.exists(f"{path}/{key}"):
                    fs.rm(f"{path}/{key}")
            if report.damaged or report.missing or keys or unreadable or (finished and manifest is None):
                self.clear_checksums()  # resumed and labelled again, then sealed anew
            if keys and self.root_readable():
                self._restore(Study.from_spec(self.spec()), keys)
        return report


@dataclass
class Verification:
    ok: int = 0
    damaged: dict = field(default_factory=dict)  # block -> what is wrong
    missing: list = field(default_factory=list)  # blocks of a finished study without a marker
    postprocessed: list = field(default_factory=list)  # labels, tables, coordinates: what is wrong
    unverifiable: list = field(default_factory=list)  # markers from before checksums
    stray: list = field(default_factory=list)  # progress entries that name no block
    problems: list = field(default_factory=list)
    repaired: list = field(default_factory=list)  # what a repair already put right
    sealed: bool = False  # the study's finished state is recorded (CHECKSUMS)
    pending: int = 0  # blocks of an unfinished grid study not computed yet (not damage)

    @property
    def clean(self) -> bool:
        return not (self.damaged or self.missing or self.postprocessed or self.stray or self.problems)

    def summary(self) -> str:
        parts = [f"{self.ok} blocks verified"]
        if self.damaged:
            shown = ", ".join(".".join(map(str, b)) for b in list(self.damaged)[:5])
            parts.append(f"{len(self.damaged)} damaged ({shown}{', ...' if len(self.damaged) > 5 else ''})")
        if self.missing:
            shown = ", ".join(".".join(map(str, b)) for b in self.missing[:5])
            parts.append(f"{len(self.missing)} missing from a finished study ({shown}"
                         f"{', ...' if len(self.missing) > 5 else ''})")
        if self.postprocessed:
            shown = ", ".join(self.postprocessed[:3])
            parts.append(f"{len(self.postprocessed)} damaged labels/tables ({shown}"
                         f"{', ...' if len(self.postprocessed) > 3 else ''})")
        if self.stray:
            parts.append(f"{len(self.stray)} stray progress entries")
        if self.unverifiable:
            parts.append(f"{len(self.unverifiable)} without checksums")
        if self.pending:
            parts.append(f"{self.pending} not computed yet (the study is unfinished)")
        return "; ".join(parts + self.problems + self.repaired)


_COMPRESSOR = BloscCodec(cname="zstd", clevel=5, shuffle="shuffle")


def _create_cell_array(root: zarr.Group, study: Study, name: str) -> None:
    """One cell variable's array as `create` lays it out (chunked like the blocks)."""
    dtype, dims, fill, doc = CELL_VARIABLES[name]
    axis = study.spec.dimension_names()
    n = study.base.n_planets
    extra = {"record": study.spec.integration.n_record, "coord": len(study.spec.store.poincare_coords),
             "state": 4 * n, "mesh": 2 * n, "multiplier": 2 * n + 2, "section": pgtcore.MAX_SECTIONS,
             "section_field": len(SECTION_FIELDS), "box": 4}
    shape = study.shape + tuple(extra[d] for d in dims)
    chunks = study.chunks + tuple(extra[d] for d in dims)
    arr = root.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill, compressors=_COMPRESSOR,
                            dimension_names=tuple(axis.get(a, a) for a in (*CELL_DIMS, *dims)))
    arr.attrs.update(zarr_attrs(variable_attrs(name, doc)))


def root_attributes(study: Study) -> dict:
    """The root group's attributes (as zarr stores them): what the store is (format, spec,
    model, code, CF conventions) and how to read its codes; also what `rebuild_root` writes
    back from a spec."""
    spec = study.spec
    return zarr_attrs(views.safe_attrs({
        "Conventions": "CF-1.10",
        "title": spec.name or f"pgt-study: {spec.scan.name} scan",
        "source": f"pgt-study {code_version()}",
        "history": f"{datetime.now(timezone.utc).isoformat(timespec='seconds')} created by pgt-study",
        "pgt_study_format": FORMAT_VERSION,
        views.VIEW_ATTR: 1,
        "dimensions_json": json.dumps(spec.dimension_names()),
        "spec": json.loads(spec.to_json()),
        "code_version": code_version(),
        "base_params": _jsonable(study.base.to_dict()),
        "model": "docs/model.md: Eq. (18) PGT, piecewise mesh forces, "
                 f"stiffness={study.base.stiffness}, temperature_effect={study.base.temperature_effect}",
        "motion_codes": stored_codes(pgtcore.Motion),
        "reason_codes": stored_codes(pgtcore.Reason),
        "fate_codes": stored_codes(pgtcore.Fate),
        "scan_targets": list(spec.scan.targets),
        "block_grid": list(study.block_grid),
        # a two-parameter map: the parameters along scan_point are coordinates to xarray (CF
        # `coordinates`), and the view's cube axes (api.views.named unstacks scan_point)
        **({} if spec.scan2 is None else {
            "coordinates": " ".join(a.name for a in spec.scan_axes),
            "scan2_targets": list(spec.scan2.targets),
            "scan_axes_json": json.dumps({"point": SCAN_POINT, "axes": [a.name for a in spec.scan_axes],
                                          "sizes": [len(a.array()) for a in spec.scan_axes]})}),
    }))


def _write_coordinates(root: zarr.Group, study: Study) -> None:
    """The coordinate arrays (scan, x, y under the study's names, the index coordinates and
    the label arrays of coord, mesh, section_field, state): all of them follow from the spec,
    so a damaged one is rewritten from it."""
    spec = study.spec
    axis = spec.dimension_names()
    n = study.base.n_planets
    xv, yv = spec.initial_axes()
    names = study.initial_values.axis_names()
    scan = (study.scan_values, spec.scan.name) if spec.scan2 is None else \
        (np.arange(study.shape[0], dtype=float), "point of the two-parameter scan (scan2-major)")
    coords = {"scan": (*scan, "dimensionless"), "x": (xv, *names[0]), "y": (yv, *names[1])}
    for dim, (values, long_name, units) in coords.items():
        arr = root.create_array(axis[dim], shape=values.shape, chunks=values.shape, dtype="f8",
                                dimension_names=(axis[dim],), overwrite=True)
        arr[:] = values
        arr.attrs.update({"long_name": long_name, "units": units})
    if spec.scan2 is not None:  # the parameters at every scan point: coordinates (root attr `coordinates`)
        for scan_axis, values in zip(spec.scan_axes, study.scan_points):
            arr = root.create_array(scan_axis.name, shape=values.shape, chunks=values.shape, dtype="f8",
                                    dimension_names=(axis["scan"],), overwrite=True)
            arr[:] = values
            arr.attrs.update({"long_name": scan_axis.name, "units": "dimensionless"})
    sizes = {"record": spec.integration.n_record, "multiplier": 2 * n + 2, "section": pgtcore.MAX_SECTIONS}
    for dim, size in sizes.items():
        arr = root.create_array(dim, shape=(size,), chunks=(size,), dtype="i4", dimension_names=(dim,),
                                overwrite=True)
        arr[:] = np.arange(size)
        arr.attrs["long_name"] = INDEX_COORDS[dim]
    for dim, labels in (("coord", spec.store.poincare_coords),
                        ("mesh", [f"s{i + 1}" for i in range(n)] + [f"r{i + 1}" for i in range(n)]),
                        ("section_field", list(SECTION_FIELDS)),
                        ("state", [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n)])):
        arr = root.create_array(dim, shape=(len(labels),), chunks=(len(labels),), dtype=str,
                                dimension_names=(dim,), overwrite=True)
        arr[:] = np.array(labels)


def scan_coordinates(spec: StudySpec) -> set[str]:
    """A two-parameter map's parameter coordinates along its flattened scan (none otherwise)."""
    return set() if spec.scan2 is None else {a.name for a in spec.scan_axes}


def coordinate_names(study: Study) -> set[str]:
    """The arrays `_write_coordinates` writes."""
    return set(study.spec.dimension_names().values()) | scan_coordinates(study.spec) | {"record", "multiplier", "section", "coord", "mesh",
                                                          "section_field", "state"}




def migrate(url: str, storage_options: dict | None = None) -> int:
    """Rewrite a store of a format in SAME_CELLS (cells computed as now) to FORMAT_VERSION:
    metadata only (axis arrays renamed to the study's names, every array's dimension names
    and CF attributes, index coordinates, root attributes as NetCDF-storable text); the
    chunks and progress markers are not touched. Each step is idempotent, the format number
    is written last: a migration cut short is finished by running it again. Returns the
    format the store had."""
    store = StudyStore(url, storage_options)
    version = store.format_version()
    if version == FORMAT_VERSION:
        return version
    if version not in SAME_CELLS:
        raise ValueError(f"{url}: store format {version} holds cells classified by another method; it can be read "
                         "but not migrated: recompute the study")
    fs, path = _fs(url, storage_options)
    attrs = store.attrs()
    spec = StudySpec.model_validate(attrs["spec"])
    names = spec.dimension_names()
    for axis, name in names.items():  # the axis arrays scan, x, y under their names
        if axis != name and fs.exists(f"{path}/{axis}/zarr.json") and not fs.exists(f"{path}/{name}/zarr.json"):
            fs.mv(f"{path}/{axis}", f"{path}/{name}", recursive=True)
    for meta in fs.glob(f"{path}/*/zarr.json"):
        node = json.loads(fs.cat_file(meta))
        if node.get("node_type") != "array":
            continue
        variable = meta.rsplit("/", 2)[-2]
        node["dimension_names"] = [names.get(d, d) for d in node.get("dimension_names") or []]
        extra = variable_attrs(variable, node.get("attributes", {}).get("description", "")) \
            if variable in CELL_VARIABLES else {}
        if variable == "attractor_motion":
            extra = variable_attrs("motion", "motion class of the attractor")
        node["attributes"] = {**node.get("attributes", {}), **zarr_attrs(extra)}
        if variable in INDEX_COORDS:
            node["attributes"]["long_name"] = INDEX_COORDS[variable]
        with fs.open(meta, "w") as f:
            f.write(json.dumps(node, indent=2))
    root = store.group("r+")
    n = int(root["final_state"].shape[-1]) // 4
    sizes = {d: int(root[v].shape[i]) for d, v, i in (("record", "poincare", 3), ("multiplier", "multiplier_re", 3),
                                                       ("section", "sections", 3))}
    if "attractor_scan" in root:
        sizes.update({"attractor": int(root["attractor_scan"].shape[0]), "event": int(root["event_scan"].shape[0]),
                      "point": int(root["attractor_points"].shape[1])})
    for dim, size in sizes.items():
        if dim not in root:
            arr = root.create_array(dim, shape=(size,), chunks=(max(1, size),), dtype="i4", dimension_names=(dim,))
            if size:
                arr[:] = np.arange(size)
            arr.attrs["long_name"] = INDEX_COORDS[dim]
    if "state" not in root:
        labels = [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n)]
        arr = root.create_array("state", shape=(len(labels),), chunks=(len(labels),), dtype=str,
                                dimension_names=("state",))
        arr[:] = np.array(labels)
    plain = {k: v for k, v in attrs.items() if not k.endswith("_json")}
    plain.update({"Conventions": "CF-1.10", "title": spec.name or f"pgt-study: {spec.scan.name} scan",
                  "history": f"{plain.get('history', '')}\n{datetime.now(timezone.utc).isoformat(timespec='seconds')} "
                             f"migrated from store format {version} by pgt-study {code_version()}".strip(),
                  views.VIEW_ATTR: 1, "dimensions_json": json.dumps(names)})
    plain.setdefault("source", f"pgt-study {plain.get('code_version', 'unknown')}")
    plain["pgt_study_format"] = version  # the number last (below)
    new = zarr_attrs(views.safe_attrs(plain))
    root.attrs.clear()
    root.attrs.update(new)
    root.attrs["pgt_study_format"] = FORMAT_VERSION
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(store._mapper())
    return version


INDEX_COORDS = {"record": "recorded forcing period after the transient (t = k T)",
                "multiplier": "Floquet multiplier, by decreasing modulus", "section": "crossing of a section, in time order",
                "point": "point of the attractor's cycle or cloud", "attractor": "row of the attractor catalogue",
                "event": "row of the event table"}
UNITS = {"poincare": "D0", "final_state": "D0", "lyapunov": "1/time", "lyapunov_err": "1/time",
         "xs1_min": "D0", "xs1_max": "D0", "graze_distance": "D0", "transient_periods": "period",
         "record_periods": "period", "dsr": "1", "dir": "1", "bdir": "1", "dsr_mesh": "1", "dir_mesh": "1",
         "bdir_mesh": "1"}


def variable_attrs(name: str, doc: str) -> dict:
    """CF attributes of a stored variable: long_name (its one-line description), units
    where it has any (D0: the reference length of the dimensionless model), the code table
    of motion / reason / label as flag_values and flag_meanings."""
    attrs: dict = {"description": doc, "long_name": doc}
    if name in UNITS:
        attrs["units"] = UNITS[name]
    if name in FLAGGED:
        attrs.update(views.flags({**stored_codes(getattr(pgtcore, name.capitalize())), -1: "not computed"}))
    if name == "label":
        attrs.update(views.flags(views.RESERVED_LABELS))
    return attrs


def zarr_attrs(attrs: dict) -> dict:
    """Attributes as zarr stores them (JSON: arrays as lists)."""
    return {k: v.tolist() if isinstance(v, np.ndarray) else v.item() if isinstance(v, np.generic) else v
            for k, v in attrs.items()}


def _jsonable(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
