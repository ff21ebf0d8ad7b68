"""`kernel`: Numba's njit with the project's options and an on-disk cache keyed on the
sources of the whole kernel package, not of the one file a function is in.

Numba stamps a cached function with its own file's content only, so a function whose callee
lives in another file keeps its stale machine code after an edit of that callee (numba
issue 1833). Here every kernel function's stamp is the hash of all `.py` files of its
directory and of pgtcore/vocabulary.py (whose codes the kernels freeze as constants): an
edit anywhere in the kernel recompiles everything that could have inlined it."""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba import njit, typeof, types
from numba.core.caching import (CompileResultCacheImpl, FunctionCache, InTreeCacheLocator, UserProvidedCacheLocator,
                                UserWideCacheLocator)

from . import inlining

_VOCABULARY = Path(__file__).resolve().parents[1] / "vocabulary.py"


def _stamps_of(directory: Path) -> tuple[tuple[str, int, int], ...]:
    files = sorted(directory.glob("*.py")) + [_VOCABULARY]
    return tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files if f.exists())


@functools.lru_cache(maxsize=None)
def _hash_of(stamps: tuple[tuple[str, int, int], ...]) -> str:
    # keyed on (path, mtime, size) so that an edit while the process runs is re-hashed
    digest = hashlib.sha256()
    for path, _, _ in stamps:
        digest.update(Path(path).name.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def sources_hash(directory: Path) -> str:
    """The stamp of every kernel function defined in `directory`."""
    return _hash_of(_stamps_of(directory))


class _PackageStamp:
    _py_file: str

    def get_source_stamp(self) -> str:
        return sources_hash(Path(self._py_file).resolve().parent)


class _InTree(_PackageStamp, InTreeCacheLocator):
    pass


class _UserProvided(_PackageStamp, UserProvidedCacheLocator):
    pass


class _UserWide(_PackageStamp, UserWideCacheLocator):
    pass


class _PackageCacheImpl(CompileResultCacheImpl):
    # the order of Numba's own list: NUMBA_CACHE_DIR first, then __pycache__, then ~/.cache
    _locator_classes = [_UserProvided, _InTree, _UserWide]


class PackageCache(FunctionCache):
    _impl_class = _PackageCacheImpl


def kernel(func: Callable[..., Any] | None = None, *, inline: str = "never") -> Any:
    """`@kernel` / `@kernel(inline="always")`: njit without
    fastmath (results are compared bit for bit), NumPy's error model, the GIL released."""

    def wrap(f: Callable[..., Any]) -> Any:
        dispatcher = njit(nogil=True, fastmath=False, error_model="numpy", inline=inline)(f)
        dispatcher._cache = PackageCache(dispatcher.py_func)
        numbas_compile = dispatcher.compile

        @functools.wraps(numbas_compile)
        def compile_(sig: Any) -> Any:
            # Numba's inliner without its deep copies while this kernel (and what it inlines)
            # compiles: the same code, minutes less (inlining.py); Numba's own otherwise
            with inlining.fixed():
                return numbas_compile(sig)

        dispatcher.compile = compile_
        return dispatcher

    return wrap(func) if func is not None else wrap


class LiteralEntry:
    """A kernel entry point called from Python without Numba's dispatch on every call.

    The kernels force their first argument, the planet count, to a compile-time literal
    (`literally(n)`: loops over meshes unroll), and Numba's dispatcher then retries type
    inference on every call from Python before it finds the literal overload (tens of
    milliseconds, a hundred times one period's work). The compiled overload is looked up
    once per (n, argument types) and called directly after that."""

    def __init__(self, dispatcher: Any) -> None:
        self.dispatcher = dispatcher
        self.__doc__ = dispatcher.__doc__
        self._compiled: dict[tuple, Any] = {}

    def __call__(self, n: int, *args: Any) -> Any:
        key = (int(n), *(typeof(a) for a in args))
        compiled = self._compiled.get(key)
        if compiled is not None:
            return compiled(n, *args)
        result = self.dispatcher(n, *args)
        overload = self.dispatcher.overloads.get((types.literal(int(n)), *key[1:]))
        if overload is not None:
            self._compiled[key] = overload.entry_point
        return result
