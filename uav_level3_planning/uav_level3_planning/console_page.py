"""The commander console's single page (HTML + CSS + JS, no external resources), served by commander_console.

Kept as a Python string so that it installs with the package in every install mode. The page polls
/api/state twice a second and draws the map as SVG; every button POSTs JSON to /api/*.
"""

PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>UAV team - commander console</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
 body{font:13px/1.35 system-ui,sans-serif;margin:0;background:#f4f5f7;color:#222}
 header{background:#1d2b3a;color:#fff;padding:6px 12px;display:flex;gap:16px;align-items:center}
 header h1{font-size:16px;margin:0} header .st{opacity:.85}
 main{display:grid;grid-template-columns:minmax(420px,1fr) minmax(520px,1.2fr);gap:10px;padding:10px}
 section{background:#fff;border:1px solid #d6d9de;border-radius:6px;padding:8px}
 h2{font-size:13px;margin:0 0 6px;text-transform:uppercase;letter-spacing:.04em;color:#456}
 #map{width:100%;height:480px;background:#eef3ee;border:1px solid #ccd}
 table{border-collapse:collapse;width:100%} td,th{border-bottom:1px solid #e3e5e8;padding:2px 4px;text-align:left;vertical-align:top}
 th{background:#f0f2f5} .plans{display:grid;grid-template-columns:1fr 1fr;gap:8px}
 .state{font-weight:bold;padding:1px 6px;border-radius:3px;background:#dde}
 .state.proposed{background:#ffe9a8}.state.approved,.state.executing{background:#bfe8c4}.state.completed{background:#b9d7f5}
 .state.rejected,.state.aborted{background:#f6c1c1}
 button{font:inherit;padding:4px 10px;margin:2px;border-radius:4px;border:1px solid #888;background:#fafafa;cursor:pointer}
 button.go{background:#2e8b57;color:#fff;border-color:#256f46} button.no{background:#b33;color:#fff;border-color:#922}
 button:disabled{opacity:.45;cursor:default} input[type=text]{font:inherit;padding:3px;width:60%}
 .ev{font-family:ui-monospace,monospace;font-size:12px;max-height:260px;overflow:auto}
 .ev div{border-bottom:1px dotted #ddd;padding:1px 0} .warn{color:#a05a00} .error{color:#b00000;font-weight:bold}
 .bar{height:10px;background:#e3e5e8;border-radius:5px;overflow:hidden;width:120px;display:inline-block;vertical-align:middle}
 .bar i{display:block;height:100%;background:#2e8b57}
 #msg{margin-left:auto} .row{display:flex;gap:6px;align-items:center;flex-wrap:wrap}
</style></head><body>
<header><h1>UAV team &middot; commander console</h1><span class="st" id="clock">t = -</span>
<span class="st" id="conn">connecting...</span><span id="msg" data-testid="message"></span></header>
<main>
 <div>
  <section><h2>Map (ENU, m)</h2><svg id="map" data-testid="map" viewBox="0 0 100 100" preserveAspectRatio="xMidYMid meet"></svg>
   <div id="legend" style="font-size:11px;color:#555">vehicles: triangles along the heading &middot; routes: lines (dashed: proposed) &middot;
   red: no-fly &middot; orange: hazard &middot; grey: buildings &middot; &#x2716; targets &middot; &#x25CB; tracks</div></section>
  <section><h2>Vehicles and task progress</h2><table data-testid="vehicles"><thead><tr><th>vehicle</th><th>position</th><th>speed</th>
   <th>task</th><th>state</th><th>progress</th><th>order</th></tr></thead><tbody id="vehicles"></tbody></table>
   <div id="progress" data-testid="progress" style="margin-top:6px"></div></section>
 </div>
 <div>
  <section><h2>Mission</h2><div class="row"><input type="text" id="mission" data-testid="mission-file" placeholder="mission YAML path on this machine">
   <button id="submit" data-testid="submit">Submit mission</button></div></section>
  <section><h2>Plans</h2><div class="plans">
   <div><div>Proposed: <span id="p-head" data-testid="proposed-head">none</span></div><table data-testid="proposed"><thead><tr><th>vehicle</th><th>task</th><th>type</th><th>where</th><th>detail</th></tr></thead><tbody id="p-rows"></tbody></table></div>
   <div><div>Current: <span id="c-head" data-testid="current-head">none</span></div><table data-testid="current"><thead><tr><th>vehicle</th><th>task</th><th>type</th><th>where</th><th>detail</th></tr></thead><tbody id="c-rows"></tbody></table></div>
  </div>
  <div class="row" style="margin-top:6px"><input type="text" id="comment" data-testid="comment" placeholder="comment (sent with approve / reject, or alone)">
   <button class="go" id="approve" data-testid="approve">Approve</button><button id="reject" data-testid="reject">Reject</button>
   <button id="note" data-testid="note">Comment</button><button class="no" id="abort" data-testid="abort">Abort (hold)</button></div></section>
  <section><h2>Faults, QoS alerts, advice</h2><div id="alerts" data-testid="alerts">none</div></section>
  <section><h2>Timeline</h2><div class="ev" id="events" data-testid="timeline"></div></section>
 </div>
</main>
<script>
"use strict";
const $ = id => document.getElementById(id);
const COLORS = ["#0072b2","#e69f00","#009e73","#cc79a7","#56b4e9","#d55e00","#f0e442"];
const colorOf = {}; let snap = null;
function col(v){ if(!(v in colorOf)) colorOf[v] = COLORS[Object.keys(colorOf).length % COLORS.length]; return colorOf[v]; }
function esc(s){ return String(s ?? "").replace(/[&<>"]/g, c => ({"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}[c])); }
function fmt(x, d=0){ return (x === null || x === undefined) ? "-" : Number(x).toFixed(d); }
async function post(path, body){
  try {
    const r = await fetch(path, {method:"POST", headers:{"Content-Type":"application/json"}, body: JSON.stringify(body||{})});
    const j = await r.json(); say(j.message || (j.ok ? "ok" : "failed"), !j.ok); return j;
  } catch(e){ say("console unreachable: " + e, true); return {ok:false}; }
}
function say(text, bad){ const m = $("msg"); m.textContent = text; m.className = bad ? "error" : ""; }
function planHead(p){ return p ? `${esc(p.plan_id)} r${p.revision} <span class="state ${p.state}" data-testid="state">${p.state}</span> ${esc(p.reason||"")} (cost ${fmt(p.total_cost)} s)` : "none"; }
function planRows(p){ return p ? p.rows.map(r => `<tr data-vehicle="${esc(r.vehicle)}"><td style="color:${col(r.vehicle)}">${esc(r.vehicle)}</td><td>${esc(r.task_id)}</td><td>${esc(r.type)}</td><td>${esc(r.where)}</td><td>${esc(r.detail)}</td></tr>`).join("") : ""; }
function drawMap(s){
  const pts = [];
  s.vehicles.forEach(v => pts.push([v.x, v.y]));
  [s.proposed, s.current].forEach(p => p && p.rows.forEach(r => r.route.forEach(q => pts.push(q))));
  s.zones.forEach(z => { if (z.polygon.length) z.polygon.forEach(q => pts.push(q)); else { pts.push([z.center[0]-z.radius, z.center[1]-z.radius]); pts.push([z.center[0]+z.radius, z.center[1]+z.radius]); } });
  s.targets.forEach(t => pts.push([t.x, t.y])); s.tracks.forEach(t => pts.push([t.x, t.y]));
  if (!pts.length) { $("map").innerHTML = '<text x="50" y="50" text-anchor="middle" font-size="4" fill="#888">no vehicle yet</text>'; return; }
  let x0 = Math.min(...pts.map(p=>p[0])), x1 = Math.max(...pts.map(p=>p[0])), y0 = Math.min(...pts.map(p=>p[1])), y1 = Math.max(...pts.map(p=>p[1]));
  const pad = Math.max(60, 0.1 * Math.max(x1-x0, y1-y0)); x0 -= pad; x1 += 1.8 * pad; y0 -= pad; y1 += pad;  // room for labels on the right
  const w = x1 - x0, h = y1 - y0, S = Math.max(w, h) / 100;
  const X = x => x, Y = y => -y;  // ENU north up: SVG y grows down
  const svg = $("map"); svg.setAttribute("viewBox", `${x0} ${-y1} ${w} ${h}`);
  let o = `<rect x="${x0}" y="${-y1}" width="${w}" height="${h}" fill="#eef3ee"/>`;
  s.zones.forEach(z => {
    const c = z.kind === "no_fly" ? "#d62020" : z.kind === "hazard" ? "#ff8c00" : "#8c8c99";
    const fill = z.kind === "building" ? "#b0b0bb" : c;
    if (z.polygon.length) o += `<polygon data-zone="${esc(z.id)}" points="${z.polygon.map(q=>X(q[0])+","+Y(q[1])).join(" ")}" fill="${fill}" fill-opacity="0.3" stroke="${c}" stroke-width="${S*0.4}"/>`;
    else o += `<circle data-zone="${esc(z.id)}" cx="${X(z.center[0])}" cy="${Y(z.center[1])}" r="${z.radius}" fill="${fill}" fill-opacity="0.25" stroke="${c}" stroke-width="${S*0.4}"/>`;
    const lx = z.polygon.length ? z.polygon[0][0] : z.center[0], ly = z.polygon.length ? z.polygon[0][1] : z.center[1];
    o += `<text x="${X(lx)}" y="${Y(ly)}" font-size="${S*2.2}" fill="${c}">${esc(z.id)}</text>`;
  });
  const route = (p, dash) => p && p.rows.forEach(r => { if (r.route.length > 1) o += `<polyline data-route="${esc(r.vehicle)}/${esc(r.task_id)}" points="${r.route.map(q=>X(q[0])+","+Y(q[1])).join(" ")}" fill="none" stroke="${col(r.vehicle)}" stroke-width="${S*0.6}" ${dash ? `stroke-dasharray="${S*2} ${S*1.5}"` : ""} stroke-opacity="0.85"/>`; });
  route(s.current, false); route(s.proposed, true);
  s.targets.forEach(t => { const d = S*1.8; o += `<g data-target="${esc(t.id)}" stroke="#c00" stroke-width="${S*0.6}"><line x1="${X(t.x)-d}" y1="${Y(t.y)-d}" x2="${X(t.x)+d}" y2="${Y(t.y)+d}"/><line x1="${X(t.x)-d}" y1="${Y(t.y)+d}" x2="${X(t.x)+d}" y2="${Y(t.y)-d}"/></g><text x="${X(t.x)+2*d}" y="${Y(t.y)}" font-size="${S*2.2}" fill="#c00">${esc(t.id)}</text>`; });
  s.tracks.forEach(t => { o += `<circle data-track="${esc(t.id)}" cx="${X(t.x)}" cy="${Y(t.y)}" r="${Math.max(t.sigma||0, S*1.2)}" fill="none" stroke="#a0a" stroke-width="${S*0.4}"/>`; });
  s.vehicles.forEach(v => {
    const L = S*3.2, a = v.yaw, c = v.stale ? "#888" : col(v.vehicle_id);
    const p = [[L, 0], [-0.6*L, 0.5*L], [-0.6*L, -0.5*L]].map(([dx, dy]) => [v.x + dx*Math.cos(a) - dy*Math.sin(a), v.y + dx*Math.sin(a) + dy*Math.cos(a)]);
    o += `<polygon data-vehicle="${esc(v.vehicle_id)}" points="${p.map(q=>X(q[0])+","+Y(q[1])).join(" ")}" fill="${c}" stroke="#000" stroke-width="${S*0.2}"/>`;
    o += `<text x="${X(v.x)+L}" y="${Y(v.y)-L}" font-size="${S*2.4}" font-weight="bold" fill="${c}">${esc(v.vehicle_id)}</text>`;
  });
  svg.innerHTML = o;
}
function render(s){
  snap = s;
  $("clock").textContent = `t = ${fmt(s.now, 1)} s`;
  $("p-head").innerHTML = planHead(s.proposed); $("p-rows").innerHTML = planRows(s.proposed);
  $("c-head").innerHTML = planHead(s.current); $("c-rows").innerHTML = planRows(s.current);
  $("approve").disabled = $("reject").disabled = !s.proposed;
  $("abort").disabled = !(s.current && (s.current.state === "approved" || s.current.state === "executing"));
  $("vehicles").innerHTML = s.vehicles.map(v => { const t = s.tasks[v.vehicle_id] || {};
    return `<tr data-vehicle="${esc(v.vehicle_id)}"><td style="color:${col(v.vehicle_id)}"><b>${esc(v.vehicle_id)}</b>${v.stale ? " (stale)" : ""}${v.gps_valid ? "" : " GPS lost"}</td>
    <td data-testid="pos">${fmt(v.x)}, ${fmt(v.y)}, ${fmt(v.z)}</td><td>${fmt(v.speed,1)} m/s</td><td>${esc(t.task_id||"-")}</td><td>${esc(t.state||"-")}</td>
    <td><span class="bar"><i style="width:${Math.round(100*(t.progress||0))}%"></i></span> ${Math.round(100*(t.progress||0))} %</td><td>${esc(t.order||"")}</td></tr>`; }).join("");
  const g = s.progress || {};
  $("progress").innerHTML = g.tasks_total !== undefined ? `execution: ${g.tasks_completed}/${g.tasks_total} tasks <span class="bar"><i style="width:${Math.round(100*(g.progress||0))}%"></i></span>${g.done ? " &mdash; " + esc(g.message||"ended") : ""}` : "execution: not started";
  const al = [];
  s.faults.forEach(f => al.push(`<div class="error">FAULT ${esc(f.vehicle)}: ${esc(f.fault)} (${esc(f.severity)}) ${esc(f.description)}</div>`));
  s.alerts.forEach(a => al.push(`<div class="warn">QoS: ${esc(a)}</div>`));
  s.advice.forEach(a => al.push(`<div class="warn">advice: ${esc(a)}</div>`));
  $("alerts").innerHTML = al.length ? al.join("") : "none";
  const ev = $("events"), atEnd = ev.scrollTop + ev.clientHeight >= ev.scrollHeight - 4;
  ev.innerHTML = s.events.map(e => `<div class="${e.level}" data-kind="${e.kind}">[${fmt(e.t,1)} s ${new Date(e.wall*1000).toLocaleTimeString()}] ${esc(e.text)}</div>`).join("");
  if (atEnd) ev.scrollTop = ev.scrollHeight;
  drawMap(s);
}
async function poll(){
  try { const r = await fetch("/api/state", {cache:"no-store"}); render(await r.json()); $("conn").textContent = "live"; }
  catch(e){ $("conn").textContent = "console unreachable"; }
  setTimeout(poll, 500);
}
$("submit").onclick = () => post("/api/submit", {mission_file: $("mission").value});
$("approve").onclick = () => snap && snap.proposed && post("/api/decide", {approve:true, comment:$("comment").value, plan_id:snap.proposed.plan_id, revision:snap.proposed.revision});
$("reject").onclick = () => snap && snap.proposed && post("/api/decide", {approve:false, comment:$("comment").value, plan_id:snap.proposed.plan_id, revision:snap.proposed.revision});
$("note").onclick = () => post("/api/comment", {text:$("comment").value});
$("abort").onclick = () => { if (confirm("Abort: execution stops and every vehicle holds where it is. Abort?")) post("/api/abort", {}); };
poll();
</script></body></html>
"""
