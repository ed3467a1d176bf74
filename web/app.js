// handtrack status page: live view with overlays, health, 30 s plots, configuration form.
// Plain JS, no CDN. Every connection reconnects by itself when the server restarts.
"use strict";

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 3) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d));
const css = getComputedStyle(document.documentElement);
const COLOR = Object.fromEntries(["skin", "skelhand", "selected", "clusters", "rejected", "roi", "face", "skeleton",
  "mask"]
  .map((k) => [k, css.getPropertyValue("--" + k).trim()]));
const WINDOW_S = 30;
const wsBase = `${location.protocol === "https:" ? "wss:" : "ws:"}//${location.host}`;

// ---------------------------------------------------------------- reconnecting sockets
function socket(path, onMessage, onState) {
  let delay = 500;
  function open() {
    const ws = new WebSocket(wsBase + path);
    ws.onopen = () => { delay = 500; onState && onState(true); };
    ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
    ws.onclose = () => { onState && onState(false); setTimeout(open, delay); delay = Math.min(delay * 2, 4000); };
    ws.onerror = () => ws.close();
  }
  open();
}

// ---------------------------------------------------------------- badge and pose
function setBadge(state, reason) {
  const b = $("badge");
  b.textContent = state;
  b.className = "badge " + state;
  b.dataset.state = state;
  $("reason").textContent = reason || "";
}

let stamps = [];
let skelSeen = [];  // [time, had a body-tracker hand] for the positions of the last SKEL_WINDOW_S
const SKEL_WINDOW_S = 2;
const series = { skin: [], skelhand: [], selected: [], latency: [] };
const rates = {};

function push(list, t, v) {
  list.push([t, v]);
  while (list.length && list[0][0] < t - WINDOW_S) list.shift();
}

function onTopic(m) {
  const now = Date.now() / 1000;
  const p = m.position ? [m.position.x, m.position.y, m.position.z] : null;
  if (m.topic === "/hand_followed") {
    $("px").textContent = p ? fmt(p[0]) : "–";
    $("py").textContent = p ? fmt(p[1]) : "–";
    $("pz").textContent = p ? fmt(p[2]) : "–";
    $("psrc").textContent = m.source || "–";
    // Held over a window, not per frame: a skin-only frame now and then should read as a share, not flicker.
    if (p) skelSeen.push([now, m.skeleton !== false]);
    skelSeen = skelSeen.filter((s) => s[0] > now - SKEL_WINDOW_S);
    const alone = skelSeen.filter((s) => !s[1]).length;
    $("pskel").textContent = !skelSeen.length ? "–" : alone
      ? `skin only in ${Math.round((100 * alone) / skelSeen.length)} % (last ${SKEL_WINDOW_S} s)` : "body tracker present";
    $("pskel").classList.toggle("warn", alone > 0);
    $("pseq").textContent = m.seq;
    const t = performance.now();
    stamps.push(t);
    stamps = stamps.filter((s) => t - s < 2000);
    $("prate").textContent = stamps.length > 1 ? ((stamps.length - 1) / ((t - stamps[0]) / 1000)).toFixed(1) + " Hz" : "–";
    push(series.selected, now, p);
    if (p) push(series.latency, now, [(now - m.stamp) * 1000]);
  } else if (m.topic === "/object") {
    push(series.skin, now, p);
  } else if (m.topic === "/skeleton_hand") {
    push(series.skelhand, now, p);
  }
}

// ---------------------------------------------------------------- live view
const overlays = {};
document.querySelectorAll("#toggles input").forEach((el) => {
  overlays[el.dataset.ov] = el.checked;
  el.addEventListener("change", () => { overlays[el.dataset.ov] = el.checked; if (lastView) drawView(lastView); });
});
let lastView = null;
const frameImg = new Image();
const maskImg = new Image();
const maskCanvas = document.createElement("canvas");

function loadImage(img, src) {
  return new Promise((resolve) => { img.onload = resolve; img.onerror = resolve; img.src = src; });
}

