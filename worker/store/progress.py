"""A campaign's state in its store: the sampled initial values and the sampling rounds, the
cancel flag, one marker per finished block with the checksums of what it wrote, and the live
progress of work under way (`live/`, apart from the markers: never data, never sealed)."""

from __future__ import annotations

import json
import zlib

import numpy as np

from .files import _fs, _write_json_whole
from .schema import CELL_VARIABLES, LIVE, POSTPROCESSED


class StoreProgress:
    """What a campaign has done and is asked to do (a part of `StudyStore`)."""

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

    # -- live progress of work under way ----------------------------------------------------------
    # One small JSON object per running block ("live/0.1.2": cells evaluated so far) or phase
    # ("live/continuation": steps), written whole (temporary name, then rename) by the worker
    # at most every few seconds. In a folder of its own, not in progress/: resume, verify and
    # the seal read every entry of progress/ as a block's marker, and they never look at live/
    # (integrity._checked_keys leaves it out of the seal). A killed worker leaves its last
    # object behind, which says nothing more than "this much was under way"; the campaign
    # reads only the blocks it has in flight and clears the folder when a phase ends.
    def write_live(self, name: str, info: dict) -> None:
        fs, path = _fs(self.url, self.storage_options)
        fs.makedirs(f"{path}/{LIVE}", exist_ok=True)
        _write_json_whole(fs, f"{path}/{LIVE}/{name}", info)

    def read_live(self, name: str) -> dict | None:
        """The live object `name`, or None (none written yet, removed, or unreadable)."""
        fs, path = _fs(self.url, self.storage_options)
        try:
            info = json.loads(fs.cat_file(f"{path}/{LIVE}/{name}"))
        except (OSError, ValueError):
            return None
        return info if isinstance(info, dict) else None

    def clear_live(self) -> None:
        fs, path = _fs(self.url, self.storage_options)
        try:
            if fs.exists(f"{path}/{LIVE}"):
                fs.rm(f"{path}/{LIVE}", recursive=True)
        except OSError:  # progress only: a folder that cannot be removed now is removed next time
            pass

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
