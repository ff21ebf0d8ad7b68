"""The service's one cache concept: `Bounded`, a thread-safe map that keeps the most
recently used entries within a bound, optionally for at most `max_age` seconds.

Every answer the service keeps in memory is one of these (each instance documents its key
and bound where it is made):

- drawn figures, by (study id, study version, the figure's request), 64 MiB of bytes
  (service.render.Renderer);
- answered figures with their headers and ETag, by (path, query string), 64 MiB of bodies
  (service.deps.AnsweredFigures, which service.app.CachedFigures answers repeats from);
- study records as read within RECENT_SECONDS, by study id, 4096 studies (service.deps);
- a figure's file name with the study version it was drawn for, by the figure's request
  without the version, 4096 figures (service.routes.answer);
- a study's spec as a typed StudySpec (and its Study), by study id, 4096 studies: a study's
  spec never changes once submitted (service.deps.typed);
- in a render process, a spec's StudySpec by the spec's JSON text, 64 specs
  (service.render.typed_spec).

Past its bound a cache drops its least recently used entries (one entry is always kept,
however large); an entry older than `max_age` is not answered and is dropped."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class Bounded(Generic[V]):
    """At most `max_entries` entries and at most `max_bytes` of `size(value)` in all (either
    bound may be None: none), each answered for `max_age` seconds (None: until dropped).
    `hits` and `misses` count the lookups."""

    def __init__(self, *, max_entries: int | None = None, max_bytes: int | None = None,
                 size: Callable[[V], int] = len,  # type: ignore[assignment]
                 max_age: float | None = None) -> None:
        self._entries: OrderedDict[Hashable, tuple[float, V]] = OrderedDict()
        self._max_entries, self._max_bytes, self._size, self._max_age = max_entries, max_bytes, size, max_age
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, key: Hashable) -> V | None:
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None and self._max_age is not None and time.monotonic() - entry[0] >= self._max_age:
                self._drop(key)
                entry = None
            if entry is None:
                self.misses += 1
                return None
            self._entries.move_to_end(key)
            self.hits += 1
            return entry[1]

    def put(self, key: Hashable, value: V, *, at: float | None = None) -> None:
        """Keep `value`; `at` (time.monotonic()) is when it was read, for its age: now by default."""
        with self._lock:
            self._drop(key)
            self._entries[key] = (time.monotonic() if at is None else at, value)
            if self._max_bytes is not None:
                self._bytes += self._size(value)
            while len(self._entries) > 1 and (
                    (self._max_entries is not None and len(self._entries) > self._max_entries)
                    or (self._max_bytes is not None and self._bytes > self._max_bytes)):
                self._drop(next(iter(self._entries)))

    def pop(self, key: Hashable) -> None:
        with self._lock:
            self._drop(key)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._bytes = 0

    def __len__(self) -> int:
        return len(self._entries)

    def _drop(self, key: Hashable) -> None:
        entry = self._entries.pop(key, None)
        if entry is not None and self._max_bytes is not None:
            self._bytes -= self._size(entry[1])
