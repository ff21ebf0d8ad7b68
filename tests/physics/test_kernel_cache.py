"""The kernels' on-disk cache is keyed on every source of the kernel package (numba issue
1833: Numba's own stamp is the file of the function only, so an edited callee in another
file would leave its caller's stale machine code in place)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

from pgtcore import _kernel
from pgtcore._kernel import cache

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").exists())


def _dispatchers():
    for module in (_kernel.cell, _kernel.classify, _kernel.events, _kernel.layout, _kernel.linalg, _kernel.newton,
                   _kernel.record, _kernel.rhs, _kernel.step):
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == module.__name__:
                yield name, obj


def test_every_kernel_is_cached_under_the_package_stamp():
    kernels = dict(_dispatchers())
    assert len(kernels) > 40  # the whole kernel, not a sample
    stamp = cache.sources_hash(Path(_kernel.__file__).parent)
    for name, dispatcher in kernels.items():
        assert isinstance(dispatcher._cache, cache.PackageCache), name
        assert dispatcher._cache._impl.locator.get_source_stamp() == stamp, name


_CALLER = """
    from pgtcore._kernel.cache import kernel
    from .callee import constant

    @kernel
    def caller(x):
        return x + constant()
"""
_CALLEE = """
    from pgtcore._kernel.cache import kernel

    @kernel(inline="always")
    def constant():
        return {value}
"""
_RUN = """
import json, sys
sys.path.insert(0, {root!r})
sys.path.insert(0, {tmp!r})
from kernels.caller import caller
print(json.dumps([caller(1.0), sum(caller.stats.cache_hits.values()), sum(caller.stats.cache_misses.values())]))
"""


def test_an_edit_in_another_kernel_file_recompiles(tmp_path):
    package = tmp_path / "kernels"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "caller.py").write_text(textwrap.dedent(_CALLER))

    def run(value: float) -> list[float]:
        (package / "callee.py").write_text(textwrap.dedent(_CALLEE).format(value=value))
        script = _RUN.format(root=str(ROOT), tmp=str(tmp_path))
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300)
        return json.loads(out.stdout.strip().splitlines()[-1])

    assert run(2.0) == [3.0, 0, 1]  # compiled and saved
    assert run(2.0) == [3.0, 1, 0]  # loaded from the cache
    assert run(5.0) == [6.0, 0, 1]  # the callee's file changed: recompiled, not the stale 3.0


def test_entry_points_skip_dispatch_per_planet_count():
    """`LiteralEntry` calls the compiled overload of each planet count: a later call with
    another count must not reuse the first one's machine code (n is a compile-time constant)."""
    import numpy as np

    import pgtcore
    from pgtcore import _kernel as K

    for n in (3, 2, 3):
        p = pgtcore.Params(n_planets=n)
        prep = pgtcore.prepare(p, pgtcore.Integration())
        grid, tables = prep.grid, pgtcore.mesh_tables(p)
        offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
        args = (grid.tau0, grid.dtau, grid.piece, grid.wrap, tables.breaks, tables.coeffs, offsets, prep.model,
                7 * n + 1)
        direct = K.rhs.coefficient_table(n, *args)  # through Numba's dispatcher
        np.testing.assert_array_equal(K.coefficient_table(n, *args), direct)
        assert direct.shape == (len(grid.tau0), 3, 7 * n + 1)
    assert {key[0] for key in K.coefficient_table._compiled} >= {2, 3}


