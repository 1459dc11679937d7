#include "ui_page.hpp"

namespace flatmpc::server {
namespace {

// The ground-station page (issue 19, docs/http.md): plain HTML, CSS and
// JavaScript, no library and nothing fetched but this server's own
// endpoints. It polls /v1/vehicles 5 times a second, /metrics and the slice
// once a second, and draws on canvases.
constexpr const char* kPage = R"HTML(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>flatmpc ground station</title>
<style>
 body { font: 13px/1.35 system-ui, sans-serif; margin: 12px; color: #222; background: #fafafa; }
 h1 { font-size: 18px; margin: 0 0 6px 0; }
 .panel { background: #fff; border: 1px solid #ddd; border-radius: 4px; padding: 8px; margin: 6px 0; }
 .row { display: flex; gap: 10px; flex-wrap: wrap; align-items: flex-start; }
 table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
 td, th { padding: 2px 8px; border-bottom: 1px solid #eee; text-align: right; }
 th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
 tr.selected { background: #e8f0ff; } tr { cursor: pointer; }
 canvas { border: 1px solid #ccc; background: #fff; }
 #hover { min-height: 1.4em; font-variant-numeric: tabular-nums; }
 .muted { color: #777; }
 label { margin-right: 8px; }
</style>
</head>
<body>
<h1>flatmpc ground station</h1>
<div class="panel" id="store">Store: <span id="store-line" class="muted">loading...</span></div>
<div class="panel">
 <b>Vehicles</b> <span class="muted">(seen in the last 10 s; click one to follow it)</span>
 <table id="vehicles"><thead><tr><th>id</th><th>x</th><th>y</th><th>z</th><th>vx</th><th>vy</th><th>vz</th>
 <th>region</th><th>v (m/s&sup2;)</th><th>thrust</th><th>roll&deg;</th><th>pitch&deg;</th><th>queries/s</th><th>age s</th></tr></thead>
 <tbody><tr><td colspan="14" class="muted">no vehicle yet</td></tr></tbody></table>
</div>
<div class="row">
 <div class="panel"><b>Positions x-y</b><br><canvas id="xy" width="320" height="320"></canvas></div>
 <div class="panel"><b>Positions x-z</b><br><canvas id="xz" width="320" height="320"></canvas></div>
 <div class="panel"><b>Timings</b> <span class="muted">(server counters)</span><br>
  <canvas id="lookup" width="320" height="140"></canvas><br>
  <canvas id="request" width="320" height="140"></canvas></div>
</div>
<div class="panel">
 <b>Partition slice</b>
 <label>horizontal <select id="axis-i"></select></label>
 <label>vertical <select id="axis-j"></select></label>
 <label>resolution <select id="res"><option>60</option><option selected>100</option><option>200</option></select></label>
 <span class="muted" id="slice-at"></span><br>
 <canvas id="slice" width="400" height="400"></canvas>
 <div id="hover" class="muted">hover over the slice for the region, v and thrust there</div>
</div>
<script src="/ui.js"></script>
</body>
</html>
)HTML";

constexpr const char* kScript = R"JS("use strict";
const NAMES = ["x", "y", "z", "vx", "vy", "vz"];
const state = { store: null, lo: null, hi: null, vehicles: [], selected: null, trails: {}, slice: null };

function colour(region) {
  if (region < 0) return "#ffffff";
  const h = (region * 137.508) % 360;
  return "hsl(" + h.toFixed(0) + ",60%," + (45 + (region % 3) * 10) + "%)";
}
// An element with children: strings become text nodes (never markup).
function el(tag, ...children) {
  const e = document.createElement(tag);
  e.append(...children.map(c => (c instanceof Node ? c : String(c))));
  return e;
}
function fmt(v, d) { return (typeof v === "number" && isFinite(v)) ? v.toFixed(d) : "-"; }
async function getJson(url) { const r = await fetch(url, { cache: "no-store" }); return r.json(); }

async function loadStore() {
  const s = await getJson("/v1/store");
  const m = await (await fetch("/metrics", { cache: "no-store" })).text();
  const loc = (m.match(/flatmpc_store_info\{[^}]*locator="([^"]*)"/) || [])[1] || "?";
  state.store = s;
  // X as half-spaces H x <= h: its box, axis by axis.
  const X = s.problem.X;
  state.lo = Array(6).fill(-1); state.hi = Array(6).fill(1);
  X.H.forEach((row, k) => {
    const i = row.findIndex(a => a !== 0);
    if (i < 0 || row.some((a, j) => j !== i && a !== 0)) return;
    const b = X.h[k] / row[i];
    if (row[i] > 0) state.hi[i] = b; else state.lo[i] = b;
  });
  // Text nodes only: the store's name and every figure are the server's
  // data, never markup.
  const line = document.getElementById("store-line");
  const regions = el("b", s.regions);
  regions.id = "regions";
  line.replaceChildren("problem ", el("b", s.problem.name), ", ", regions,
    " regions, checksum " + s.checksum + ", " + s.store_bytes + " bytes, horizon Np = " + s.horizon +
    ", locator " + loc);
  for (const id of ["axis-i", "axis-j"]) {
    const sel = document.getElementById(id);
    NAMES.forEach((n, i) => { const o = document.createElement("option"); o.value = i; o.textContent = n; sel.appendChild(o); });
    sel.onchange = refreshSlice;
  }
  // x against vx by default: where position and speed meet the constraints.
  document.getElementById("axis-i").value = 0;
  document.getElementById("axis-j").value = 3;
  document.getElementById("res").onchange = refreshSlice;
}

function drawTrails(id, a, b) {
  const c = document.getElementById(id), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const lo = [state.lo[a], state.lo[b]], hi = [state.hi[a], state.hi[b]];
  let span = 0;
  for (const t of Object.values(state.trails))
    for (const p of t) span = Math.max(span, Math.abs(p.x[a]), Math.abs(p.x[b]));
  const half = Math.max(hi[0] - lo[0], hi[1] - lo[1], 2 * span * 1.1) / 2;
  const sx = v => (v / half + 1) * c.width / 2, sy = v => (1 - v / half) * c.height / 2;
  g.strokeStyle = "#eee"; g.beginPath(); g.moveTo(sx(0), 0); g.lineTo(sx(0), c.height);
  g.moveTo(0, sy(0)); g.lineTo(c.width, sy(0)); g.stroke();
  g.fillStyle = "#999"; g.fillText(NAMES[a] + " (m), +-" + half.toFixed(2), 4, c.height - 4);
  g.fillText(NAMES[b], sx(0) + 4, 10);
  for (const [vid, t] of Object.entries(state.trails)) {
    for (const p of t) { g.fillStyle = colour(p.region); g.fillRect(sx(p.x[a]) - 1.5, sy(p.x[b]) - 1.5, 3, 3); }
    const last = t[t.length - 1];
    if (last) {
      g.strokeStyle = vid === state.selected ? "#0040c0" : "#333"; g.lineWidth = 2;
      g.beginPath(); g.arc(sx(last.x[a]), sy(last.x[b]), 5, 0, 7); g.stroke(); g.lineWidth = 1;
    }
  }
}

function renderVehicles() {
  // Built from text nodes: a vehicle's name is whatever a client sent
  // (issue 29), so it is never parsed as markup.
  const body = document.querySelector("#vehicles tbody");
  if (!state.vehicles.length) {
    const td = el("td", "no vehicle yet"); td.colSpan = 14; td.className = "muted";
    body.replaceChildren(el("tr", td)); return;
  }
  const deg = 180 / Math.PI;
  body.replaceChildren(...state.vehicles.map(v => {
    const cells = [String(v.id), ...v.x.map(e => fmt(e, 3)), String(v.region),
      v.v.map(e => fmt(e, 2)).join(", "), fmt(v.u.thrust, 3), fmt(v.u.roll * deg, 2),
      fmt(v.u.pitch * deg, 2), fmt(v.rate_hz, 1), fmt(v.age_s, 1)];
    const tr = el("tr", ...cells.map(c => el("td", c)));
    tr.className = "vehicle" + (v.id === state.selected ? " selected" : "");
    tr.dataset.id = v.id;  // an attribute set through the DOM: never parsed
    tr.onclick = () => { state.selected = v.id; renderVehicles(); refreshSlice(); };
    return tr;
  }));
}

async function pollVehicles() {
  try {
    const j = await getJson("/v1/vehicles");
    state.vehicles = j.vehicles;
    if (!state.selected && j.vehicles.length) state.selected = j.vehicles[0].id;
    for (const v of j.vehicles) {
      const t = state.trails[v.id] || (state.trails[v.id] = []);
      const last = t[t.length - 1];
      if (!last || last.x.some((e, i) => e !== v.x[i])) t.push({ x: v.x, region: v.region });
      if (t.length > 400) t.shift();
    }
    renderVehicles();
    drawTrails("xy", 0, 1);
    drawTrails("xz", 0, 2);
  } catch (e) { /* the server may be restarting: try again */ }
}

function histogram(text, name, filter) {
  // Cumulative buckets (summed over the label sets that pass filter) to
  // counts per bucket.
  const rows = [];
  const re = new RegExp("^" + name + "_bucket\\{([^}]*)le=\"([^\"]+)\"\\} (\\d+)", "mg");
  let m, by = {};
  while ((m = re.exec(text))) { if (filter && !m[1].includes(filter)) continue; by[m[2]] = (by[m[2]] || 0) + Number(m[3]); }
  const keys = Object.keys(by).filter(k => k !== "+Inf").sort((a, b) => Number(a) - Number(b));
  let prev = 0;
  for (const k of keys) { rows.push({ le: Number(k), n: by[k] - prev }); prev = by[k]; }
  return rows;
}
function drawHistogram(id, title, rows) {
  const c = document.getElementById(id), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = "#333"; g.fillText(title, 4, 12);
  if (!rows.length) return;
  const max = Math.max(1, ...rows.map(r => r.n)), w = (c.width - 8) / rows.length;
  rows.forEach((r, i) => {
    const h = (c.height - 40) * r.n / max;
    g.fillStyle = "#4a7fd0"; g.fillRect(4 + i * w, c.height - 22 - h, Math.max(1, w - 2), h);
    if (i % Math.ceil(rows.length / 6) === 0) {
      g.fillStyle = "#777";
      const us = r.le * 1e6;
      g.fillText(us < 1000 ? us.toPrecision(2) + "us" : (us / 1000).toPrecision(2) + "ms", 4 + i * w, c.height - 8);
    }
  });
}
async function pollMetrics() {
  try {
    const m = await (await fetch("/metrics", { cache: "no-store" })).text();
    drawHistogram("lookup", "lookup time (region + control), count per bucket", histogram(m, "flatmpc_lookup_duration_seconds"));
    drawHistogram("request", "HTTP POST /v1/control time", histogram(m, "flatmpc_http_request_duration_seconds", "/v1/control\""));
  } catch (e) { }
}

function sliceAt() {
  const v = state.vehicles.find(v => v.id === state.selected);
  return v ? v.x : [0, 0, 0, 0, 0, 0];
}
async function refreshSlice() {
  if (!state.store) return;
  const i = Number(document.getElementById("axis-i").value), j = Number(document.getElementById("axis-j").value);
  if (i === j) { document.getElementById("hover").textContent = "choose two different axes"; return; }
  const res = Number(document.getElementById("res").value), at = sliceAt();
  const lo = [state.lo[i], state.lo[j]], hi = [state.hi[i], state.hi[j]];
  const url = "/v1/slice?axes=" + i + "," + j + "&at=" + at.join(",") + "&lo=" + lo.join(",") + "&hi=" + hi.join(",") + "&res=" + res;
  try {
    const s = await getJson(url);
    state.slice = { i, j, res, at, lo, hi, regions: s.regions };
    const c = document.getElementById("slice"), g = c.getContext("2d"), px = c.width / res;
    for (let r = 0; r < res; ++r)
      for (let col = 0; col < res; ++col) {
        const id = s.regions[r * res + col];
        g.fillStyle = colour(id);
        // row 0 is the bottom of the range: drawn at the bottom.
        g.fillRect(col * px, c.height - (r + 1) * px, Math.ceil(px), Math.ceil(px));
      }
    // The feasible set's edge: pixels inside next to pixels outside.
    g.fillStyle = "#000";
    for (let r = 0; r < res; ++r)
      for (let col = 0; col < res; ++col) {
        const inside = s.regions[r * res + col] >= 0;
        const n = [[r + 1, col], [r - 1, col], [r, col + 1], [r, col - 1]];
        if (inside && n.some(([a, b]) => a >= 0 && b >= 0 && a < res && b < res && s.regions[a * res + b] < 0))
          g.fillRect(col * px, c.height - (r + 1) * px, Math.ceil(px), Math.ceil(px));
      }
    document.getElementById("slice-at").textContent = NAMES[i] + " across, " + NAMES[j] + " up; the others at " +
      (state.selected ? state.selected + "'s state" : "0") + ": (" + at.map(e => e.toFixed(2)).join(", ") + ")";
  } catch (e) { }
}
document.getElementById("slice").onmousemove = async ev => {
  const s = state.slice; if (!s) return;
  const c = ev.target, rect = c.getBoundingClientRect();
  const col = Math.floor((ev.clientX - rect.left) / rect.width * s.res);
  const r = s.res - 1 - Math.floor((ev.clientY - rect.top) / rect.height * s.res);
  if (col < 0 || r < 0 || col >= s.res || r >= s.res) return;
  const x = s.at.slice();
  x[s.i] = s.lo[0] + (col + 0.5) * (s.hi[0] - s.lo[0]) / s.res;
  x[s.j] = s.lo[1] + (r + 0.5) * (s.hi[1] - s.lo[1]) / s.res;
  const id = s.regions[r * s.res + col], h = document.getElementById("hover");
  if (id < 0) { h.textContent = "x = (" + x.map(e => e.toFixed(3)).join(", ") + "): outside the feasible set"; return; }
  const a = await (await fetch("/v1/control", { method: "POST", body: JSON.stringify({ x, psi: 0 }) })).json();
  h.textContent = "x = (" + x.map(e => e.toFixed(3)).join(", ") + "): region " + id + ", v = (" +
    a.v.map(e => e.toFixed(3)).join(", ") + ") m/s^2, thrust " + a.u.thrust.toFixed(3) + " m/s^2";
};

loadStore().then(() => { pollVehicles(); pollMetrics(); refreshSlice(); });
setInterval(pollVehicles, 200);
setInterval(pollMetrics, 1000);
setInterval(refreshSlice, 1000);
)JS";

}  // namespace

const std::string& ground_station_page() {
  static const std::string page = kPage;
  return page;
}

const std::string& ground_station_script() {
  static const std::string script = kScript;
  return script;
}

const char* ground_station_policy() {
  // No inline script, no script but this server's /ui.js, no frames, no
  // forms, fetches to this server only; the page's own <style> is allowed.
  return "default-src 'none'; script-src 'self'; connect-src 'self'; style-src 'unsafe-inline'; "
         "img-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";
}

}  // namespace flatmpc::server