async function onView(v) {
  await Promise.all([loadImage(frameImg, "data:image/jpeg;base64," + v.jpeg),
    loadImage(maskImg, "data:image/png;base64," + v.mask)]);
  // The mask arrives as a grey PNG: turn it into a translucent colour layer.
  maskCanvas.width = v.width; maskCanvas.height = v.height;
  const mctx = maskCanvas.getContext("2d", { willReadFrequently: true });
  mctx.drawImage(maskImg, 0, 0);
  const data = mctx.getImageData(0, 0, v.width, v.height);
  const [r, g, b] = [255, 0, 200];
  for (let i = 0; i < data.data.length; i += 4) {
    const a = data.data[i];
    data.data[i] = r; data.data[i + 1] = g; data.data[i + 2] = b; data.data[i + 3] = a ? 120 : 0;
  }
  mctx.putImageData(data, 0, 0);
  lastView = v;
  drawView(v);
  const wrap = $("view-wrap");
  wrap.dataset.seq = v.seq;
  const cands = v.overlays.candidates;
  wrap.dataset.clusters = cands.length;
  wrap.dataset.joints = Object.keys(v.overlays.joints).length;
  const rejected = cands.filter((c) => c.status === "rejected").length;
  $("view-info").textContent = `frame ${v.seq} · ${cands.length} hand candidates, ${rejected} rejected` +
    (v.overlays.cast_off ? " · light's colour cast taken off (nothing passed the colour test without)" : "") +
    (v.overlays.depth_noise !== undefined ? ` · depth noise ${v.overlays.depth_noise.toFixed(2)} x the Kinect model` : "");
  candidateTable(cands);
}

// One row per hand candidate: what it is, how hand-like, and for a rejected one, why.
function candidateTable(cands) {
  const body = $("candidates").querySelector("tbody");
  const rows = cands.slice().sort((a, b) => b.score - a.score).map((c) => {
    const tr = document.createElement("tr");
    tr.className = "cand " + c.status;
    const why = c.reason ? c.reason + (c.detail ? ` (${c.detail})` : "") : "";
    const cells = [c.status, why || (c.status === "followed" ? "published as /object" : "confirmed hand"),
      fmt(c.score, 2), `${fmt(c.size_cm[0], 0)}×${fmt(c.size_cm[1], 0)}`, fmt(c.robot_cm, 0),
      c.arm_cm === null ? "–" : fmt(c.arm_cm, 0), c.track === null ? "–" : c.track, c.extremity ? "tip" : "whole"];
    for (const v of cells) { const td = document.createElement("td"); td.textContent = v; tr.appendChild(td); }
    return tr;
  });
  body.replaceChildren(...rows);
}

function ring(ctx, p, r, color, width) {
  if (!p) return;
  ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
  ctx.lineWidth = width; ctx.strokeStyle = "#000"; ctx.stroke();
  ctx.lineWidth = width - 1.5; ctx.strokeStyle = color; ctx.stroke();
}

function drawView(v) {
  const c = $("view");
  if (c.width !== v.width || c.height !== v.height) { c.width = v.width; c.height = v.height; }
  const ctx = c.getContext("2d");
  const ov = v.overlays;
  ctx.drawImage(frameImg, 0, 0, v.width, v.height);
  if (overlays.mask) ctx.drawImage(maskCanvas, 0, 0);
  ctx.font = "11px system-ui, sans-serif";
  if (overlays.roi && ov.roi) {
    ctx.setLineDash([5, 4]); ctx.lineWidth = 1.5; ctx.strokeStyle = COLOR.roi;
    ctx.strokeRect(ov.roi[0], ov.roi[1], ov.roi[2] - ov.roi[0], ov.roi[3] - ov.roi[1]);
    ctx.setLineDash([]);
  }
  if (overlays.face) {
    ctx.lineWidth = 2; ctx.strokeStyle = COLOR.face;
    if (ov.face_region) {
      ctx.beginPath(); ctx.arc(ov.face_region.centre[0], ov.face_region.centre[1], ov.face_region.radius, 0, 2 * Math.PI);
      ctx.stroke();
    }
    for (const h of ov.heads) {
      ctx.beginPath(); ctx.arc(h.centre[0], h.centre[1], h.radius, 0, 2 * Math.PI); ctx.stroke();
    }
    for (const b of ov.face_boxes) { ctx.strokeRect(b[0], b[1], b[2] - b[0], b[3] - b[1]); }
  }
  if (overlays.clusters) {
    for (const cl of ov.candidates) {
      const [u0, v0, u1, v1] = cl.bbox;
      const rejected = cl.status === "rejected";
      const color = rejected ? COLOR.rejected : cl.status === "followed" ? COLOR.selected : COLOR.clusters;
      ctx.setLineDash(rejected ? [4, 3] : []);
      ctx.lineWidth = cl.status === "followed" ? 2.5 : 1.5; ctx.strokeStyle = color;
      ctx.strokeRect(u0 - 2, v0 - 2, u1 - u0 + 4, v1 - v0 + 4);
      ctx.setLineDash([]);
      const label = rejected ? cl.reason : fmt(cl.score, 2);
      const w = ctx.measureText(label).width + 6;
      ctx.fillStyle = "#000a"; ctx.fillRect(u0 - 2, v0 - 15, w, 12);
      ctx.fillStyle = color; ctx.fillText(label, u0, v0 - 5);
    }
  }
  if (overlays.skeleton) {
    ctx.lineWidth = 2; ctx.strokeStyle = COLOR.skeleton;
    for (const [a, b] of ov.bones) {
      const p = ov.joints[a], q = ov.joints[b];
      ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
    }
    ctx.fillStyle = COLOR.skeleton;
    for (const p of Object.values(ov.joints)) { ctx.beginPath(); ctx.arc(p[0], p[1], 2.5, 0, 2 * Math.PI); ctx.fill(); }
  }
  if (overlays.skelhand) ring(ctx, ov.skeleton, 6, COLOR.skelhand, 3.5);
  if (overlays.skin) ring(ctx, ov.skin, 9, COLOR.skin, 3.5);
  if (overlays.selected) ring(ctx, ov.selected, 13, COLOR.selected, 4);
  if (boxMode && boxStart && boxNow) {
    ctx.setLineDash([4, 3]); ctx.lineWidth = 2; ctx.strokeStyle = COLOR.selected;
    ctx.strokeRect(boxStart[0], boxStart[1], boxNow[0] - boxStart[0], boxNow[1] - boxStart[1]);
    ctx.setLineDash([]);
  }
}

