// pgt-study page: the map view of a two-parameter study (spec scan2). Loaded after app.js and
// using its helpers (api, loadImg, plotArea, drawAxes, share, evidenceLine). For a map study
// the one-axis panels are hidden and this view shows instead: the map (response, coexistence
// or DSR) drawn from GET /map's JSON with the service's colours (and its PNG from the same
// route); a click on the map opens that point's basin (/basin?value=&value2=), a click on the
// basin that cell's trajectory; the figures along the first axis at the point's scan2 value.
"use strict";
const mapState = { study: null, status: null, map: null, basin: null, point: null };

function mapSection() {
  let sec = document.getElementById("map-view");
  if (sec) return sec;
  sec = document.createElement("div");
  sec.id = "map-view";
  sec.hidden = true;
  sec.innerHTML = `
  <div class="grid2">
    <figure>
      <figcaption>Two-parameter map <select id="map-kind"><option value="response">response</option>
        <option value="coexistence">coexisting responses</option><option value="dsr">DSR</option></select>
        <label>initial value: <select id="map-cell"></select></label>
        <span class="hint">click a point for its basin</span></figcaption>
      <canvas id="map-canvas" width="480" height="380"></canvas>
      <ul id="map-legend" class="legend"></ul>
      <p><a id="map-png" target="_blank">PNG</a> · <a id="map-svg" target="_blank">SVG</a> ·
        <a id="map-nc" target="_blank">NetCDF</a></p>
    </figure>
    <figure>
      <figcaption>Basin at the selected point <b id="map-point"></b> <span class="hint">click a cell for its trajectory</span></figcaption>
      <canvas id="map-basin" width="420" height="360"></canvas>
      <ul id="map-basin-legend" class="legend"></ul>
      <p id="map-basin-status" class="hint">no point selected</p>
    </figure>
    <figure id="map-traj-figure">
      <figcaption>Trajectory of the selected cell <span id="map-traj-what" class="hint"></span></figcaption>
      <img id="map-trajectory" hidden alt="trajectory of the selected cell">
      <p id="map-traj-status" class="hint">no cell selected</p>
      <p id="map-traj-evidence"></p>
    </figure>
  </div>
  <figure><figcaption>The map as the service draws it</figcaption><img id="map-image" alt="two-parameter map"></figure>
  <h3 id="map-slice-title">Along the first axis at the selected point's second value</h3>
  <div class="grid2">
    <figure><figcaption>Bifurcation diagram</figcaption><img id="map-slice-bifurcation" alt="bifurcation diagram of the slice"></figure>
    <figure><figcaption>Basin fractions</figcaption><img id="map-slice-fractions" alt="basin fractions of the slice"></figure>
    <figure><figcaption>Branches and bifurcations</figcaption><img id="map-slice-branches" alt="branches of the slice"></figure>
    <figure><figcaption>DSR / DIR / BDIR</figcaption><img id="map-slice-rates" alt="rates of the slice"></figure>
  </div>`;
  const anchor = document.querySelector("#study .actions");
  anchor.parentNode.insertBefore(sec, anchor.nextSibling);
  document.getElementById("map-kind").addEventListener("change", () => drawMap());
  document.getElementById("map-cell").addEventListener("change", () => drawMap());
  document.getElementById("map-canvas").addEventListener("click", onMapClick);
  document.getElementById("map-basin").addEventListener("click", onMapBasinClick);
  return sec;
}

function oneAxisPanels(show) {
  // the panels of a one-axis study (slider basin, figures along the flattened scan)
  for (const el of document.querySelectorAll("#study > .grid2")) el.hidden = !show;
}

