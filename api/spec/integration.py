"""How each cell is integrated and classified (`integration:`): the method, the transient
and fates budgets, the record."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from .common import _Strict


class IntegrationSpec(_Strict):
    """How each cell is integrated and classified (pgtcore.Integration; docs/model.md).

    `shooting` (default): an adaptive transient of `n_transient` .. `transient_budget`
    periods, periodic orbits solved by Newton (shooting) and confirmed by their Floquet
    multipliers, chaos and quasi-periodicity only with positive evidence over a record of
    `n_record` periods, "undetermined" with its reason otherwise. `fixed`: brute force, a
    transient of exactly `n_transient` periods and one record. `steps_per_period` is a
    minimum: the step never exceeds the fastest natural period / `steps_per_natural_period`.
    """

    method: Literal["shooting", "fixed"] = Field(default="shooting", description="shooting: adaptive transient, Newton on periodic orbits, Floquet verdicts; fixed: brute force")
    n_transient: int = Field(default=32, ge=0, le=1_000_000, description="transient periods before the first check (fixed: all of them)")
    transient_budget: int = Field(default=5000, ge=1, le=1_000_000, description="most periods a cell is integrated: a periodic orbit must capture it by then, and a chaos verdict needs its set to stop escaping (Reason.TRANSIENT otherwise)")
    n_record: int = Field(default=64, ge=2, le=4096, description="recorded periods (Poincare points, rates)")
    steps_per_period: int = Field(default=256, ge=8, le=100_000, description="RK4 steps per forcing period (a minimum)")
    steps_per_natural_period: int = Field(default=32, ge=8, le=4096, description="steps per fastest natural period (bounds the step)")
    early_stop: bool = Field(default=False, description="fixed method: stop a cell's transient once it has converged")
    shoot_tol: float = Field(default=1e-2, gt=0, le=1, description="return distance that starts a Newton solve")
    newton_tol: float = Field(default=1e-10, gt=0, le=1e-4, description="Newton residual accepted for an orbit")
    capture_radius: float = Field(default=0.05, gt=0, le=1, description="relative distance at which a cell is assigned to a known orbit")
    max_period: int = Field(default=32, ge=1, le=2048, description="longest period n searched for")
    chaos_tol: float = Field(default=0.01, ge=0, le=10, description="largest Lyapunov exponent per period (lambda T) above which, beyond 3 standard errors, a response is chaotic")
    probe_start: int = Field(default=256, ge=0, le=1_000_000, description="first period a chaotic or quasi-periodic record is taken at; such a verdict is provisional and stands only once the escapes of its block's cells from chaos have stopped, or at the budget (docs/model.md, transient chaos); escape rates count from here")
    verify_factor: float = Field(default=0.1, gt=0, lt=1, description="a cell's distance to its periodic orbit must fall by this factor before the orbit is its attractor")
    resolve_budget: int = Field(default=20000, ge=1, le=1_000_000, description="periods a cell still undetermined at transient_budget for a reason other than chaos (contracting, inconclusive, only unstable orbits found) goes on to: a slow approach to a stable orbit that a longer run settles")
    fate_samples: int = Field(default=64, ge=0, le=1_000_000, description="cells per scan value followed on past their predictability horizon on a chaotic set, to measure where its escapes lead (its exit distribution); the other cells past their horizon stop there and get that distribution as their fate (docs/model.md, fates). 0 follows every cell to its escape or the budget")
    subspace: Literal["constraint", "symmetric"] = Field(
        default="constraint", description="where stability and Lyapunov exponents are judged: constraint, the whole "
        "physical state space; symmetric, only among states with every planet alike (an invariant subspace when the "
        "planets' meshes are in phase and grid.planets is all): what a simulation that never breaks the planets' "
        "symmetry sees. An orbit stable there but not in the whole space is an attractor only of the symmetric model")

    kernel: Literal["lockstep", "scalar"] | None = Field(
        default=None, description="lockstep: cells in SIMD lockstep, independent of each other, bit-identical to "
        "scalar without orbit sharing, about 2x faster (the default when unset, unless the workers run with "
        "PGT_KERNEL=scalar); scalar: one cell at a time, the reference, stable orbits of earlier cells offered to "
        "later ones")

    @model_validator(mode="after")
    def _budget(self) -> "IntegrationSpec":
        if self.method == "shooting" and self.transient_budget < self.n_transient:
            raise ValueError("transient_budget must be >= n_transient")
        return self

    def kernel_settings(self) -> dict[str, Any]:
        """The keyword settings of pgtcore.evaluate (same names; an unset kernel is left to
        pgtcore's default)."""
        return self.model_dump(exclude_none=True)