// ---------------------------------------------------------------- plots
function plot(canvas, lines, fixed) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, pad = 34;
  ctx.clearRect(0, 0, w, h);
  const now = Date.now() / 1000;
  let lo = Infinity, hi = -Infinity;
  for (const l of lines) for (const [, v] of l.points) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (fixed) { lo = Math.min(lo, fixed[0]); hi = Math.max(hi, fixed[1]); }
  if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
  if (hi - lo < 1e-6) { hi += 0.05; lo -= 0.05; }
  const X = (t) => pad + (w - pad - 4) * (1 - (now - t) / WINDOW_S);
  const Y = (v) => h - 12 - (h - 20) * (v - lo) / (hi - lo);
  ctx.strokeStyle = "#dde"; ctx.fillStyle = "#333"; ctx.font = "10px system-ui, sans-serif"; ctx.lineWidth = 1;
  for (const v of [lo, (lo + hi) / 2, hi]) {
    ctx.beginPath(); ctx.moveTo(pad, Y(v)); ctx.lineTo(w, Y(v)); ctx.stroke();
    ctx.fillText(v.toFixed(Math.abs(hi - lo) < 2 ? 2 : 0), 2, Y(v) + 3);
  }
  ctx.fillText(lines.label || "", pad + 4, 10);
  for (const l of lines) {
    ctx.strokeStyle = l.color; ctx.lineWidth = l.width || 1.6; ctx.beginPath();
    let pen = false;
    for (const [t, v] of l.points) {
      if (v === null) { pen = false; continue; }
      if (pen) ctx.lineTo(X(t), Y(v)); else { ctx.moveTo(X(t), Y(v)); pen = true; }
    }
    ctx.stroke();
  }
}

const axisOf = (list, k) => list.map(([t, p]) => [t, p ? p[k] : null]);
const PALETTE = ["#1565c0", "#ef6c00", "#2e7d32", "#6a1b9a", "#c62828", "#00838f", "#5d4037", "#ad1457", "#455a64", "#9e9d24"];

function drawPlots() {
  ["x", "y", "z"].forEach((name, k) => {
    const lines = [
      { points: axisOf(series.skin, k), color: COLOR.skin },
      { points: axisOf(series.skelhand, k), color: COLOR.skelhand },
      { points: axisOf(series.selected, k), color: COLOR.selected, width: 2.4 },
    ];
    lines.label = name + " (m)";
    plot($("plot-" + name), lines);
  });
  const names = Object.keys(rates);
  const rl = names.map((n, i) => ({ points: rates[n], color: PALETTE[i % PALETTE.length] }));
  plot($("plot-rate"), rl, [0, 35]);
  $("rate-legend").innerHTML = names.map((n, i) => `<span><span class="sw" style="background:${PALETTE[i % PALETTE.length]}"></span>${n}</span>`).join("");
  const lat = [{ points: series.latency.map(([t, v]) => [t, v[0]]), color: "#6a1b9a" }];
  plot($("plot-latency"), lat, [0, 10]);
}

