"""The claims judged against the stores: one Context per model variant over the stores that
exist, and each claim's verdict in it (read by the report and by `python -m paper.orbits`)."""

from __future__ import annotations

from pathlib import Path

from . import figures
from .claims import NA, Context, Verdict
from .evidence import StudyView
from .experiments import EXPERIMENTS, VARIANTS
from .model import linear_contact, orbit_portrait
from .run import store_path


def _portrait(view: StudyView, value: float, a) -> dict:
    return orbit_portrait(view.spec, value, a.state, figures.portrait_periods(a))


def _linear(view: StudyView, value: float):
    return linear_contact(view.spec, value)


def contexts(data: Path, level: str, alias: dict[str, str] | None = None) -> dict[str, Context]:
    """One Context per variant with the stores that exist; `alias` reads one experiment's
    claims from another's store (the sensitivity table takes Sect. 4.2 from the equal-size
    grids of every variant)."""
    out = {}
    for v in VARIANTS:
        views = {}
        for e in EXPERIMENTS:
            path = store_path(data, level, e.key, v.key)
            if path.exists() and v.key in e.variants_at(level):
                try:
                    views[e.key] = StudyView(path)
                except KeyError:  # not labelled yet (interrupted): its claims are not checkable
                    pass
        for target, source in (alias or {}).items():
            if source in views:
                views[target] = views[source]
        if views:
            out[v.key] = Context(views, _portrait, _linear)
    return out


def judge(ctx: Context, claim) -> Verdict:
    if claim.experiment not in ctx.views:
        return Verdict(NA, "study not computed")
    try:
        return claim.check(ctx)
    except KeyError as err:
        return Verdict(NA, str(err).strip("'\""))
