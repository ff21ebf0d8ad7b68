// pgt-study page: vanilla JS, no CDN. Every figure is the service's own (PNG endpoints);
// the basin map is drawn here from /basin's JSON with the colours the service assigns, so
// that a click maps to a cell.
"use strict";
const $ = (id) => document.getElementById(id);
const state = { study: null, scan: [], basin: null, timer: null, listTimer: null, figuresFor: null };

$("token").value = localStorage.getItem("pgt-token") || "";
$("token").addEventListener("change", () => localStorage.setItem("pgt-token", $("token").value));

function headers(extra) {
  const h = Object.assign({}, extra || {});
  const t = $("token").value.trim();
  if (t) h["Authorization"] = "Bearer " + t;
  return h;
}

async function api(path, opts) {
  opts = opts || {};
  const r = await fetch(path, Object.assign({}, opts, { headers: headers(opts.headers) }));
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  return { status: r.status, ok: r.ok, body };
}

async function loadImg(img, url) {
  // through fetch, so that a bearer token goes with it; errors shown in the alt text
  img.removeAttribute("src");
  img.dataset.loaded = "";
  img.dataset.url = url;  // features.js draws it again in other units
  const r = await fetch(window.pgtFeatures ? pgtFeatures.options(url) : url, { headers: headers() });
  if (!r.ok) { img.alt = "(" + r.status + ") " + (await r.text()).slice(0, 200); return false; }
  const blob = await r.blob();
  img.onload = () => { img.dataset.loaded = "1"; img.hidden = false; };
  img.src = URL.createObjectURL(blob);
  return true;
}

function fmtEta(s) {
  if (s === null || s === undefined) return "–";
  if (s < 90) return Math.round(s) + " s";
  if (s < 5400) return Math.round(s / 60) + " min";
  return (s / 3600).toFixed(1) + " h";
}

function typicalCompile(k) {  // measured on this machine (service/kernels.py), never a guess
  return k.typical_first_seconds == null ? "no compile measured here yet"
    : `typically ${Math.round(k.typical_first_seconds)} s here, measured ${k.typical_measured_on}`;
}

// the continuation's running branch or curve, as api/client.py's step_text writes it
function stepText(step) {
  if (!step || step.points === undefined) return "";
  const where = step.value === null || step.value === undefined ? "" : ` at ${step.parameter} ${Number(Number(step.value).toPrecision(4))}`;
  return `, ${step.kind}${where} (${step.points}/${step.max_points} points)`;
}

function phaseText(st) {
  if (st.phase === "compiling kernels" && st.kernels) {
    const k = st.kernels;
    return `compiling kernels (step ${k.step}/${k.steps} ${k.step_name}, ${Math.round(k.elapsed_seconds)} s; ${typicalCompile(k)})`;
  }
  const cur = st.progress && st.progress.phase;
  if (cur && cur.name === st.phase) return `${st.phase} ${cur.done}/${cur.total} ${cur.unit}${stepText(cur.step)}`;
  return st.phase || st.state;
}

// -- the list ------------------------------------------------------------------------------
async function refreshList() {
  const ready = await api("/ready");
  const k = ready.body && ready.body.kernels;
  const badge = $("kernels");
  if (k && k.state === "compiling") {
    badge.className = "kernels compiling";
    badge.textContent = `compiling kernels: step ${k.step}/${k.steps} (${Math.round(k.elapsed_seconds)} s; ${typicalCompile(k)})`;
  } else {
    badge.className = "kernels";
    badge.textContent = k ? "kernels " + k.state : "";
  }
  const r = await api("/studies?limit=100");
  if (!r.ok) return;
  const tbody = $("studies").querySelector("tbody");
  tbody.innerHTML = "";
  for (const s of r.body.items) {
    const tr = document.createElement("tr");
    tr.className = "study";
    tr.dataset.id = s.id;
    const p = s.progress;
    tr.innerHTML = `<td><b></b><br><span class="hint">${s.id}</span></td><td></td>
      <td class="${s.phase === "compiling kernels" ? "phase-compiling" : ""}"></td>
      <td><span class="bar"><span style="width:${(100 * p.fraction).toFixed(1)}%"></span></span>${(100 * p.fraction).toFixed(1)} %</td>
      <td>${fmtEta(p.eta_seconds)}</td>`;
    tr.children[0].querySelector("b").textContent = s.name || "(unnamed)";
    tr.children[1].textContent = (s.tags || []).join(", ");
    tr.children[2].textContent = phaseText(s);
    tr.addEventListener("click", () => { location.hash = "#/studies/" + s.id; });
    tbody.appendChild(tr);
  }
}

