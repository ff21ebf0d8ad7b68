"""Worker plugins: load (or compile) the Numba kernels once per worker process."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin


class WarmKernels(WorkerPlugin):
    """Compiles or loads pgtcore's cached kernels when a worker starts, so the first task
    does not pay for it."""

    name = "pgt-warm-kernels"

    def setup(self, worker) -> None:  # noqa: ANN001 (distributed's Worker)
        import pgtcore

        p = pgtcore.Params()
        y0 = pgtcore.initial_states(p, [1.05], [0.0])
        pgtcore.evaluate(p, y0, method="fixed", n_transient=1, n_record=2, parallel=False)
