// pgt-study page: the panels of what a spec adds beyond a one-parameter study: continued
// branches and two-parameter curves (orbit_continuation), a comparison with another study
// (/compare), physical or dimensionless units on every figure (a spec's physical section), and
// the fates of the chaotic transients (/fates). Loaded before app.js; it uses app.js's $, api,
// loadImg, state, loadFigures and drawBasin only inside functions (called after both loaded).
// app.js calls pgtFeatures.options(url) for every figure, reset() when a study opens and
// open(id, status) once it is done. Each panel is shown only when its study has it: the
// status's `features` (the spec's sections) and the routes' answers (409: nothing yet).
"use strict";
window.pgtFeatures = (() => {
  let units = null;      // null: each route's default (physical where the spec has the scales)
  let opened = null;     // the study whose panels are shown
  const root = () => document.getElementById("features");

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function withQuery(url, key, value) {
    return url + (url.includes("?") ? "&" : "?") + key + "=" + encodeURIComponent(value);
  }

  // every figure of the page through here (app.js's loadImg): the units asked for
  function options(url) {
    return units && !/[?&]units=/.test(url) ? withQuery(url, "units", units) : url;
  }

  function reset() {
    units = null; opened = null;
    if (root()) { root().innerHTML = ""; delete root().dataset.ready; }
  }

  function panel(id, title) {
    // into its own slot (open() lays the slots out in order): the panels come in the same
    // order however their answers arrive
    const sec = el("section", { id, class: "feature" });
    sec.appendChild(el("h3", {}, title));
    (document.getElementById("slot-" + id) || root()).appendChild(sec);
    return sec;
  }

  function figure(parent, id, caption, alt) {
    const fig = el("figure", { class: "feature-figure" });
    fig.appendChild(el("figcaption", {}, caption));
    const img = el("img", { id, alt, hidden: "" });
    fig.appendChild(img);
    const why = el("p", { class: "hint", id: id + "-status" }, "drawing…");
    fig.appendChild(why);
    parent.appendChild(fig);
    return img;
  }

  async function show(img, url) {
    // loadImg, with its answer under the figure: a 409/422's reason instead of a broken image
    const why = document.getElementById(img.id + "-status");
    const ok = await loadImg(img, url);
    if (why) why.textContent = ok ? "" : img.alt;
    if (!ok) img.hidden = true;
    return ok;
  }

  function table(parent, head, rows, cls) {
    const t = el("table", { class: cls || "" });
    const tr = el("tr");
    for (const h of head) tr.appendChild(el("th", {}, h));
    t.appendChild(el("thead")).appendChild(tr);
    const body = t.appendChild(el("tbody"));
    for (const r of rows) {
      const row = el("tr");
      for (const v of r) row.appendChild(el("td", {}, v === null || v === undefined ? "–" : String(v)));
      body.appendChild(row);
    }
    parent.appendChild(t);
    return t;
  }

  const num = (v, d) => (v === null || v === undefined || Number.isNaN(Number(v)) ? "–" : Number(v).toPrecision(d || 4));
  const pct = (f) => (f === null || f === undefined ? "–" : (100 * f).toFixed(f < 0.1 ? 1 : 0) + " %");

  // -- units -------------------------------------------------------------------------------
  function unitsControl(id) {
    const sec = panel("f-units", "Units");
    const label = el("label", {}, "figures in ");
    const sel = el("select", { id: "units" });
    sel.appendChild(el("option", { value: "physical" }, "physical units (µm, mm/s, Hz; the spec's physical section)"));
    sel.appendChild(el("option", { value: "dimensionless" }, "the model's dimensionless units (x / D0, t = w_n tau)"));
    sel.value = units || "physical";
    label.appendChild(sel);
    sec.appendChild(label);
    sel.addEventListener("change", () => {
      units = sel.value;
      if (opened !== id) return;
      // every figure drawn so far again, in the units chosen (app.js's loadImg keeps each URL)
      for (const img of document.querySelectorAll("#study img")) {
        if (img.dataset.url) loadImg(img, img.dataset.url);
      }
    });
  }

  // -- orbit continuation --------------------------------------------------------------------
  async function continuation(id) {
    const sec = panel("f-continuation", "Continued periodic-orbit branches");
    const r = await api(`/studies/${id}/orbit-continuation`);
    if (!r.ok) {
      sec.appendChild(el("p", { class: "hint" }, `(${r.status}) ${JSON.stringify((r.body && r.body.detail) || "")}`));
      return;
    }
    const oc = r.body;
    if (!oc.branches.length) {
      sec.appendChild(el("p", { class: "hint" }, `no branch was continued: ${oc.reason || oc.status}`));
      return;
    }
    const figs = sec.appendChild(el("div", { class: "grid2" }));
    show(figure(figs, "oc-branches", "Branches on the grid's bifurcation diagram (solid: stable, dashed: unstable; " +
                "markers: the located bifurcations) and their largest |multiplier|", "continued branches"),
         `/studies/${id}/orbit-continuation?view=branches&format=png`);
    if (oc.curves.length) {
      show(figure(figs, "oc-curves", `Two-parameter curves of the located points (${oc.curves.length} ` +
                  `curve${oc.curves.length > 1 ? "s" : ""})`, "two-parameter curves"),
           `/studies/${id}/orbit-continuation?view=curves&format=png`);
    }
    const p = oc.parameter.join(" = ");
    sec.appendChild(el("h4", {}, "Located bifurcations"));
    if (oc.bifurcations.length) {
      table(sec, ["type", "branch", p, "± tolerance"],
            oc.bifurcations.map((b) => [b.type, b.branch, num(b.value, 6), num(b.tolerance, 2)]), "oc-bifurcations");
    } else {
      sec.appendChild(el("p", { class: "hint" }, "none on the continued branches"));
    }
    sec.appendChild(el("h4", {}, "Branches"));
    table(sec, ["branch", "period", "from branch", "points", "stable", `${p} range`, "stopped"],
          oc.branches.map((b) => [b.branch, "P" + b.period, b.parent >= 0 ? b.parent : "start", b.value.length,
                                  pct(b.stable.filter(Boolean).length / Math.max(b.stable.length, 1)),
                                  `${num(Math.min(...b.value), 4)} – ${num(Math.max(...b.value), 4)}`, b.stop]),
          "oc-branches-table");
  }

  // -- compare -------------------------------------------------------------------------------
  function compareWith() {
    const m = location.hash.match(/\/compare\/([\w-]+)/);
    return m ? m[1] : null;
  }

  async function compare(id, st) {
    const list = await api("/studies?limit=100");
    const others = ((list.body && list.body.items) || []).filter((s) => s.id !== id && s.state === "done" &&
      s.scan_name === st.scan_name && !(s.features || []).includes("scan2"));
    if (!others.length) return;
    const sec = panel("f-compare", "Compare with another study");
    const label = el("label", {}, "study ");
    const sel = el("select", { id: "compare-with" });
    sel.appendChild(el("option", { value: "" }, `(one of ${others.length} done, scanning ${st.scan_name})`));
    for (const s of others) sel.appendChild(el("option", { value: s.id }, `${s.name || "(unnamed)"} — ${s.id.slice(0, 8)}`));
    label.appendChild(sel);
    sec.appendChild(label);
    sec.appendChild(el("span", { class: "hint" }, " by response class (branch numbers belong to one study)"));
    const figs = sec.appendChild(el("div", { class: "grid2" }));
    const draw = () => {
      figs.innerHTML = "";
      const other = sel.value;
      if (!other) return;
      const pair = `studies=${id},${other}`;
      show(figure(figs, "cmp-fractions", "Basin fractions by response class", "compared fractions"),
           `/compare?${pair}&what=fractions&format=png`);
      show(figure(figs, "cmp-bifurcation", "Bifurcation diagrams overlaid (colour: study)", "compared bifurcation"),
           `/compare?${pair}&what=bifurcation&format=png`);
      const value = state.scan[Number($("scan-slider").value)];
      if (value !== undefined) {
        show(figure(figs, "cmp-basin", `Cells whose response differs at ${st.scan_name} = ${value} (the slider's value)`,
                    "basin difference"), `/compare?${pair}&what=basin&value=${value}&format=png`);
      }
    };
    sel.addEventListener("change", draw);
    const wanted = compareWith();
    if (wanted && others.some((s) => s.id === wanted)) { sel.value = wanted; draw(); }
  }

  // -- fates of the chaotic transients ----------------------------------------------------------
  async function fates(id, st) {
    const r = await api(`/studies/${id}/fates`);
    if (!r.ok || !r.body.sets.length) return;  // 409: not labelled; no set: no chaotic cell past its horizon
    const sec = panel("f-fates", "Fates of the chaotic sets (cells past their predictability horizon)");
    sec.appendChild(el("p", { class: "hint" }, "each chaotic set of a scan value: its cells, the ones followed on " +
      "to their escape, the escape rate kappa per period (± standard error; or a 95 % bound without an escape) and " +
      "where the escapes go (share with its 95 % interval). The survival curves and kappa are drawn above."));
    const rows = r.body.sets.map((s) => [
      num(s.scan, 5), s.set, s.attractor >= 0 ? `chaotic attractor (label ${s.attractor})` : "transient", s.cells,
      s.followed, s.escapes,
      s.escape_rate !== null && Number.isFinite(s.escape_rate) ? `${num(s.escape_rate, 3)} ± ${num(s.escape_rate_err, 2)}`
        : (s.escape_rate_bound !== null ? `< ${num(s.escape_rate_bound, 2)}` : "–"),
      s.exits.map((e) => `${e.name} ${pct(e.share)} [${pct(e.low)}, ${pct(e.high)}]`).join("; ") || "–"]);
    table(sec, [st.scan_name, "set", "set is", "cells", "followed", "escapes", "kappa / period", "exits to"], rows,
          "fates-table");
    const at = el("p");
    at.appendChild(el("label", {}, "basin fractions a brute force of "));
    const periods = el("input", { id: "fates-at", type: "number", min: "0", value: "1000", style: "width: 6em" });
    at.appendChild(periods);
    at.appendChild(document.createTextNode(" periods would find "));
    const go = el("button", { id: "fates-at-go" }, "show");
    at.appendChild(go);
    sec.appendChild(at);
    const out = sec.appendChild(el("div", { id: "fates-at-out" }));
    go.addEventListener("click", async () => {
      out.innerHTML = "";
      const a = await api(`/studies/${id}/fates?at_periods=${encodeURIComponent(periods.value)}`);
      if (!a.ok) {
        out.appendChild(el("p", { class: "errors" }, `(${a.status}) ${JSON.stringify((a.body && a.body.detail) || "")}`));
        return;
      }
      table(out, [st.scan_name, "attractor", "fraction", "± error"],
            a.body.fractions_at.map((f) => [num(f.scan !== undefined ? f.scan : f[st.scan_name], 5), f.name, pct(f.fraction), pct(f.fraction_err)]));
    });
  }

  async function open(id, st) {
    if (!root() || opened === id) return;
    reset();
    opened = id;
    const has = st.features || [];
    for (const slot of ["f-units", "f-continuation", "f-compare", "f-fates"]) root().appendChild(el("div", { id: "slot-" + slot }));
    if (has.includes("physical")) unitsControl(id);
    const jobs = [];
    if (has.includes("orbit_continuation")) jobs.push(continuation(id));
    if (!has.includes("scan2")) jobs.push(compare(id, st));
    jobs.push(fates(id, st));
    await Promise.all(jobs.map((j) => j.catch((e) => console.error(e))));
    root().dataset.ready = "1";
  }

  return { options, reset, open };
})();
