"""Bifurcations along the scan as the paper defines them (Sect. 4.2, Fig. 15).

For an attractor A at one scan value and the cells of its basin at the next value:
* A's response continues (same topology, `continuation`): cells of its basin that now go
  to a response that did not exist before are an **incomplete** bifurcation (a new
  response for part of A's basin while A persists; the new response starts a branch);
  cells that go to another persisting response are a **basin change**, no bifurcation;
* A's response does not continue: a **complete** bifurcation, the response changes for all
  initial values of its basin; the response most of its basin goes to (preferably a new
  one) continues A's branch. Its type comes from the Floquet multipliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .catalogue import NOT_COMPUTED_LABEL, TRANSIENT_LABEL, Attractor
from .continuation import Continuation


@dataclass
class Event:
    scan_index: int  # the event lies between scan values scan_index - 1 and scan_index
    kind: str  # complete | incomplete | basin-change | new
    type: str  # period-doubling | fold | neimark-sacker | grazing | topology | ""
    response_from: int
    response_to: int
    branch_from: int
    branch_to: int
    fraction: float  # share of the source basin (before) that went to response_to (cells with a fate of their own)
    basin_share: float  # the source basin's share of all initial values (before)
    detail: str = ""


def link_scan(catalogues: list[list[Attractor]], labels: list[np.ndarray],
              continuations: list[dict[int, Continuation]]) -> list[Event]:
    """Give every attractor its response and branch ids and list the events.
    continuations[k] maps labels at value k to their continuation at k + 1."""
    events: list[Event] = []
    ids = {"response": 0, "branch": 0}

    def fresh(name: str) -> int:
        ids[name] += 1
        return ids[name] - 1

    for att in catalogues[0] if catalogues else []:
        att.response, att.branch = fresh("response"), fresh("branch")
    for k in range(1, len(catalogues)):
        prev, cur = catalogues[k - 1], catalogues[k]
        by_label = {a.label: a for a in cur}
        cont = continuations[k - 1]
        continued: set[int] = set()
        for a in prev:
            c = cont.get(a.label)
            if c is not None and c.successor is not None and c.successor in by_label:
                b = by_label[c.successor]
                b.response, b.branch = a.response, a.branch
                continued.add(b.label)
        new_labels = {a.label for a in cur} - continued
        # the initial values computed at both values (all of a grid; a sampled study's scan
        # values may have stopped at different sample counts) whose fate is their own at both:
        # a cell past its predictability horizon has a distribution instead (the fate tables)
        both = ((labels[k - 1] != NOT_COMPUTED_LABEL) & (labels[k] != NOT_COMPUTED_LABEL)
                & (labels[k - 1] != TRANSIENT_LABEL) & (labels[k] != TRANSIENT_LABEL))
        total = max(1, int(both.sum()))
        for a in prev:
            cells = (labels[k - 1] == a.label) & both
            n = int(cells.sum())
            if n == 0:
                continue
            after = labels[k][cells]
            dest, counts = np.unique(after[after >= 0], return_counts=True)
            c = cont.get(a.label, Continuation(None, "none"))
            share = n / total
            if c.successor is not None:
                for d, count in zip(dest, counts):
                    if d == c.successor:
                        continue
                    b = by_label[int(d)]
                    if b.label in new_labels:
                        if b.branch < 0:
                            b.response, b.branch = fresh("response"), fresh("branch")
                        events.append(Event(k, "incomplete", _topology(a, b), a.response, b.response, a.branch,
                                            b.branch, count / n, share))
                    else:
                        events.append(Event(k, "basin-change", "", a.response, b.response, a.branch, b.branch,
                                            count / n, share))
                continue
            target = None
            if dest.size:
                ranked = sorted(zip(dest, counts), key=lambda dc: (int(dc[0]) not in new_labels, -dc[1]))
                target = by_label[int(ranked[0][0])]
            if target is not None and target.label in new_labels and target.branch < 0:
                target.response, target.branch = fresh("response"), a.branch
            kind = c.type or (_topology(a, target) if target is not None else "")
            got = float(counts[dest == target.label].sum()) / n if target is not None else 0.0
            events.append(Event(k, "complete", kind, a.response, target.response if target else -1, a.branch,
                                target.branch if target else -1, got, share, c.detail))
        for b in cur:
            if b.branch < 0:
                b.response, b.branch = fresh("response"), fresh("branch")
                events.append(Event(k, "new", "", -1, b.response, -1, b.branch,
                                    1.0, b.cells / max(1, int((labels[k] != -1).sum())), "from initial values without an attractor "
                                    "before (undetermined or unbounded)"))
    return events


def _topology(a: Attractor, b: Attractor | None) -> str:
    if b is None:
        return ""
    return "topology" if (a.motion, a.period) != (b.motion, b.period) else ""