// ---------------------------------------------------------------- health
async function pollHealth() {
  try {
    const r = await fetch("/api/health", { cache: "no-store" });
    const h = await r.json();
    setBadge(h.state, h.reason);
    $("nskin").textContent = h.selected.skin;
    $("nskel").textContent = h.selected.skeleton;
    $("nfused").textContent = h.selected.fused || 0;
    $("nclients").textContent = h.clients.clients;
    $("ndrop").textContent = h.clients.dropped;
    const mode = running && running.skin ? running.skin.calibration.mode : "?";
    const learnt = h.skin_calibration;
    $("calib-state").textContent = `mode ${mode}` + (learnt ? ` · learnt from the ${learnt.source}` : "");
    const now = Date.now() / 1000;
    const body = $("nodes").querySelector("tbody");
    body.replaceChildren(...Object.entries(h.nodes).map(([name, n]) => {
      if (name !== "health") { rates[name] = rates[name] || []; push(rates[name], now, n.hz); }
      const tr = document.createElement("tr");
      const cells = [name, n.state, fmt(n.hz, 1), fmt(n.p50_ms, 2), fmt(n.p99_ms, 2), fmt(n.last_output_age_s, 2), n.restarts];
      cells.forEach((c, i) => {
        const td = document.createElement("td");
        td.textContent = c;
        if (i === 1) { td.className = n.state; if (n.reason) td.title = n.reason; }
        tr.appendChild(td);
      });
      return tr;
    }));
    if (!formReady) buildForm();
  } catch (e) {
    setBadge("error", "server unreachable: reconnecting");
    formReady = false;
  }
}

// ---------------------------------------------------------------- configuration form
let schema = null, running = null, formReady = false;

function resolve(s) {
  while (s && s.$ref) s = schema.$defs[s.$ref.split("/").pop()];
  if (s && s.allOf && s.allOf.length === 1) return resolve(s.allOf[0]);
  return s;
}

function getPath(obj, path) { return path.split(".").reduce((o, k) => (o ? o[k] : undefined), obj); }

function nested(path, value) {
  const out = {};
  const keys = path.split(".");
  let o = out;
  keys.slice(0, -1).forEach((k) => { o = o[k] = {}; });
  o[keys[keys.length - 1]] = value;
  return out;
}

function leafKind(s) {
  if (s.enum) return "enum";
  if (s.anyOf) return "nullable";
  if (s.type === "array" && s.prefixItems) return "range";
  if (s.type === "array") return "list";
  return s.type;
}

function makeField(path, s, value) {
  const row = document.createElement("div");
  row.className = "field";
  row.dataset.path = path;
  const label = document.createElement("label");
  label.textContent = path.split(".").pop();
  label.title = (s.description || "") + "  (" + path + ")";
  const inputs = document.createElement("div");
  inputs.className = "inputs";
  const kind = leafKind(s);
  const mk = (type, v, i) => {
    const el = document.createElement(type === "select" ? "select" : "input");
    if (type !== "select") el.type = type;
    el.name = path + (i === undefined ? "" : "." + i);
    el.id = "cfg-" + el.name;
    if (type === "number") { el.step = "any"; el.value = v; }
    else if (type === "checkbox") el.checked = !!v;
    else if (type === "text") el.value = v === null ? "" : v;
    el.addEventListener("change", () => submit(path, s, row));
    inputs.appendChild(el);
    return el;
  };
  if (kind === "enum") {
    const el = mk("select");
    s.enum.forEach((o) => { const opt = document.createElement("option"); opt.value = o; opt.textContent = o; el.appendChild(opt); });
    el.value = value;
  } else if (kind === "boolean") mk("checkbox", value);
  else if (kind === "range") s.prefixItems.forEach((_, i) => mk("number", value[i], i));
  else if (kind === "list") mk("text", value.join(","));
  else if (kind === "number" || kind === "integer") mk("number", value);
  else mk("text", value);
  label.htmlFor = inputs.firstChild.id;
  const err = document.createElement("div");
  err.className = "err";
  err.dataset.errFor = path;
  row.append(label, inputs, err);
  return row;
}

