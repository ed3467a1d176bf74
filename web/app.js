// Minimal live status page: /ws/hand for the pose, /api/health polled for node figures.
// Both reconnect by themselves when the server restarts.
"use strict";

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 3) => (v === null || v === undefined ? "–" : Number(v).toFixed(d));
let stamps = [];

function setBadge(state, reason) {
  const b = $("badge");
  b.textContent = state;
  b.className = "badge " + state;
  b.dataset.state = state;
  $("reason").textContent = reason || "";
}

function onPose(m) {
  const p = m.position;
  $("px").textContent = p ? fmt(p.x) : "–";
  $("py").textContent = p ? fmt(p.y) : "–";
  $("pz").textContent = p ? fmt(p.z) : "–";
  $("psrc").textContent = m.source || "–";
  $("pseq").textContent = m.seq;
  const now = performance.now();
  stamps.push(now);
  stamps = stamps.filter((t) => now - t < 2000);
  $("prate").textContent = stamps.length > 1 ? ((stamps.length - 1) / ((now - stamps[0]) / 1000)).toFixed(1) + " Hz" : "–";
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/ws/hand`);
  ws.onopen = () => { $("conn").textContent = "live"; };
  ws.onmessage = (ev) => onPose(JSON.parse(ev.data));
  ws.onclose = () => { $("conn").textContent = "reconnecting…"; setTimeout(connect, 1000); };
  ws.onerror = () => ws.close();
}

async function pollHealth() {
  try {
    const r = await fetch("/api/health", { cache: "no-store" });
    const h = await r.json();
    setBadge(h.state, h.reason);
    $("nskin").textContent = h.selected.skin;
    $("nskel").textContent = h.selected.skeleton;
    $("nclients").textContent = h.clients.clients;
    $("ndrop").textContent = h.clients.dropped;
    const body = $("nodes").querySelector("tbody");
    body.replaceChildren(...Object.entries(h.nodes).map(([name, n]) => {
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
  } catch (e) {
    setBadge("error", "server unreachable");
  }
}

connect();
pollHealth();
setInterval(pollHealth, 500);
