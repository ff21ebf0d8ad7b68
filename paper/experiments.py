"""Which studies the reproduction runs: the paper's experiments (specs in examples/paper/)
under the model variants that decide what the paper leaves open."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]  # the checkout: paper/ sits beside examples/
SPECS = ROOT / "examples" / "paper"
DEFAULT_DATA = ROOT / "data" / "reproduction"  # the reproduction's stores, unless told otherwise
LEVELS = ("quick", "full", "smoke")  # smoke: the smallest slice, for the tests


@dataclass(frozen=True)
class Variant:
    key: str  # file-name safe
    label: str
    model: str  # a pgtcore preset
    params: tuple[tuple[str, float], ...] = ()
    question: str = ""
    integration: tuple[tuple[str, str], ...] = ()


VARIANTS = (
    Variant("table1", "table1 (default)", "table1", question="the project's reading of the paper"),
    Variant("literal-k", "K_r = K_s (Eq. 26 literal)", "paper-literal-stiffness",
            question="does the literal Eq. (26) reading move it?"),
    Variant("ext-ring", "external-equivalent ring tooth", "external-ring-tooth",
            question="does the ring tooth model (the reviewer's finding) move it?"),
    Variant("phase0", "ring mesh phase 0", "ring-phase-0", question="does the ring mesh phase move it?"),
    Variant("no-temp", "temperature effect off", "no-temperature", question="does the temperature stiffness move it?"),
    Variant("fref100", "F_ref = 100 N/mm", "table1", (("reference_line_load", 100.0),),
            question="does the temperature stiffness's reference load move it?"),
    Variant("fref1000", "F_ref = 1000 N/mm", "table1", (("reference_line_load", 1000.0),)),
    Variant("no-friction", "friction off (mu = 0)", "no-friction", question="does friction move it?"),
    Variant("rectangular", "rectangular stiffness", "rectangular", question="does the stiffness waveform move it?"),
    Variant("harmonic", "harmonic stiffness", "harmonic"),
    Variant("harmonic-mu0-phase0", "harmonic, mu 0, ring phase 0", "harmonic-frictionless-phase-0"),
    Variant("symmetric", "table1, planet-symmetric subspace", "table1", integration=(("subspace", "symmetric"),),
            question="does judging stability only among planet-symmetric states (as a simulation that never breaks "
                     "the planets' symmetry does) move it?"),
)
VARIANT = {v.key: v for v in VARIANTS}


@dataclass(frozen=True)
class Experiment:
    key: str  # the spec file's stem
    title: str
    variants: tuple[str, ...]
    full_variants: tuple[str, ...] | None = None  # where the full resolution cannot afford every variant

    def variants_at(self, level: str) -> tuple[str, ...]:
        return self.full_variants if level == "full" and self.full_variants is not None else self.variants

    def spec(self, level: str, variant: str) -> dict:
        """The spec file of `level` with the variant's preset and parameter overrides."""
        spec = yaml.safe_load((SPECS / level / f"{self.key}.yaml").read_text())
        v = VARIANT[variant]
        spec["model"] = v.model
        spec["params"] = {**spec.get("params", {}), **dict(v.params)}
        if v.integration:
            spec["integration"] = {**spec.get("integration", {}), **dict(v.integration)}
        spec["name"] = f"{spec.get('name', self.key)} [{v.label}]"
        spec["tags"] = [*spec.get("tags", []), f"variant:{v.key}"]
        return spec


ALL = tuple(v.key for v in VARIANTS)
EXPERIMENTS = (
    Experiment("fig10_eps", "Figs. 10-11: eps scan at omega 2.7", ALL),
    Experiment("fig12_F", "Figs. 12-13: F scan at omega 1, eps 0.21", ALL),
    # full: 1.8 M cells a variant; the symmetric subspace is compared on fig17_basins instead
    Experiment("fig14_omega", "Figs. 14-15: omega scan, Sect. 4.2", ("table1", "symmetric"), ("table1",)),
    Experiment("fig17_basins", "Figs. 16-17: the panel omegas", ("table1", "symmetric")),
    Experiment("sect42_variants", "Sect. 4.2 panel omegas under each variant", ALL),
)
EXPERIMENT = {e.key: e for e in EXPERIMENTS}
