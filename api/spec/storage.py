"""What is stored and how it is chunked (`store:`)."""

from __future__ import annotations

from pydantic import Field, field_validator

from .common import _is_state_coord, _Strict


class StorageSpec(_Strict):
    """What is stored and how it is chunked: a block (one task) is one chunk of
    `chunk_scan` x `chunk_x` x `chunk_y` cells."""

    poincare_coords: list[str] = Field(default=["x_s1", "v_s1"], description="state coordinates stored at every Poincare point")
    chunk_scan: int = Field(default=4, ge=1, le=4096, description="scan values per block")
    chunk_x: int = Field(default=16, ge=1, le=4096, description="grid x points per block")
    chunk_y: int = Field(default=16, ge=1, le=4096, description="grid y points per block")

    @field_validator("poincare_coords")
    @classmethod
    def _coord_names(cls, names: list[str]) -> list[str]:
        if not names:
            raise ValueError("at least one coordinate")
        if len(set(names)) != len(names):
            raise ValueError("coordinates must be distinct")
        for name in names:
            if not _is_state_coord(name):
                raise ValueError(f"{name!r} is not a state coordinate like x_s1, v_s1, x_r2, v_r3")
        return names