function readField(path, s, row) {
  const els = row.querySelectorAll("input, select");
  const kind = leafKind(s);
  const num = (el) => (el.value.trim() === "" ? el.value : Number(el.value));
  if (kind === "boolean") return els[0].checked;
  if (kind === "range") return Array.from(els, num);
  if (kind === "list") return els[0].value.split(",").map((x) => x.trim()).filter(Boolean);
  if (kind === "number" || kind === "integer") return num(els[0]);
  if (kind === "nullable") return els[0].value === "" ? null : els[0].value;
  return els[0].value;
}

function setField(row, s, value) {
  const els = row.querySelectorAll("input, select");
  const kind = leafKind(s);
  if (kind === "boolean") els[0].checked = !!value;
  else if (kind === "range") els.forEach((el, i) => { el.value = value[i]; });
  else if (kind === "list") els[0].value = value.join(",");
  else els[0].value = value === null ? "" : value;
}

function renderSection(parent, path, s, value) {
  s = resolve(s);
  if (s.type === "object" && s.properties) {
    const fs = document.createElement("fieldset");
    const lg = document.createElement("legend");
    lg.textContent = path.split(".").pop();
    fs.appendChild(lg);
    for (const [k, sub] of Object.entries(s.properties)) renderSection(fs, path ? path + "." + k : k, sub, value[k]);
    parent.appendChild(fs);
  } else {
    parent.appendChild(makeField(path, s, value));
  }
}

const leafSchemas = {};
function collectLeaves(path, s) {
  s = resolve(s);
  if (s.type === "object" && s.properties) {
    for (const [k, sub] of Object.entries(s.properties)) collectLeaves(path ? path + "." + k : k, sub);
  } else leafSchemas[path] = s;
}

async function buildForm() {
  try {
    [schema, running] = await Promise.all([
      fetch("/api/config/schema").then((r) => r.json()), fetch("/api/config").then((r) => r.json())]);
  } catch (e) { return; }
  const form = $("config");
  form.replaceChildren();
  for (const [k, sub] of Object.entries(schema.properties)) { renderSection(form, k, sub, running[k]); collectLeaves(k, sub); }
  formReady = true;
  $("config-status").textContent = "";
}

function refreshForm() {
  document.querySelectorAll("#config .field").forEach((row) => {
    const path = row.dataset.path;
    setField(row, leafSchemas[path], getPath(running, path));
  });
}

async function submit(path, s, row) {
  const value = readField(path, s, row);
  document.querySelectorAll("#config .err").forEach((e) => { e.textContent = ""; });
  document.querySelectorAll("#config .field").forEach((f) => f.classList.remove("invalid", "saved"));
  let r;
  try {
    r = await fetch("/api/config", { method: "PATCH", headers: { "content-type": "application/json" },
      body: JSON.stringify(nested(path, value)) });
  } catch (e) {
    row.querySelector(".err").textContent = "server unreachable";
    return;
  }
  const body = await r.json().catch(() => ({}));
  if (r.ok) {
    running = body;
    refreshForm();
    row.classList.add("saved");
    $("config-status").textContent = `saved ${path}`;
    setTimeout(() => row.classList.remove("saved"), 1500);
    return;
  }
  // Rejected: show each reason next to the field it names (or the field changed, for a
  // cross-field rule such as near < far), and put the running values back.
  const details = Array.isArray(body.detail) ? body.detail : [{ loc: path, msg: String(body.detail || r.status) }];
  for (const d of details) {
    const loc = String(d.loc);
    let target = document.querySelector(`#config .field[data-path="${CSS.escape(loc)}"]`);
    if (!target || !loc.startsWith(path.split(".")[0])) target = row;
    target.classList.add("invalid");
    target.querySelector(".err").textContent = `${loc}: ${d.msg}`;
  }
  $("config-status").textContent = `rejected (${r.status}); running configuration unchanged`;
  running = await fetch("/api/config").then((x) => x.json());
  refreshForm();
}

// ---------------------------------------------------------------- skin calibration
let calibPatch = null;
let boxMode = false, boxStart = null, boxNow = null;