// -- submit --------------------------------------------------------------------------------
function lineOf(text, path) {
  // the line of the field: each key of its path (YAML `key:` or JSON `"key":`) searched from
  // its parent's line on, so that grid.y.num is the `y:` line's num, not the first `num:`
  const keys = path.filter((k) => typeof k !== "number" && !/^\d+$/.test(String(k)));
  if (!keys.length) return null;
  const lines = text.split("\n");
  let from = 0, found = null;
  for (const key of keys) {
    const re = new RegExp(`(^|[\\s{,"])${String(key).replace(/[.*+?^${}()|[\]\\]/g, "\\$&")}"?\\s*:`);
    found = null;
    for (let i = from; i < lines.length; i++) {
      if (re.test(lines[i])) { found = i; break; }
    }
    if (found === null) return from > 0 ? from + 1 : null;  // the deepest key found
    from = found;
  }
  return found + 1;
}

$("submit").addEventListener("click", async () => {
  const text = $("spec").value;
  const list = $("errors");
  list.innerHTML = "";
  $("spec").classList.remove("invalid");
  const r = await api("/studies/text", { method: "POST", body: text.endsWith("\n") ? text : text + "\n",
                                         headers: { "Content-Type": "text/plain" } });
  if (r.status === 202 || r.status === 200) {
    location.hash = "#/studies/" + r.body.id;
    return;
  }
  $("spec").classList.add("invalid");
  const detail = (r.body && r.body.detail) || [{ loc: [], msg: "HTTP " + r.status }];
  for (const e of (Array.isArray(detail) ? detail : [{ loc: [], msg: String(detail) }])) {
    const path = (e.loc || []).filter((x, i) => !(i < 2 && (x === "body" || x === "spec")));
    const li = document.createElement("li");
    const line = lineOf(text, path);
    li.innerHTML = `<span class="field"></span> <span class="msg"></span>`;
    li.dataset.field = path.join(".");
    li.querySelector(".field").textContent = (path.join(".") || "spec") + (line ? ` (line ${line})` : "") + ":";
    li.querySelector(".msg").textContent = e.msg;
    list.appendChild(li);
  }
});

