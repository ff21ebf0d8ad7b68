"""A store's integrity: the seal of a finished study (the checksums of what no block marker
covers) and `verify`, which checks the store against its markers, its seal and its spec and
repairs what a resume can recompute."""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

from api.spec import StudySpec

from ..study import Study
from .files import _fs, _local, _write_json_whole
from .schema import CELL_VARIABLES, CHECKSUMS, FINISHED_EVIDENCE, FORMAT_VERSION, LIVE, POSTPROCESSED


class StoreIntegrity:
    """The seal and the verification of a study's store (a part of `StudyStore`)."""

    def finished(self) -> bool:
        """Whether the study was labelled (its seal, or the attractor catalogue that only the
        labelling writes, after every block): from then on every block the spec implies
        must have its marker and the seal must be there, whoever deleted them."""
        fs, path = _fs(self.url, self.storage_options)
        return fs.exists(f"{path}/{CHECKSUMS}") or fs.exists(f"{path}/{FINISHED_EVIDENCE}/zarr.json")

    # -- checksums of what the blocks did not write -------------------------------------------
    def _checked_keys(self) -> dict[str, int | None]:
        """Store-relative keys (with their sizes) that no block marker covers: the labels and
        tables the post-processing writes, the coordinates, the sampled states and every
        array's metadata. Progress (markers and live/), flags and the root metadata (rebuilt
        from a spec) are not data."""
        fs, path = _fs(self.url, self.storage_options)
        out = {}
        block_arrays = tuple(f"{name}/c/" for name in CELL_VARIABLES if name not in POSTPROCESSED)
        for p, d in fs.find(path, detail=True).items():
            key = p[len(path) + 1:] if p.startswith(path) else p.lstrip("/")
            if (key in ("zarr.json", "cancel", CHECKSUMS) or key.startswith(("progress/", f"{LIVE}/", "sampling.json"))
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
        self._verify_root(report, repair, spec)
        study = self._study_of_layout()
        if study is not None:
            self._verify_layout(report, study, repair)
        if _local(fs) and not fs.exists(f"{path}/progress"):  # object stores have no empty folders
            report.problems.append("progress/ is missing: every block counts as not done")
            if repair:
                fs.makedirs(f"{path}/progress", exist_ok=True)
        markers = self._markers()
        report.stray = _stray_markers(fs, path, markers)
        changed = _chunk_check(fs, path, deep)
        _verify_blocks(report, markers, changed)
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
            expected_blocks |= _verify_seal(report, manifest, changed)
        report.missing = sorted(expected_blocks - set(markers))
        if repair:
            self._repair(fs, path, report, unsealed=bool(unreadable) or (finished and manifest is None))
        return report

    def _verify_root(self, report: "Verification", repair: bool, spec: StudySpec | dict | None) -> None:
        """`verify`'s first step: the root metadata is readable, or rebuilt from `spec` by a repair."""
        if not self.root_readable():
            if repair and spec is not None:
                self.rebuild_root(Study.from_spec(spec))
                report.repaired.append("root metadata rebuilt from the spec")
            else:
                report.problems.append("the root metadata (zarr.json) cannot be read: resume the study through the "
                                       "service (its registry keeps the spec) or `pgt verify --repair --spec FILE`")

    def _verify_layout(self, report: "Verification", study: Study, repair: bool) -> None:
        """Every array the spec implies is there; a repair lays the missing ones out again."""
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

    def _repair(self, fs, path: str, report: "Verification", unsealed: bool) -> None:
        """Remove what `verify` found damaged (the markers of damaged blocks and their damaged
        chunks, stray markers, damaged labels and tables), unseal a study that is not whole,
        and lay out again what the spec determines: the next resume recomputes the rest."""
        for block, bad in report.damaged.items():
            for item in bad:
                key = item.split(" ", 1)[0]
                if not item.endswith("missing") and fs.exists(f"{path}/{key}"):
                    fs.rm(f"{path}/{key}")
            fs.rm(self._marker(block))
        for name in report.stray:
            fs.rm(f"{path}/progress/{name}")
        keys = [item.split(" ", 1)[0] for item in report.postprocessed]
        for key in keys:
            if fs.exists(f"{path}/{key}"):
                fs.rm(f"{path}/{key}")
        if report.damaged or report.missing or keys or unsealed:
            self.clear_checksums()  # resumed and labelled again, then sealed anew
        if keys and self.root_readable():
            self._restore(Study.from_spec(self.spec()), keys)


def _stray_markers(fs, path: str, markers: dict[tuple[int, ...], dict]) -> list[str]:
    """The entries of progress/ that are neither a block's marker nor a marker being written."""
    names = set()
    if fs.exists(f"{path}/progress"):
        names = {p.rsplit("/", 1)[-1] for p in fs.ls(f"{path}/progress", detail=False)}
    return sorted(n for n in names if ".partial-" not in n
                  and n not in {".".join(map(str, b)) for b in markers})


def _chunk_check(fs, path: str, deep: bool) -> Callable[[str, list], str | None]:
    """What is wrong with a stored object against its recorded [size, CRC-32] (None: nothing):
    deep, its CRC-32 (reads it); shallow, its size (from one listing of the store, made here)."""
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

    return changed


def _verify_blocks(report: "Verification", markers: dict[tuple[int, ...], dict],
                   changed: Callable[[str, list], str | None]) -> None:
    """The data behind every marker: its recorded chunks, each as `changed` checks it."""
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


def _verify_seal(report: "Verification", manifest: dict, changed: Callable[[str, list], str | None]) -> set:
    """Every object the seal covers against its recorded checksum; returns the sealed blocks."""
    for key, expected in manifest["chunks"].items():
        why = changed(key, expected) if isinstance(expected, list) and len(expected) == 2 else f"{key} entry"
        if why:
            report.postprocessed.append(why)
    report.sealed = True
    return {tuple(b) for b in manifest["blocks"] if isinstance(b, list)}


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