async function calibrate(body) {
  $("calib-info").textContent = "learning…";
  $("calib-apply").disabled = true;
  calibPatch = null;
  let r;
  try {
    r = await fetch("/api/calibration/preview", { method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ ...body, width: 320 }) });
  } catch (e) { $("calib-info").textContent = "server unreachable"; return; }
  const out = await r.json().catch(() => ({}));
  if (!r.ok) {
    $("calib-info").textContent = "no model: " + ((out.detail && out.detail[0] && out.detail[0].msg) || r.status);
    return;
  }
  const c = $("calib-preview");
  c.width = out.width; c.height = out.height;
  const ctx = c.getContext("2d");
  ctx.drawImage(frameImg, 0, 0, out.width, out.height);
  const m = new Image();
  await loadImage(m, "data:image/png;base64," + out.mask);
  const tmp = document.createElement("canvas");
  tmp.width = out.width; tmp.height = out.height;
  const t = tmp.getContext("2d", { willReadFrequently: true });
  t.drawImage(m, 0, 0);
  const d = t.getImageData(0, 0, out.width, out.height);
  for (let i = 0; i < d.data.length; i += 4) {
    const on = d.data[i] > 127;
    d.data[i] = 0; d.data[i + 1] = 255; d.data[i + 2] = 120; d.data[i + 3] = on ? 150 : 0;
  }
  t.putImageData(d, 0, 0);
  ctx.drawImage(tmp, 0, 0);
  c.dataset.skinPct = out.skin_pct;
  $("calib-info").textContent = `from the ${out.from}: ${out.samples} pixels, chroma Cr/Cb ` +
    `${fmt(out.crcb_mean[0], 1)}/${fmt(out.crcb_mean[1], 1)}; ${fmt(out.skin_pct, 1)} % of the image would be skin`;
  calibPatch = out.patch;
  $("calib-apply").disabled = false;
}

async function applyCalibration(patch) {
  const persist = $("calib-persist").checked ? "?persist=true" : "";
  const r = await fetch("/api/config" + persist, { method: "PATCH", headers: { "content-type": "application/json" },
    body: JSON.stringify(patch) });
  const out = await r.json().catch(() => ({}));
  if (r.ok) {
    running = out;
    refreshForm();
    $("calib-info").textContent = `applied (calibration.mode ${out.skin.calibration.mode})` +
      (persist ? ", kept in the config file" : "");
  } else {
    $("calib-info").textContent = "refused: " + ((out.detail && out.detail[0] && out.detail[0].msg) || r.status);
  }
}

$("calib-face").addEventListener("click", () => calibrate({ from: "face" }));
$("calib-hand").addEventListener("click", () => calibrate({ from: "hand" }));
$("calib-box").addEventListener("click", () => {
  boxMode = !boxMode;
  $("calib-box").setAttribute("aria-pressed", String(boxMode));
  $("calib-info").textContent = boxMode ? "drag a box over some skin on the live image" : "";
});
$("calib-apply").addEventListener("click", () => { if (calibPatch) applyCalibration(calibPatch); });
$("calib-off").addEventListener("click", () => applyCalibration({ skin: { calibration: { mode: "off" } } }));

function viewPoint(ev) {
  const c = $("view"), r = c.getBoundingClientRect();
  return [(ev.clientX - r.left) * c.width / r.width, (ev.clientY - r.top) * c.height / r.height];
}
$("view").addEventListener("pointerdown", (ev) => { if (boxMode) { boxStart = viewPoint(ev); boxNow = boxStart; } });
$("view").addEventListener("pointermove", (ev) => {
  if (boxMode && boxStart) { boxNow = viewPoint(ev); if (lastView) drawView(lastView); }
});
$("view").addEventListener("pointerup", (ev) => {
  if (!boxMode || !boxStart || !lastView) return;
  const end = viewPoint(ev), s = lastView.frame_width / lastView.width;
  const box = [boxStart[0], boxStart[1], end[0], end[1]].map((x) => Math.round(x * s));
  boxStart = null; boxMode = false;
  $("calib-box").setAttribute("aria-pressed", "false");
  calibrate({ from: "box", box: [Math.min(box[0], box[2]), Math.min(box[1], box[3]), Math.max(box[0], box[2]),
    Math.max(box[1], box[3])] });
});

// ---------------------------------------------------------------- start
socket("/ws/stream?topics=/hand_followed,/object,/skeleton_hand", onTopic,
  (up) => { $("conn").textContent = up ? "live" : "reconnecting…"; });
socket("/ws/view?fps=5&width=320", onView);
pollHealth();
setInterval(pollHealth, 500);
setInterval(drawPlots, 500);