// -- a study -------------------------------------------------------------------------------
function route() {
  const m = location.hash.match(/^#\/studies\/([\w-]+)/);
  clearInterval(state.timer);
  if (m) {
    $("home").hidden = true; $("study").hidden = false;
    openStudy(m[1]);
  } else {
    $("home").hidden = false; $("study").hidden = true;
    state.study = null;
  }
}
window.addEventListener("hashchange", route);

async function openStudy(id) {
  state.study = id; state.basin = null; state.figuresFor = null;
  if (window.pgtFeatures) pgtFeatures.reset();
  $("trajectory").removeAttribute("src"); $("trajectory").dataset.loaded = "";
  $("traj-status").textContent = "no cell selected";
  const tick = async () => {
    const r = await api("/studies/" + id);
    if (!r.ok) { $("study-status").textContent = "HTTP " + r.status; return; }
    const st = r.body;
    $("study-title").textContent = (st.name || "study") + " — " + id;
    const p = st.progress;
    $("study-status").textContent = `${phaseText(st)} · ${p.cells_done}/${p.cells_total} cells (${(100 * p.fraction).toFixed(1)} %) · ETA ${fmtEta(p.eta_seconds)}` + (st.error ? " · " + st.error : "");
    if (st.scan_values && state.scan.length !== st.scan_values.length) {
      state.scan = st.scan_values;
      $("scan-slider").max = String(st.scan_values.length - 1);
    }
    if (p.cells_done > 0 && (!state.basin || st.state === "running" || state.basinVersion !== st.state)) {
      state.basinVersion = st.state;
      await drawBasin();
    }
    if (st.state === "done" && state.figuresFor !== id) {
      state.figuresFor = id;
      await drawBasin();
      loadFigures(id);
      if (window.pgtFeatures) pgtFeatures.open(id, st);
    }
    if (["done", "failed", "cancelled"].includes(st.state)) clearInterval(state.timer);
  };
  await tick();
  state.timer = setInterval(tick, 1500);
}

$("scan-slider").addEventListener("input", () => drawBasin());

async function drawBasin() {
  const id = state.study;
  if (!id || !state.scan.length) return;
  const value = state.scan[Number($("scan-slider").value)];
  $("scan-value").textContent = `${value}`;
  const r = await api(`/studies/${id}/basin?value=${value}`);
  const canvas = $("basin");
  const ctx = canvas.getContext("2d");
  if (!r.ok) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#777"; ctx.font = "14px sans-serif";
    ctx.fillText(r.status === 409 ? "not computed yet" : "HTTP " + r.status, 20, 30);
    return;
  }
  const b = r.body;
  state.basin = b;
  $("scan-value").textContent = `${b.scan_name} = ${b.scan}` + (b.partial ? " (partial)" : "");
  const nx = b.x.length, ny = b.y.length;
  // the map inside margins that hold the axes: ticks and names of both grid coordinates
  const M = plotArea(canvas);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  const cw = M.w / nx, ch = M.h / ny;
  for (let i = 0; i < nx; i++) {
    for (let j = 0; j < ny; j++) {
      const lab = b.labels[i][j];
      ctx.fillStyle = b.colors[String(lab)] || "#bbbbbb";
      ctx.fillRect(M.left + i * cw, M.top + M.h - (j + 1) * ch, Math.ceil(cw), Math.ceil(ch));
    }
  }
  const dx = nx > 1 ? b.x[1] - b.x[0] : 1, dy = ny > 1 ? b.y[1] - b.y[0] : 1;
  const px = (x) => M.left + ((x - b.x[0]) / dx + 0.5) * cw, py = (y) => M.top + M.h - ((y - b.y[0]) / dy + 0.5) * ch;
  drawAxes(ctx, M, b, px, py);
  // each attractor's Poincare points in its branch's colour: orbits large and on top, so a
  // small basin's orbit is not lost among a chaotic set's points
  const byLabel = Object.fromEntries(b.catalogue.map((a) => [a.label, a]));
  const entries = Object.entries(b.points || {}).sort(([l1], [l2]) => ((byLabel[l1] || {}).motion === 1) - ((byLabel[l2] || {}).motion === 1));
  for (const [lab, pts] of entries) {
    const periodic = (byLabel[lab] || {}).motion === 1;
    for (const [x, y] of pts) {
      ctx.beginPath(); ctx.arc(px(x), py(y), periodic ? 6 : 2.5, 0, 2 * Math.PI);
      ctx.fillStyle = b.colors[String(lab)] || "#bbb"; ctx.fill();
      ctx.lineWidth = periodic ? 1.8 : 0.6; ctx.strokeStyle = "black"; ctx.stroke();
    }
  }
  const legend = $("basin-legend");
  legend.innerHTML = "";
  const present = [...new Set(b.labels.flat())].sort((a, c) => a - c);
  for (const lab of present) {
    const a = byLabel[lab];
    const li = document.createElement("li");
    const name = lab < 0 ? b.reserved[String(lab)]
      : a ? `${a.branch >= 0 ? "branch " + a.branch : "label " + lab + " (not yet matched along the scan)"}: ${a.name} (${share(a.fraction)})`
      : `label ${lab}`;
    li.innerHTML = `<i style="background:${b.colors[String(lab)] || "#bbb"}"></i>`;
    li.appendChild(document.createTextNode(name));
    legend.appendChild(li);
  }
  for (const f of ["png", "svg", "pdf"]) $("basin-" + f).href = `/studies/${id}/basin?value=${b.scan}&format=${f}`;
  if (!r.body.partial) loadImg($("lifetime"), `/studies/${id}/lifetime?value=${b.scan}&format=png`);
}

function plotArea(canvas) {
  const left = 54, right = 10, top = 10, bottom = 40;
  return { left, top, w: canvas.width - left - right, h: canvas.height - top - bottom };
}

function niceTicks(lo, hi, n) {
  const step0 = (hi - lo) / Math.max(n, 1), mag = Math.pow(10, Math.floor(Math.log10(step0 || 1)));
  const step = [1, 2, 2.5, 5, 10].map((f) => f * mag).find((s) => s >= step0) || step0;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Number(v.toPrecision(6)));
  return out;
}

