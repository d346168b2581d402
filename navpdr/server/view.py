"""The /view page: the graph around the walker, the route, the raw and matched tracks, live over the WebSocket.

One self-contained HTML page (no external scripts): it reads ``view-data`` (JSON) with the token of its
own URL, draws an SVG, and redraws whenever the session's WebSocket pushes a new state.
"""

VIEW_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>navpdr session</title>
<style>
 body { margin: 0; font: 14px sans-serif; background: #fff; }
 #info { position: absolute; top: 8px; left: 8px; background: rgba(255,255,255,.85); padding: 6px 8px; }
 svg { width: 100vw; height: 100vh; display: block; }
 .graph { stroke: #b0b0b0; stroke-width: 1.5; fill: none; }
 #route { stroke: #1f5fd0; stroke-width: 7; stroke-opacity: .45; fill: none; }
 #raw { stroke: #ff9900; stroke-width: 2; stroke-dasharray: 6 4; fill: none; }
 #matched { stroke: #e00000; stroke-width: 4; fill: none; }
 #here { fill: #e00000; stroke: #fff; stroke-width: 2; }
</style></head>
<body>
<div id="info">navpdr: loading…</div>
<svg id="map" xmlns="http://www.w3.org/2000/svg">
 <g id="graph"></g><polyline id="route" points=""/><polyline id="raw" points=""/>
 <polyline id="matched" points=""/><circle id="here" r="0"/>
</svg>
<script>
"use strict";
const token = new URLSearchParams(location.search).get("token") || "";
const base = location.pathname.replace(/\\/view$/, "");
const svg = document.getElementById("map");
let pending = false;

function project(all) {
  const w = svg.clientWidth || 1000, h = svg.clientHeight || 800;
  let s = 90, n = -90, west = 180, e = -180;
  for (const [la, lo] of all) {
    s = Math.min(s, la); n = Math.max(n, la); west = Math.min(west, lo); e = Math.max(e, lo);
  }
  if (s > n) { return () => [0, 0]; }
  const k = Math.cos((s + n) / 2 * Math.PI / 180);
  const dx = Math.max((e - west) * k, 1e-6), dy = Math.max(n - s, 1e-6);
  const sc = 0.9 * Math.min(w / dx, h / dy);
  const ox = (w - dx * sc) / 2, oy = (h - dy * sc) / 2;
  return ([la, lo]) => [ox + (lo - west) * k * sc, oy + (n - la) * sc];
}

function pts(line, p) { return line.map((q) => p(q).map((v) => v.toFixed(1)).join(",")).join(" "); }

function draw(d) {
  const focus = d.matched.length ? d.matched : d.raw;
  const all = [].concat(focus, d.route || [], d.raw);
  const p = project(all.length ? all : [].concat(...d.graph));
  const g = document.getElementById("graph");
  g.innerHTML = d.graph.map((l) => '<polyline class="graph" points="' + pts(l, p) + '"/>').join("");
  document.getElementById("route").setAttribute("points", d.route ? pts(d.route, p) : "");
  document.getElementById("raw").setAttribute("points", pts(d.raw, p));
  document.getElementById("matched").setAttribute("points", pts(d.matched, p));
  const here = document.getElementById("here");
  if (d.matched.length) {
    const [x, y] = p(d.matched[d.matched.length - 1]);
    here.setAttribute("cx", x); here.setAttribute("cy", y); here.setAttribute("r", 7);
  }
  const st = d.state, gd = st.guidance;
  document.getElementById("info").textContent = "steps " + st.steps + " · " + (st.street || "not matched yet") +
    (gd && gd.next ? " · " + gd.next.text : "") + (gd && gd.arrived ? " · arrived" : "") +
    " · " + d.matched.length + " matched positions";
  document.body.setAttribute("data-drawn", String(d.matched.length));
}

async function refresh() {
  if (pending) { return; }
  pending = true;
  try {
    const r = await fetch(base + "/view-data?token=" + encodeURIComponent(token));
    if (r.ok) { draw(await r.json()); } else { document.getElementById("info").textContent = "navpdr: " + r.status; }
  } finally { pending = false; }
}

refresh();
try {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + base +
                           "/stream?token=" + encodeURIComponent(token));
  ws.onmessage = () => refresh();
} catch (e) { /* no live updates */ }
</script></body></html>
"""
