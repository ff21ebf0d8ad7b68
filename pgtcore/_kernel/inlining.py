"""Numba's `inline="always"` without its two defensive deep copies of every inlined body.

`InlineInlinables` inlines a call by `InlineWorker.inline_function`: it runs the untyped
pipeline on the callee (a fresh IR, built from the bytecode for this one call site) and hands
it to `inline_ir`, which deep-copies that IR before mutating it and once more to return an
"unmutated" copy that `InlineInlinables` drops. Each block is deep-copied on its own, so each
copy holds a copy of the function's whole scope: the cost grows as blocks x variables, per
call site, per level of nesting. In the kernels' RK4 stages (`rk4_lanes` inlines `_rhs_lanes`
four times, `_rk4` inlines `_rhs` four times) these copies were most of the compile time of
`_tangent_step` (12 of its 21 s), and the kernels' first compile is most of a fresh clone's
`make test` (docs/kernel.md, "Compile time").

Here `inline_function` calls `inline_ir` with the copies made no-ops: the IR it passes is
its own and nothing else holds it, and the returned "original" is not used by the only
caller (`InlineInlinables._do_work`, which takes the new blocks). The inlined IR, hence the
machine code, is the same (tests/physics/test_kernel_cache.py compares the LLVM IR of an
inlined nest with and without). The fix is applied only to the Numba sources it was read
against (`_VERIFIED`, hashes of `inline_function` and `inline_ir`); another Numba version
compiles the Numba way, slower and the same. numba/numba#8989 and NVIDIA/numba-cuda#689
describe the same copies.

It is in only while the project's own kernels compile (`fixed()`, around every compile of a
`kernel` dispatcher, pgtcore/_kernel/cache.py): `import pgtcore` leaves Numba's inliner as
it found it, for every other user of Numba in the process."""

from __future__ import annotations

import contextlib
import copy
import hashlib
import inspect
import threading
from collections.abc import Iterator
from typing import Any

from numba.core import inline_closurecall

# sha256 (first 8 hex digits) of the sources of InlineWorker.inline_function and
# InlineWorker.inline_ir as read (numba 0.68.1); `inline_ir` copies through the module's name
# `copy` only in its `copy_ir`
_VERIFIED = {"inline_function": "1b53f183", "inline_ir": "26fd2b76"}
_NUMBAS_OWN = inline_closurecall.InlineWorker.inline_function


def _hash_of(name: str) -> str:
    numbas = _NUMBAS_OWN if name == "inline_function" else getattr(inline_closurecall.InlineWorker, name)
    return hashlib.sha256(inspect.getsource(numbas).encode()).hexdigest()[:8]


class _NoCopy:
    """The `copy` module as `inline_ir` sees it while it inlines a fresh IR."""

    @staticmethod
    def deepcopy(x: Any, memo: Any = None) -> Any:
        return x

    def __getattr__(self, name: str) -> Any:
        return getattr(copy, name)


@contextlib.contextmanager
def _fresh_ir() -> Iterator[None]:
    inline_closurecall.copy = _NoCopy()  # type: ignore[assignment]
    try:
        yield
    finally:
        inline_closurecall.copy = copy


def _inline_function(self: Any, caller_ir: Any, block: Any, i: int, function: Any, arg_typs: Any = None) -> Any:
    callee_ir = self.run_untyped_passes(function)  # may inline (and copy) the callee's own callees
    freevars = function.__code__.co_freevars
    with _fresh_ir():  # Numba's compiler lock is held: no other thread inlines meanwhile
        return self.inline_ir(caller_ir, block, i, callee_ir, freevars, arg_typs=arg_typs)


def applies() -> bool:
    """Whether Numba's inliner is the one this fix was read against."""
    return all(_hash_of(name) == digest for name, digest in _VERIFIED.items())


def install(on: bool = True) -> bool:
    """Inline without the copies (on) or as Numba does (off); returns whether the fix is in."""
    fixed = on and applies()
    inline_closurecall.InlineWorker.inline_function = _inline_function if fixed else _NUMBAS_OWN  # type: ignore[method-assign]
    return fixed


_lock = threading.Lock()
_depth = 0  # compiles of the project's kernels in progress (nested: a kernel's callees; threads)
_found: Any = None  # the inliner as it was found when the first of them began


@contextlib.contextmanager
def fixed() -> Iterator[bool]:
    """The fix in (where it applies) while the block runs, then the inliner as it was found;
    nested and concurrent uses count, the last one out restores. Yields whether it is in."""
    global _depth, _found
    with _lock:
        if _depth == 0:
            _found = inline_closurecall.InlineWorker.inline_function
            inline_closurecall.InlineWorker.inline_function = (  # type: ignore[method-assign]
                _inline_function if applies() else _found)
        _depth += 1
        active = inline_closurecall.InlineWorker.inline_function is _inline_function
    try:
        yield active
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                inline_closurecall.InlineWorker.inline_function = _found  # type: ignore[method-assign]
                _found = None