function drawAxes(ctx, M, b, px, py) {
  ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.strokeRect(M.left, M.top, M.w, M.h);
  ctx.fillStyle = "#222"; ctx.font = "11px sans-serif";
  ctx.textAlign = "center"; ctx.textBaseline = "top";
  for (const v of niceTicks(b.x[0], b.x[b.x.length - 1], 5)) {
    const x = px(v);
    ctx.beginPath(); ctx.moveTo(x, M.top + M.h); ctx.lineTo(x, M.top + M.h + 4); ctx.stroke();
    ctx.fillText(String(v), x, M.top + M.h + 6);
  }
  ctx.fillText(b.x_name + " / D0", M.left + M.w / 2, M.top + M.h + 22);
  ctx.textAlign = "right"; ctx.textBaseline = "middle";
  for (const v of niceTicks(b.y[0], b.y[b.y.length - 1], 5)) {
    const y = py(v);
    ctx.beginPath(); ctx.moveTo(M.left - 4, y); ctx.lineTo(M.left, y); ctx.stroke();
    ctx.fillText(String(v), M.left - 6, y);
  }
  ctx.save(); ctx.translate(12, M.top + M.h / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = "center";
  ctx.fillText(b.y_name + " / D0", 0, 0); ctx.restore();
}

function share(f) {
  // never "0 %" for an attractor that has cells
  if (f === null || f === undefined) return "?";
  const p = 100 * f;
  if (p === 0) return "0 %";
  if (p < 0.1) return "< 0.1 %";
  return (p < 10 ? p.toFixed(1) : Math.round(p)) + " %";
}

// periods drawn on a cell's attractor: its spectrum's resolution is f_mesh / 64, well below the
// f_mesh / n of a period-n subharmonic (docs/guide.md, "The page")
const TRAJECTORY_PERIODS = 64;

$("basin").addEventListener("click", async (ev) => {
  const b = state.basin;
  if (!b) return;
  const canvas = $("basin");
  const rect = canvas.getBoundingClientRect();
  const M = plotArea(canvas), sx = canvas.width / rect.width, sy = canvas.height / rect.height;
  const cx = (ev.clientX - rect.left) * sx - M.left, cy = M.top + M.h - (ev.clientY - rect.top) * sy;
  if (cx < 0 || cy < 0 || cx > M.w || cy > M.h) return;  // a click on the axes, not on a cell
  const i = Math.min(b.x.length - 1, Math.floor(cx / M.w * b.x.length));
  const j = Math.min(b.y.length - 1, Math.floor(cy / M.h * b.y.length));
  const x = b.x[i], y = b.y[j];
  $("traj-what").textContent = `${b.x_name} = ${x.toFixed(3)}, ${b.y_name} = ${y.toFixed(3)}, ${b.scan_name} = ${b.scan}`;
  $("traj-status").textContent = "drawing the stored attractor…";
  $("traj-evidence").textContent = "";
  const query = `value=${b.scan}&x=${x}&y=${y}&periods=${TRAJECTORY_PERIODS}&transient=true`;
  const stored = await api(`/studies/${state.study}/trajectory?${query}`);
  if (stored.ok) $("traj-evidence").textContent = evidenceLine(stored.body);
  const ok = await loadImg($("trajectory"), `/studies/${state.study}/trajectory?${query}&format=png`);
  $("traj-status").textContent = ok ? `label ${b.labels[i][j]} (as stored; the right panel replays its transient)` : $("trajectory").alt;
});

function evidenceLine(t) {
  // the class the study stored, with the evidence it rests on (never a fresh classification),
  // as the service words it (the vocabulary's names)
  return t.evidence;
}

async function loadFigures(id) {
  const figs = { bifurcation: "bifurcation", fractions: "fractions", rates: "dsr", branches: "branches", sections: "sections",
                 survival: "escape-rates" };
  for (const [img, path] of Object.entries(figs)) loadImg($(img), `/studies/${id}/${path}?format=png`);
  const ev = await api(`/studies/${id}/events`);
  const tbody = $("events").querySelector("tbody");
  tbody.innerHTML = "";
  for (const e of (ev.body && ev.body.events) || []) {
    const tr = document.createElement("tr");
    for (const v of [e.scan, e.kind, e.type, e.branch_from, e.branch_to, e.fraction === null ? "" : Number(e.fraction).toFixed(3), e.detail]) {
      const td = document.createElement("td"); td.textContent = v === undefined ? "" : String(v); tr.appendChild(td);
    }
    tbody.appendChild(tr);
  }
  if (!tbody.children.length) tbody.innerHTML = "<tr><td colspan=7 class=hint>no bifurcation events</td></tr>";
  $("export-cat").href = `/studies/${id}/export?table=catalogue`;
  $("export-ev").href = `/studies/${id}/export?table=events`;
  $("export-nc").href = `/studies/${id}/export?format=netcdf`;
}

async function act(what) {
  const id = state.study;
  if (!id) return;
  if (what === "delete" && !confirm("Delete this study and its stored results?")) return;
  const r = await api(what === "delete" ? `/studies/${id}` : `/studies/${id}/${what}`,
                      { method: what === "delete" ? "DELETE" : "POST" });
  $("action-status").textContent = r.ok ? `${what}: done` : `${what}: HTTP ${r.status} ${(r.body && JSON.stringify(r.body.detail)) || ""}`;
  if (r.ok && what === "delete") { location.hash = "#"; return; }
  if (r.ok) openStudy(id);
}
for (const what of ["cancel", "resume", "delete"]) $("btn-" + what).addEventListener("click", () => act(what));

route();
refreshList();
state.listTimer = setInterval(() => { if (!$("home").hidden) refreshList(); }, 1500);
