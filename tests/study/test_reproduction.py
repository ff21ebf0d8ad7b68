"""The paper reproduction: its linear-response argument against linear theory, and its
smallest slice end to end (campaign engine on a real LocalCluster, stores, verdicts,
report, figures), so that `make reproduce` cannot rot."""

from __future__ import annotations

import re
from pathlib import Path

import pgtcore
import pytest
import yaml

from linear import frequency_response, static_deflection
from api.spec import load_spec
from paper import EXPERIMENTS, reproduce
from paper.claims import CLAIMS
from paper.experiments import SPECS, VARIANTS
from paper.model import linear_contact
from worker.study import Study

ROOT = Path(__file__).resolve().parents[2]


def test_the_linear_contact_argument_agrees_with_linear_theory():
    """Constant stiffness without friction: the always-in-contact response of Fig. 12/13a's
    point (omega 1, eps 0.21, F 0.28) has the static deflection as its mean and the
    frequency-response amplitude. Tolerance 1e-3: the extremes are read off the dense step
    points (h omega ~ 0.025 per step, so the sampled peak is low by ~ (h omega)^2 / 8 ~ 1e-4)."""
    spec = yaml.safe_load((SPECS / "smoke" / "fig12_F.yaml").read_text())
    spec["model"] = "harmonic-frictionless-phase-0"
    spec["params"] |= {"harmonic_amplitude": 0.0}
    lin = linear_contact(spec, 0.28)
    p = pgtcore.Params(omega=1.0, eps1=0.21, eps2=0.21, F1=0.28, F2=0.28, stiffness="harmonic", harmonic_amplitude=0.0,
                       mu_s=0.0, mu_r=0.0, ring_mesh_phase=0.0)
    static = static_deflection(p)[0]
    amplitude = abs(frequency_response(p, 1.0)[0])
    assert lin.period == 1
    assert lin.static == pytest.approx(static, rel=1e-3)
    assert lin.amplitude == pytest.approx(amplitude, rel=1e-3)
    assert lin.minimum == pytest.approx(static - amplitude, abs=2e-3 * amplitude)
    # the paper's "DSR = 1" at this point needs amplitude < static deflection; it is not
    assert amplitude > static and lin.minimum < 0


def test_every_preset_and_variant_resolves_and_is_documented():
    model_doc = (ROOT / "docs" / "model.md").read_text()
    for name in pgtcore.PRESETS:
        pgtcore.Params(**pgtcore.preset_fields(name))
        assert f"`{name}`" in model_doc, f"docs/model.md does not describe preset {name}"
    for e in EXPERIMENTS:
        for level in ("smoke", "quick", "full"):
            for v in e.variants_at(level):
                Study.from_spec(e.spec(level, v))  # every spec file under every variant is a valid study
    with pytest.raises(pgtcore.ParameterError, match="did you mean 'harmonic'"):
        pgtcore.preset_fields("harmonik")


def test_a_misspelt_model_preset_is_reported_at_its_field():
    from worker.study import SpecError

    spec = yaml.safe_load((SPECS / "smoke" / "fig10_eps.yaml").read_text())
    spec["model"] = "table-1"
    with pytest.raises(SpecError) as err:
        Study.from_spec(spec)
    assert err.value.field == "model" and "table1" in str(err.value)


@pytest.mark.slow
def test_the_smallest_slice_runs_end_to_end_and_resumes(tmp_path):
    data, out = tmp_path / "data", tmp_path / "docs" / "reproduction.md"
    variants = {"table1", "harmonic-mu0-phase0"}
    said: list[str] = []
    reproduce("smoke", data=data, out=out, variants=variants, workers=2, say=said.append)
    stores = sorted(p.name for p in (data / "smoke").glob("*.zarr"))
    expected = sorted(f"{e.key}--{v}.zarr" for e in EXPERIMENTS for v in e.variants_at("smoke") if v in variants)
    assert stores == expected
    text = out.read_text()
    for claim in CLAIMS:
        assert f"| {claim.id} |" in text
    # the first panel holds under every reading (docs/model.md): a converged P1 without separation
    assert re.search(r"\| 10-a \|[^\n]*\| \*\*yes\*\* \|", text)
    # the linear argument is computed, not typed: the row names the amplitude ratio
    assert re.search(r"amplitude [0-9.]+ = [0-9.]+ x the mean deflection: it dips below 0", text)
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 20
    for rel in images:
        assert (out.parent / rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", rel
    # a second run reuses every finished store (nothing recomputed) and rewrites the report
    said.clear()
    reproduce("smoke", data=data, out=out, variants=variants, workers=2, say=said.append)
    assert sum("done before" in m for m in said) == len(expected)
    assert out.read_text().split("\n", 3)[3] == text.split("\n", 3)[3]  # same content below the dated header


def test_variants_change_one_reading_each():
    """The sensitivity table is only meaningful if each variant (but the named combination)
    differs from table1 in one reading."""
    base = Study.from_spec(EXPERIMENTS[0].spec("smoke", "table1")).base
    for v in VARIANTS:
        p = Study.from_spec(EXPERIMENTS[0].spec("smoke", v.key)).base
        changed = {f for f in base.to_dict() if getattr(p, f) != getattr(base, f)}
        if v.key in ("table1", "symmetric"):
            assert not changed
        elif v.key == "harmonic-mu0-phase0":
            assert changed == {"stiffness", "mu_s", "mu_r", "ring_mesh_phase"}
        elif v.key == "no-friction":
            assert changed == {"mu_s", "mu_r"}
        else:
            assert len(changed) == 1, (v.key, changed)
    sym = load_spec(EXPERIMENTS[0].spec("smoke", "symmetric"))
    assert sym.integration.subspace == "symmetric" and sym.model_dump(exclude={"integration", "name", "tags"}) == \
        load_spec(EXPERIMENTS[0].spec("smoke", "table1")).model_dump(exclude={"integration", "name", "tags"})