async function mapRoute() {
  const m = location.hash.match(/^#\/studies\/([\w-]+)/);
  const sec = mapSection();
  if (!m) { sec.hidden = true; return; }
  const id = m[1];
  const r = await api("/studies/" + id);
  if (!r.ok || !r.body.scan2_name) { sec.hidden = true; oneAxisPanels(true); mapState.study = null; return; }
  oneAxisPanels(false);
  sec.hidden = false;
  if (mapState.study === id && mapState.map) return;
  mapState.study = id; mapState.status = r.body; mapState.map = null; mapState.basin = null; mapState.point = null;
  await drawMap();
}

async function drawMap() {
  const id = mapState.study;
  if (!id) return;
  const view = document.getElementById("map-kind").value;
  const canvas = document.getElementById("map-canvas");
  const ctx = canvas.getContext("2d");
  const q = `/studies/${id}/map?view=${view}`;
  if (!mapState.map) {
    const r = await api(`/studies/${id}/map`);
    if (!r.ok) {
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      ctx.fillStyle = "#777"; ctx.font = "14px sans-serif";
      ctx.fillText(r.status === 409 ? "not computed yet" : "HTTP " + r.status, 20, 30);
      setTimeout(() => { if (mapState.study === id) drawMap(); }, 2000);
      return;
    }
    mapState.map = r.body;
    const sel = document.getElementById("map-cell");
    sel.innerHTML = "";
    const b = r.body;
    b.x.forEach((xv, i) => b.y.forEach((yv, j) => {
      const o = document.createElement("option");
      o.value = `${i},${j}`; o.textContent = `${b.x_name} = ${xv}, ${b.y_name} = ${yv}`; sel.appendChild(o);
    }));
  }
  const b = mapState.map;
  const [ci, cj] = document.getElementById("map-cell").value.split(",").map(Number);
  document.getElementById("map-cell").disabled = view === "coexistence";
  const n1 = b.scan.length, n2 = b.scan2.length;
  const M = plotArea(canvas);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  const cw = M.w / n1, ch = M.h / n2;
  const dsr = b.dsr.flat(3).filter((v) => v !== null && isFinite(v));
  const lo = Math.min(...dsr, 0), hi = Math.max(...dsr, 1);
  const maxCount = Math.max(1, ...b.n_attractors.flat());
  const present = new Map();
  for (let i = 0; i < n1; i++) {
    for (let j = 0; j < n2; j++) {  // the JSON's dims: (scan2, scan, x, y)
      let color = "#dddddd";
      if (view === "response") {
        const code = b.response[j][i][ci][cj];
        color = b.colors[String(code)] || "#bbbbbb";
        present.set(String(code), color);
      } else if (view === "dsr") {
        const v = b.dsr[j][i][ci][cj];
        if (v !== null && isFinite(v)) { const t = (v - lo) / ((hi - lo) || 1); color = `rgb(${Math.round(255 * (1 - t))},${Math.round(120 + 80 * t)},${Math.round(255 * t)})`; }
      } else {
        const count = b.n_attractors[j][i] + (b.n_unbounded[j][i] > 0 ? 1 : 0);
        const t = count / maxCount;
        color = `rgb(${Math.round(255 - 200 * t)},${Math.round(255 - 150 * t)},255)`;
        present.set(`${count} response${count === 1 ? "" : "s"}`, color);
      }
      ctx.fillStyle = color;
      ctx.fillRect(M.left + i * cw, M.top + M.h - (j + 1) * ch, Math.ceil(cw), Math.ceil(ch));
    }
  }
  const d1 = n1 > 1 ? b.scan[1] - b.scan[0] : 1, d2 = n2 > 1 ? b.scan2[1] - b.scan2[0] : 1;
  const px = (v) => M.left + ((v - b.scan[0]) / d1 + 0.5) * cw, py = (v) => M.top + M.h - ((v - b.scan2[0]) / d2 + 0.5) * ch;
  mapAxes(ctx, M, b.scan, b.scan2, b.scan_name, b.scan2_name, px, py);
  if (mapState.point) {  // the selected point
    const [i, j] = mapState.point;
    ctx.lineWidth = 2.5; ctx.strokeStyle = "black"; ctx.strokeRect(M.left + i * cw + 1, M.top + M.h - (j + 1) * ch + 1, cw - 2, ch - 2);
  }
  const legend = document.getElementById("map-legend");
  legend.innerHTML = "";
  if (view === "dsr") present.set(`DSR ${lo.toFixed(2)}`, "rgb(255,120,0)").set(`DSR ${hi.toFixed(2)}`, "rgb(0,200,255)");
  for (const [code, color] of present) {
    const li = document.createElement("li");
    li.innerHTML = `<i style="background:${color}"></i>`;
    li.appendChild(document.createTextNode(b.response_codes[code] ? b.response_codes[code].replace(/_/g, " ") : code));
    legend.appendChild(li);
  }
  const cell = view === "coexistence" ? "" : `&x=${b.x[ci]}&y=${b.y[cj]}`;
  document.getElementById("map-png").href = `${q}${cell}&format=png`;
  document.getElementById("map-svg").href = `${q}${cell}&format=svg`;
  document.getElementById("map-nc").href = `/studies/${id}/map?format=netcdf`;
  loadImg(document.getElementById("map-image"), `${q}${cell}&format=png`);
}

function mapAxes(ctx, M, xs, ys, xName, yName, px, py) {
  // the two scan parameters' axes (app.js's drawAxes names grid coordinates in D0)
  ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.strokeRect(M.left, M.top, M.w, M.h);
  ctx.fillStyle = "#222"; ctx.font = "11px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "top";
  for (const v of niceTicks(xs[0], xs[xs.length - 1], 5)) {
    ctx.beginPath(); ctx.moveTo(px(v), M.top + M.h); ctx.lineTo(px(v), M.top + M.h + 4); ctx.stroke();
    ctx.fillText(String(v), px(v), M.top + M.h + 6);
  }
  ctx.fillText(xName, M.left + M.w / 2, M.top + M.h + 22);
  ctx.textAlign = "right"; ctx.textBaseline = "middle";
  for (const v of niceTicks(ys[0], ys[ys.length - 1], 5)) {
    ctx.beginPath(); ctx.moveTo(M.left - 4, py(v)); ctx.lineTo(M.left, py(v)); ctx.stroke();
    ctx.fillText(String(v), M.left - 6, py(v));
  }
  ctx.save(); ctx.translate(12, M.top + M.h / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = "center";
  ctx.fillText(yName, 0, 0); ctx.restore();
}

function cellAt(canvas, ev, n1, n2) {
  const rect = canvas.getBoundingClientRect();
  const M = plotArea(canvas), sx = canvas.width / rect.width, sy = canvas.height / rect.height;
  const cx = (ev.clientX - rect.left) * sx - M.left, cy = M.top + M.h - (ev.clientY - rect.top) * sy;
  if (cx < 0 || cy < 0 || cx > M.w || cy > M.h) return null;  // on the axes, not on a cell
  return [Math.min(n1 - 1, Math.floor(cx / M.w * n1)), Math.min(n2 - 1, Math.floor(cy / M.h * n2))];
}

async function onMapClick(ev) {
  const b = mapState.map;
  if (!b) return;
  const at = cellAt(ev.currentTarget, ev, b.scan.length, b.scan2.length);
  if (!at) return;
  mapState.point = at;
  await drawMap();
  await openMapPoint(b.scan[at[0]], b.scan2[at[1]]);
}

async function openMapPoint(value, value2) {
  const id = mapState.study, b = mapState.map;
  document.getElementById("map-point").textContent = `${b.scan_name} = ${value}, ${b.scan2_name} = ${value2}`;
  const r = await api(`/studies/${id}/basin?value=${value}&value2=${value2}`);
  const canvas = document.getElementById("map-basin"), ctx = canvas.getContext("2d");
  const status = document.getElementById("map-basin-status");
  if (!r.ok) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    status.textContent = r.status === 409 ? "not computed yet" : `HTTP ${r.status}: ${JSON.stringify(r.body && r.body.detail)}`;
    return;
  }
  const basin = r.body;
  mapState.basin = basin;
  status.textContent = `basin at ${basin.scan_name} = ${basin.scan}, ${basin.scan2_name} = ${basin.value2}`;
  const nx = basin.x.length, ny = basin.y.length, M = plotArea(canvas);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  const cw = M.w / nx, ch = M.h / ny;
  for (let i = 0; i < nx; i++) {
    for (let j = 0; j < ny; j++) {
      ctx.fillStyle = basin.colors[String(basin.labels[i][j])] || "#bbbbbb";
      ctx.fillRect(M.left + i * cw, M.top + M.h - (j + 1) * ch, Math.ceil(cw), Math.ceil(ch));
    }
  }
  const dx = nx > 1 ? basin.x[1] - basin.x[0] : 1, dy = ny > 1 ? basin.y[1] - basin.y[0] : 1;
  drawAxes(ctx, M, basin, (x) => M.left + ((x - basin.x[0]) / dx + 0.5) * cw,
           (y) => M.top + M.h - ((y - basin.y[0]) / dy + 0.5) * ch);
  const byLabel = Object.fromEntries(basin.catalogue.map((a) => [a.label, a]));
  const legend = document.getElementById("map-basin-legend");
  legend.innerHTML = "";
  for (const lab of [...new Set(basin.labels.flat())].sort((a, c) => a - c)) {
    const a = byLabel[lab], li = document.createElement("li");
    li.innerHTML = `<i style="background:${basin.colors[String(lab)] || "#bbb"}"></i>`;
    li.appendChild(document.createTextNode(lab < 0 ? basin.reserved[String(lab)]
      : a ? `branch ${a.branch}: ${a.name} (${share(a.fraction)})` : `label ${lab}`));
    legend.appendChild(li);
  }
  document.getElementById("map-slice-title").textContent = `Along ${b.scan_name} at ${b.scan2_name} = ${value2}`;
  const slice = { bifurcation: "bifurcation", fractions: "fractions", branches: "branches", rates: "dsr" };
  for (const [img, path] of Object.entries(slice)) {
    loadImg(document.getElementById("map-slice-" + img), `/studies/${id}/${path}?value2=${value2}&format=png`);
  }
}

async function onMapBasinClick(ev) {
  const basin = mapState.basin;
  if (!basin) return;
  const at = cellAt(ev.currentTarget, ev, basin.x.length, basin.y.length);
  if (!at) return;
  const x = basin.x[at[0]], y = basin.y[at[1]];
  document.getElementById("map-traj-what").textContent =
    `${basin.x_name} = ${x}, ${basin.y_name} = ${y} at ${basin.scan_name} = ${basin.scan}, ${basin.scan2_name} = ${basin.value2}`;
  const status = document.getElementById("map-traj-status");
  status.textContent = "drawing the stored attractor…";
  const query = `value=${basin.scan}&value2=${basin.value2}&x=${x}&y=${y}&periods=${TRAJECTORY_PERIODS}&transient=true`;
  const stored = await api(`/studies/${mapState.study}/trajectory?${query}`);
  document.getElementById("map-traj-evidence").textContent = stored.ok ? evidenceLine(stored.body) : "";
  const img = document.getElementById("map-trajectory");
  const ok = await loadImg(img, `/studies/${mapState.study}/trajectory?${query}&format=png`);
  status.textContent = ok ? `label ${basin.labels[at[0]][at[1]]} (as stored)` : img.alt;
}

window.addEventListener("hashchange", mapRoute);
mapRoute();