def test_no_kernel_call_passes_a_literal_int_or_bool():
    """Numba types a constant argument as a literal (`Literal[bool](False)`, `Literal[int](0)`)
    and compiles the callee once per distinct literal: `_advance_step` was compiled four times
    and `_advance_period` three (True / False recording, 0 / a count of dense samples), ~85 s
    of a fresh clone's compile. Calls between kernels pass np.int64(...) / np.bool_(...)
    instead; only the planet count and the lane width are literals on purpose (`literally`),
    and inlined kernels are typed at their call site anyway."""
    import ast

    files = sorted((ROOT / "pgtcore" / "_kernel").glob("*.py"))
    trees = {f: ast.parse(f.read_text()) for f in files}
    inline: dict[str, bool] = {}
    for tree in trees.values():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any("kernel" in ast.unparse(d) for d in node.decorator_list):
                inline[node.name] = any("inline" in ast.unparse(d) for d in node.decorator_list)
    assert len(inline) > 60
    literal_width = {("_lockstep_cells", 1)}
    found = [f"{f.name}:{call.lineno} {call.func.id} argument {i}: {ast.unparse(arg)}"
             for f, tree in trees.items() for call in ast.walk(tree)
             if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and inline.get(call.func.id) is False
             for i, arg in enumerate(call.args)
             if i > 0 and (call.func.id, i) not in literal_width and isinstance(arg, ast.Constant)
             and isinstance(arg.value, (bool, int))]
    assert not found, found


_INLINED_NEST = """
    import hashlib, sys
    import numpy as np
    from numba import njit, typeof, types
    from pgtcore._kernel import inlining, layout, rhs
    print(inlining.install(sys.argv[1] == "on"))

    @njit
    def step(y, h, c0, cm, c1, regime, model, ws, out):  # _rk4 inlines _rhs four times
        rhs._rk4(3, y, h, c0, cm, c1, regime, model, ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6], out)

    v = np.empty(12)
    sig = (typeof(v), types.float64, typeof(v), typeof(v), typeof(v), typeof(np.empty(6, dtype=np.int64)),
           typeof(v), typeof(np.empty((layout.N_WS, 12))), typeof(v))
    step.compile(sig)
    print(hashlib.sha256(step.inspect_llvm(sig).encode()).hexdigest())
"""


@pytest.mark.slow  # two processes that compile an inlined nest without the cache, 11 s
def test_the_inliner_without_copies_gives_the_same_llvm_ir():
    """pgtcore/_kernel/inlining.py: an inline="always" nest of the kernel (`_rk4` and its
    four `_rhs`) compiles to the same LLVM IR with Numba's deep copies and without them."""
    from pgtcore._kernel import inlining

    if not inlining.applies():
        pytest.skip("this Numba's inliner is not the one the fix was read against: Numba's own is used")
    runs = {}
    for mode in ("off", "on"):
        out = subprocess.run([sys.executable, "-c", textwrap.dedent(_INLINED_NEST), mode], cwd=ROOT, check=True,
                             capture_output=True, text=True, env={**os.environ, "NUMBA_DISABLE_CACHE": "1"})
        installed, digest = out.stdout.split()
        runs[mode] = (installed, digest)
    assert runs["off"][0] == "False" and runs["on"][0] == "True"
    assert runs["on"][1] == runs["off"][1]


def test_import_pgtcore_leaves_numbas_inliner_as_it_found_it():
    """The inliner's fix is in only while the project's kernels compile (or load from the
    cache): before, during and after an evaluate, the rest of the process has Numba's own."""
    code = textwrap.dedent("""
        from numba.core import inline_closurecall as ic
        found = ic.InlineWorker.inline_function
        import pgtcore
        after_import = ic.InlineWorker.inline_function is found
        p = pgtcore.Params()
        pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), method="fixed", n_transient=1, n_record=2,
                         parallel=False)
        print(after_import, ic.InlineWorker.inline_function is found)
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, capture_output=True, text=True)
    assert out.stdout.split() == ["True", "True"], out.stdout + out.stderr


def test_a_kernel_compiles_with_the_inliners_fix_in(monkeypatch):
    import contextlib

    from numba.core import inline_closurecall
    from numba.core.caching import NullCache

    from pgtcore._kernel import cache, inlining

    def one_more(x):
        return x + 1

    dispatcher = cache.kernel(one_more)
    dispatcher._cache = NullCache()  # a test's function: nothing on disk
    seen = []
    fixed = inlining.fixed

    @contextlib.contextmanager
    def spy():
        with fixed() as on:
            seen.append(inline_closurecall.InlineWorker.inline_function is inlining._inline_function)
            yield on

    monkeypatch.setattr(inlining, "fixed", spy)
    assert dispatcher(1) == 2
    assert seen == [inlining.applies()]
    assert inline_closurecall.InlineWorker.inline_function is inlining._NUMBAS_OWN
