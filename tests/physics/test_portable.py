"""The same bits on every CPU: pgtcore's stiffness tables, and what the kernels make of them,
do not depend on the SIMD level numpy's loops are picked by (pgtcore/portable.py).

numpy lets a process switch its dispatched loops off (NPY_DISABLE_CPU_FEATURES): a
subprocess with every dispatched feature of this CPU off computes what a worker on a CPU
without them (AVX2 or older instead of AVX-512, say) would. Before portable.py the tables'
coefficients differed in their last bits here (AVX-512 host, 2026-12-25), and so did a
chaotic cell's end point after 5,000 periods."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy._core import _multiarray_umath as umath

from pgtcore import portable

from procs import ROOT

# what a worker feeds its kernels: the tables' coefficients, the step grid's coefficient
# table and the fastest linear frequency (the step size). The kernels are Numba's code, no
# numpy loop: with these equal, the continuation test's chain (30 cells, some of 5,017
# periods) was bit-identical too (checked by hand, docs/kernel.md); a cell through the kernel
# here would cost a cold clone's subprocess the kernels' whole compile (130 s)
_FINGERPRINT = """
import hashlib, json
import numpy as np
import pgtcore
from pgtcore.integration import Integration, fastest_natural_frequency, prepare
from pgtcore.mesh import mesh_tables
out = {}
for ring in ("internal", "external-equivalent"):
    p = pgtcore.Params(omega=2.7, eps1=0.035, eps2=0.035, ring_tooth=ring)
    digest = lambda a: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
    out[ring] = {"coeffs": digest(mesh_tables(p).coeffs), "table": digest(prepare(p, Integration()).g[4]),
                 "fastest": repr(fastest_natural_frequency(p.replace(omega=1.0, eps1=0.0, eps2=0.0, F1=0.0, F2=0.0)))}
print(json.dumps(out))
"""


def _fingerprint(env: dict[str, str]) -> dict:
    done = subprocess.run([sys.executable, "-c", _FINGERPRINT], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_tables_and_the_kernels_do_not_depend_on_numpys_simd_level():
    dispatched = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    if not dispatched:
        pytest.skip("numpy dispatches no loop beyond its baseline on this CPU: nothing to switch off")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    full = _fingerprint(env)
    baseline = _fingerprint({**env, "NPY_DISABLE_CPU_FEATURES": " ".join(dispatched)})
    assert baseline == full, (dispatched, full, baseline)


@pytest.mark.parametrize("name,reference", [("tan", math.tan), ("arccos", math.acos), ("arctan", math.atan),
                                            ("log", math.log)])
def test_each_function_is_the_c_librarys_and_keeps_numpys_answers_outside_its_domain(name, reference):
    f = getattr(portable, name)
    x = np.linspace(0.01, 0.99, 97)
    assert f(x).dtype == float and [float(v) for v in f(x)] == [reference(float(v)) for v in x]
    assert isinstance(f(0.5), float) and f(0.5) == reference(0.5)
    assert f(np.array([[0.2, 0.3]])).shape == (1, 2)
    if name == "arccos":
        assert math.isnan(f(1.5)) and np.isnan(f(np.array([-2.0]))).all()
    if name == "log":
        assert f(0.0) == -math.inf and math.isnan(f(-1.0))
    assert [float(v) for v in portable.arctan2(x, x[::-1])] == [math.atan2(a, b) for a, b in zip(x, x[::-1])]
    assert np.array_equal(portable.cube(x), x * x * x) and portable.cube(x).dtype == float
