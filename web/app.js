// hybridcam operator console. Plain JS, no build step: live views are MJPEG <img>s, everything
// else arrives over one EventSource (/api/events) and a few GETs at start-up.
"use strict";

const CLASSES = ["van", "car", "motorcycle", "pedestrian"];
const COLORS = { van: "#c38cf5", car: "#59d185", motorcycle: "#ffab48", pedestrian: "#4fc3f7", unknown: "#9aa4b2" };
const TOKEN = new URLSearchParams(location.search).get("token");

const $ = (id) => document.getElementById(id);
const url = (path) => (TOKEN ? `${path}${path.includes("?") ? "&" : "?"}token=${encodeURIComponent(TOKEN)}` : path);
const fmt = (v, d = 1) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d));
const clsName = (c) => c || "unknown";
const clsTag = (c, empty = "UNKNOWN") =>
  c ? `<span class="cls ${c}">${c}</span>` : `<span class="cls none">${empty}</span>`;
const clock = (t) => {
  const s = Math.max(0, Math.floor(t));
  return `${String(Math.floor(s / 3600)).padStart(2, "0")}:${String(Math.floor(s / 60) % 60).padStart(2, "0")}:${String(s % 60).padStart(2, "0")}`;
};

const state = { omni: null, ptz: null, records: [], counts: null, history: [], dirty: { tracks: false }, lagged: 0, answers: new Map() };

async function api(method, path, body) {
  const opt = { method, headers: {} };
  if (body !== undefined) {
    opt.headers["Content-Type"] = "application/json";
    opt.body = JSON.stringify(body);
  }
  const r = await fetch(url(path), opt);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(data.error || `${r.status} ${r.statusText}`);
  return data;
}

function toast(text, ok = true) {
  const t = $("toast");
  t.textContent = text;
  t.className = "toast " + (ok ? "ok" : "err");
  clearTimeout(toast.timer);
  toast.timer = setTimeout(() => { t.textContent = ""; t.className = "toast"; }, 4000);
}

async function command(path, body, what) {
  try {
    const snap = await api("POST", path, body);
    renderPtz(snap);
    toast(what);
  } catch (e) {
    toast(`${what}: ${e.message}`, false);
  }
}

// ---- omni view ---------------------------------------------------------------------------------
function drawOmni() {
  const o = state.omni;
  const cv = $("omni-overlay");
  if (!o || !o.geometry) return;
  const g = o.geometry;
  if (cv.width !== g.width || cv.height !== g.height) { cv.width = g.width; cv.height = g.height; }
  const ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height);
  // The ±region wedge around θ = 0.
  const a0 = ((g.road_normal_deg - g.region_half_deg) * Math.PI) / 180;
  const a1 = ((g.road_normal_deg + g.region_half_deg) * Math.PI) / 180;
  ctx.save();
  ctx.beginPath();
  ctx.moveTo(g.center.x, g.center.y);
  ctx.arc(g.center.x, g.center.y, g.circle_radius_px, a0, a1);
  ctx.closePath();
  ctx.fillStyle = "rgba(63,167,255,0.07)";
  ctx.fill();
  ctx.setLineDash([6, 5]);
  ctx.strokeStyle = "rgba(63,167,255,0.75)";
  ctx.lineWidth = 1.2;
  ctx.stroke();
  ctx.restore();
  ctx.font = "11px ui-monospace, monospace";
  ctx.fillStyle = "rgba(63,167,255,0.9)";
  const la = (g.road_normal_deg * Math.PI) / 180;
  ctx.fillText(`|θ| ≤ ${g.region_half_deg}°`, g.center.x + Math.cos(la) * g.circle_radius_px * 0.55 - 28, g.center.y + Math.sin(la) * g.circle_radius_px * 0.55);

  const serving = state.ptz && state.ptz.job ? state.ptz.job.track_id : null;
  for (const t of o.tracks) {
    if (t.state === "tentative") continue;
    const c = t.class || t.frame_class;
    const col = COLORS[clsName(c)];
    const b = t.bbox;
    ctx.lineWidth = t.id === serving ? 2.5 : 1.5;
    ctx.strokeStyle = col;
    ctx.setLineDash(t.state === "coasting" ? [3, 3] : []);
    ctx.strokeRect(b.x, b.y, b.w, b.h);
    ctx.setLineDash([]);
    const label = `#${t.id} ${t.class ? t.class : t.in_region ? (t.frame_class || "…") + "?" : "UNKNOWN"}`;
    const w = ctx.measureText(label).width + 6;
    ctx.fillStyle = "rgba(0,0,0,0.65)";
    ctx.fillRect(b.x, b.y - 14, w, 13);
    ctx.fillStyle = col;
    ctx.fillText(label, b.x + 3, b.y - 4);
    if (t.id === serving) {
      // The object the PTZ serves: a reticle around it.
      const cx = t.centroid.x, cy = t.centroid.y, r = Math.max(b.w, b.h) / 2 + 8;
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(cx, cy, r, 0, 2 * Math.PI);
      for (const [dx, dy] of [[1, 0], [-1, 0], [0, 1], [0, -1]]) {
        ctx.moveTo(cx + dx * (r - 4), cy + dy * (r - 4));
        ctx.lineTo(cx + dx * (r + 6), cy + dy * (r + 6));
      }
      ctx.stroke();
      ctx.fillStyle = "#ffffff";
      ctx.fillText(`PTZ ${state.ptz.mode}`, cx + r + 4, cy - r);
    }
  }
  const m = state.ptz && state.ptz.manual;
  if (m && m.point) {
    const [x, y] = m.point;
    ctx.strokeStyle = "#f5b942";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x - 9, y); ctx.lineTo(x + 9, y); ctx.moveTo(x, y - 9); ctx.lineTo(x, y + 9);
    ctx.stroke();
    ctx.fillStyle = "#f5b942";
    ctx.fillText("PTZ manual", x + 10, y - 6);
  }
}

function onOmni(o) {
  state.omni = o;
  $("omni-frame").textContent = `frame ${o.frame}`;
  $("sim-time").textContent = clock(o.t_s);
  $("top-omni-fps").textContent = `${fmt(o.health.fps)} fps`;
  $("top-tracks").textContent = o.tracks.filter((t) => t.state !== "tentative").length;
  state.dirty.tracks = true;
  requestAnimationFrame(drawOmni);
}

function renderTracks() {
  if (!state.dirty.tracks || !state.omni) return;
  state.dirty.tracks = false;
  const serving = state.ptz && state.ptz.job ? state.ptz.job.track_id : null;
  const rows = state.omni.tracks
    .filter((t) => t.state !== "tentative")
    .map((t) => `<tr class="${t.id === serving ? "serving" : ""}" data-id="${t.id}"><td>#${t.id}</td><td>${t.state}</td>` +
      `<td>${t.class ? clsTag(t.class) : t.frame_class ? `<span class="dim">${t.frame_class}?</span>` : clsTag(null)}</td>` +
      `<td>${t.votes.join(" / ")}</td><td>${fmt(t.theta_deg)}°</td><td>${t.in_region ? "inside" : "–"}</td>` +
      `<td>${t.truth ? clsTag(t.truth) : "–"}</td></tr>`);
  $("tracks").tBodies[0].innerHTML = rows.join("");
  $("tracks-count").textContent = rows.length;
  renderHealth();
}

// ---- classification log and counts --------------------------------------------------------------
// Why a hybrid answer is what it is: the omni kNN votes and the chosen SVM's PTZ votes, both
// weighed in (the SVM of the hybrid answer's group).
function votesWhy(r) {
  if (!r.hybrid || !r.ptz_votes) return "";
  const carVan = r.hybrid === "car" || r.hybrid === "van";
  const v = carVan ? r.ptz_votes.car_van_svm : r.ptz_votes.ped_moto_svm;
  const [a, b, na, nb] = carVan ? [0, 1, "van", "car"] : [2, 3, "motorcycle", "pedestrian"];
  return `omni votes ${na} ${r.votes[a]} / ${nb} ${r.votes[b]} · PTZ votes ${na} ${v[a]} / ${nb} ${v[b]}`;
}

function logRow(r) {
  const final = r.hybrid || r.omni;
  const mark = r.truth ? (final === r.truth ? '<span class="okmark">✓</span>' : '<span class="badmark">✗</span>') : "";
  return `<tr><td>${clock(r.t_s)}</td><td>#${r.track_id}</td><td>${clsTag(r.omni)}</td>` +
    `<td>${r.ptz_only ? clsTag(r.ptz_only) : '<span class="dim">–</span>'}</td>` +
    `<td title="${votesWhy(r)}">${r.hybrid ? clsTag(r.hybrid) : '<span class="dim">–</span>'}</td>` +
    `<td>${r.truth ? clsTag(r.truth) : '<span class="dim">–</span>'}</td><td>${mark}</td></tr>`;
}

function renderLog() {
  const recent = state.records.slice(-200).reverse();
  $("classlog").tBodies[0].innerHTML = recent.map(logRow).join("");
  const judged = state.records.filter((r) => r.truth);
  if (judged.length) {
    const ok = judged.filter((r) => (r.hybrid || r.omni) === r.truth).length;
    $("log-accuracy").textContent = `${ok}/${judged.length} match ground truth (${fmt((100 * ok) / judged.length)}%)`;
  }
}

function renderCounts() {
  const c = state.counts || { van: 0, car: 0, motorcycle: 0, pedestrian: 0, unknown: 0 };
  $("counts").innerHTML = [...CLASSES, "unknown"]
    .map((k) => `<div style="border-top:3px solid ${COLORS[k]}"><b>${c[k]}</b><span>${k}</span></div>`)
    .join("");
  drawPlot();
}

function drawPlot() {
  const cv = $("counts-plot");
  const w = (cv.width = cv.clientWidth || 420), h = (cv.height = cv.clientHeight || 150);
  const ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, w, h);
  const pts = state.history.slice();
  if (state.counts && state.omni) pts.push({ t_s: state.omni.t_s, counts: state.counts });
  ctx.fillStyle = "#7d8a9c";
  ctx.font = "10px ui-monospace, monospace";
  if (pts.length < 2) { ctx.fillText("counts over time appear after the first minute", 10, h / 2); return; }
  const t0 = pts[0].t_s, t1 = pts[pts.length - 1].t_s || 1;
  const max = Math.max(1, ...pts.map((p) => Math.max(...CLASSES.map((k) => p.counts[k]), p.counts.unknown)));
  const X = (t) => 30 + ((t - t0) / Math.max(1e-9, t1 - t0)) * (w - 40);
  const Y = (v) => h - 16 - (v / max) * (h - 28);
  ctx.strokeStyle = "#273142";
  ctx.beginPath(); ctx.moveTo(30, 8); ctx.lineTo(30, h - 16); ctx.lineTo(w - 8, h - 16); ctx.stroke();
  ctx.fillText(String(max), 4, 14); ctx.fillText("0", 18, h - 16);
  ctx.fillText(clock(t0), 30, h - 4); ctx.fillText(clock(t1), w - 58, h - 4);
  for (const k of [...CLASSES, "unknown"]) {
    ctx.strokeStyle = COLORS[k];
    ctx.lineWidth = 1.6;
    ctx.beginPath();
    pts.forEach((p, i) => (i ? ctx.lineTo(X(p.t_s), Y(p.counts[k])) : ctx.moveTo(X(p.t_s), Y(p.counts[k]))));
    ctx.stroke();
  }
}

function onClassification(r) {
  // A PTZ answer that arrived before the omni record (the PTZ saw the object first).
  const a = state.answers.get(r.track_id);
  if (a) { r.ptz_only = r.ptz_only || a.ptz_only; r.hybrid = r.hybrid || a.hybrid; r.ptz_votes = r.ptz_votes || a.ptz_votes; state.answers.delete(r.track_id); }
  state.records.push(r);
  if (state.records.length > 500) state.records.shift();
  if (state.counts) state.counts[clsName(r.omni)] += 1;
  renderLog();
  renderCounts();
}

// PTZ-only / hybrid answers fill the log row of their object (or wait for it).
function onPtzAnswer(e) {
  const r = state.records.slice().reverse().find((x) => x.track_id === e.track_id);
  const target = r || state.answers.get(e.track_id) || {};
  target.ptz_only = e.ptz_only || target.ptz_only || null;
  target.hybrid = e.hybrid || target.hybrid || null;
  target.ptz_votes = e.ptz_votes || target.ptz_votes || null;
  if (r) { renderLog(); return; }
  state.answers.set(e.track_id, target);
  if (state.answers.size > 200) state.answers.delete(state.answers.keys().next().value);
}

// ---- PTZ panel -------------------------------------------------------------------------------------
// The PTZ view's overlay: the largest moving blob of the latest still frame, with the PTZ class.
function drawPtzOverlay(p) {
  const cv = $("ptz-overlay");
  if (!cv || !p.frame_size) return;
  const [w, h] = p.frame_size;
  if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; }
  const ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, w, h);
  const b = p.blob;
  if (!b) return;
  const color = COLORS[p.ptz_class || "unknown"];
  const lw = Math.max(2, w / 320);
  ctx.strokeStyle = color;
  ctx.lineWidth = lw;
  ctx.strokeRect(b.x, b.y, b.w, b.h);
  ctx.font = `${Math.round(Math.max(12, w / 50))}px ui-monospace, monospace`;
  const label = p.ptz_class ? p.ptz_class : "blob";
  ctx.fillStyle = "rgba(0,0,0,.6)";
  ctx.fillRect(b.x, Math.max(0, b.y - w / 40 - 4), ctx.measureText(label).width + 8, w / 40 + 4);
  ctx.fillStyle = color;
  ctx.fillText(label, b.x + 4, Math.max(w / 40, b.y - 4));
}

function renderPtz(p) {
  state.ptz = p;
  const job = p.job || { mode: "idle" };
  $("ptz-mode").innerHTML = `<span class="badge" data-mode="${p.mode}">${p.mode}</span>`;
  const badge = $("ptz-mode-badge");
  badge.textContent = p.mode;
  badge.dataset.mode = p.mode;
  const from = job.origin_track_id !== undefined && job.origin_track_id !== job.track_id ? ` (took over from #${job.origin_track_id})` : "";
  $("ptz-job").textContent = job.track_id !== undefined ? `${job.mode} #${job.track_id}${from} since ${clock(job.since_s)}` : p.manual ? "operator command" : "—";
  $("ptz-target").innerHTML = p.target_class ? clsTag(p.target_class) : '<span class="dim">none</span>';
  $("ptz-target").dataset.value = p.target_class || "";
  $("ptz-pantilt").textContent = p.pose ? `${fmt(p.pose.pan_deg)}° / ${fmt(p.pose.tilt_deg)}°` : "–";
  $("ptz-zoom").textContent = p.pose ? `${fmt(p.pose.zoom, 2)}×` : "–";
  $("ptz-moving").innerHTML = p.moving ? '<span style="color:var(--warn)">moving</span>' : '<span style="color:var(--ok)">settled</span>';
  $("ptz-queue").textContent = p.classify_queue.length ? p.classify_queue.map((i) => `#${i}`).join(" ") : "empty";
  $("ptz-moves").textContent = p.moves;
  $("ptz-driver").innerHTML = `${p.driver.name || "–"} ${p.driver.ok ? '<span class="okmark">● ok</span>' : `<span class="badmark">● ${p.driver.last_error || "error"}</span>`}`;
  $("ptz-aim").textContent = p.aim === "lut" ? "aim: LUT" : p.aim === "sim_geometry" ? "aim: site geometry" : "";
  $("ptz-skipped-total").textContent = p.skipped_total;
  $("ptz-skipped").innerHTML = p.skipped.length
    ? p.skipped.slice().reverse().map((e) => `<li><span class="mono">${clock(e.t_s)}</span> ${e.kind} #${e.track_id}: <span class="dim">${e.reason}</span></li>`).join("")
    : '<li class="dim">none</li>';
  $("ptz-frame").textContent = `frame ${p.frame}`;
  $("top-ptz-fps").textContent = `${fmt(p.health.fps)} fps`;
  drawPtzOverlay(p);
  $("ptz-hud").textContent = p.pose ? `pan ${fmt(p.pose.pan_deg)}°  tilt ${fmt(p.pose.tilt_deg)}°  zoom ${fmt(p.pose.zoom, 1)}×  ${p.moving ? "● moving" : "○ settled"}` : "–";
  // Reflect the actor's state in the controls unless the operator is using them right now.
  if (document.activeElement !== $("target-class")) $("target-class").value = p.target_class || "";
  $("follow").checked = p.follow_enabled;
  $("zoom-follow").checked = p.zoom_follow;
}

// ---- PTZ activity (scheduler decisions and operator commands) -----------------------------------
function describe(c) {
  switch (c.command) {
    case "set_target": return `operator: target class ${c.class || "none"}`;
    case "set_follow": return `operator: follow ${c.enabled ? "on" : "off"}`;
    case "set_zoom_follow": return `operator: zoom while following ${c.enabled ? "on" : "off"}`;
    case "point": return `operator: point at (${c.x.toFixed(0)}, ${c.y.toFixed(0)})`;
    case "home": return "operator: home";
    default: return c.command;
  }
}

function activity(kind, e) {
  const list = $("activity");
  if (list.firstElementChild && list.firstElementChild.classList.contains("dim")) list.innerHTML = "";
  const li = document.createElement("li");
  const subject = e.track_id !== undefined ? `${e.kind} #${e.track_id} — ` : "";
  li.innerHTML = `<span class="mono dim">${clock(e.t_s)}</span><span class="what ${kind}">${kind.replace("_", " ")}</span><span>${subject}${e.reason || (kind === "went_home" ? "no job: PTZ home" : "")}</span>`;
  list.prepend(li);
  while (list.children.length > 60) list.lastElementChild.remove();
}

// A `schedule` or `command` event, live or from `/api/activity`.
function onActivity(e) {
  if (e.type === "schedule") activity(e.event.event, e.event);
  else if (e.type === "command") activity("command", { t_s: e.t_s, reason: describe(e.command) });
  else if (e.type === "votes_stopped") {
    const why = `speed ${fmt(e.speed_ratio, 2)}× its speed when classified: on another object, later PTZ votes not counted`;
    activity("votes_stopped", { t_s: e.t_s, kind: "track", track_id: e.track_id, reason: why });
  }
}

// ---- health --------------------------------------------------------------------------------------
function healthBlock(h, extra) {
  const stages = Object.entries(h.stage_ms || {});
  const max = Math.max(1, ...stages.map(([, v]) => v));
  return `<div class="metric"><span>rate</span><span class="mono">${fmt(h.fps)} fps</span></div>` +
    `<div class="metric"><span>frames</span><span class="mono">${h.frames}</span></div>` +
    `<div class="metric"><span>dropped frames</span><span class="mono">${h.dropped_frames}</span></div>` +
    `<div class="metric"><span>errors</span><span class="mono">${h.errors}</span></div>` + extra +
    stages.map(([k, v]) => `<div class="metric"><span>${k}</span><span class="bar"><i style="width:${(100 * v) / max}%"></i></span><span class="mono">${fmt(v, 2)} ms</span></div>`).join("");
}

// The omni camera's link: "up", or "camera down" with the reason / reconnect attempt.
function cameraText(c) {
  switch (c.state) {
    case "up": return "up";
    case "connecting": return `connecting (attempt ${c.attempt})`;
    case "down": return `camera down: ${c.reason}`;
    case "reconnecting": return `camera down: ${c.reason} — reconnect attempt ${c.attempt + 1} in ${fmt(c.retry_in_s)} s`;
    case "ended": return `ended: ${c.reason}`;
    default: return c.state;
  }
}

function esc(t) {
  return String(t).replace(/[&<>"]/g, (ch) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[ch]);
}

function renderCamera(cam) {
  const pill = $("top-camera");
  pill.hidden = cam.state === "up";
  pill.dataset.state = "lost";
  pill.textContent = cam.state === "ended" ? "omni source ended" : cam.state === "connecting" ? "camera connecting" : "camera down";
  pill.title = cameraText(cam);
}

function renderHealth() {
  const cam = state.omni && state.omni.camera;
  if (cam) renderCamera(cam);
  if (state.omni) $("health-omni").innerHTML = healthBlock(state.omni.health, cam ?
    `<div class="metric"><span>camera</span><span class="mono ${cam.state === "up" ? "okmark" : "badmark"}">${esc(cameraText(cam))}</span></div>` +
    `<div class="metric"><span>source</span><span class="mono">${esc(cam.source)}</span></div>` +
    `<div class="metric"><span>reconnects / errors</span><span class="mono">${cam.reconnects} / ${cam.errors}</span></div>` : "");
  if (state.ptz) {
    const d = state.ptz.driver;
    const pc = state.ptz.camera;
    $("health-ptz").innerHTML = healthBlock(state.ptz.health,
      `<div class="metric"><span>driver</span><span class="mono ${d.ok ? "okmark" : "badmark"}">${esc(d.name)}: ${d.ok ? "ok" : "error"} (${d.errors} errors)</span></div>` +
      (d.ok || !d.last_error ? "" : `<div class="metric"><span>last error</span><span class="mono badmark">${esc(d.last_error)}</span></div>`) +
      (pc ? `<div class="metric"><span>camera</span><span class="mono ${pc.state === "up" ? "okmark" : "badmark"}">${esc(cameraText(pc))}</span></div>` : ""));
  }
  $("health-sse").textContent = state.lagged ? `events missed: ${state.lagged}` : "";
}

// ---- recordings ------------------------------------------------------------------------------------
async function loadRecordings() {
  try {
    const r = await api("GET", "/api/recordings");
    $("rec-dir").textContent = r.dir;
    const list = $("recordings");
    list.innerHTML = r.recordings.length
      ? r.recordings.map((x) => {
          const m = x.meta;
          const label = m ? `#${m.track_id} ${m.class} · ${fmt(m.end_s - m.start_s, 1)} s · ${m.frames} frames` : x.name;
          const when = m ? `t=${fmt(m.start_s, 1)} s` : "";
          return `<li><a href="#" data-url="${x.url}" title="${x.name}">${label}</a><span class="mono dim">${when} ${fmt(x.bytes / 1e6, 1)} MB</span></li>`;
        }).join("")
      : '<li class="dim">none yet — clips of followed targets appear here</li>';
  } catch (e) {
    $("rec-dir").textContent = e.message;
  }
}

// ---- wiring ----------------------------------------------------------------------------------------
function connect() {
  const es = new EventSource(url("/api/events"));
  es.onopen = () => { $("conn").textContent = "live"; $("conn").dataset.state = "live"; };
  es.onerror = () => { $("conn").textContent = "reconnecting…"; $("conn").dataset.state = "lost"; };
  es.onmessage = (m) => {
    const e = JSON.parse(m.data);
    switch (e.type) {
      case "omni": onOmni(e); break;
      case "ptz": renderPtz(e); break;
      case "classification": onClassification(e.record); break;
      case "ptz_answer": onPtzAnswer(e); break;
      case "schedule": case "command": case "votes_stopped": onActivity(e); break;
      case "lagged": state.lagged += e.missed; break;
      default: break;
    }
  };
}

function init() {
  $("legend").innerHTML = [...CLASSES, "unknown"].map((k) => `<span><i style="background:${COLORS[k]}"></i>${k}</span>`).join("") +
    '<span><i style="background:transparent;border:1px dashed #3fa7ff"></i>classification region</span>' +
    '<span><i style="background:transparent;border:2px solid #fff;border-radius:50%"></i>PTZ target</span>';
  $("omni-img").src = url("/stream/omni.mjpg");
  $("ptz-img").src = url("/stream/ptz.mjpg");
  $("target-class").addEventListener("change", (ev) => {
    const v = ev.target.value || null;
    command("/api/target", { class: v }, `target class: ${v || "none"}`);
  });
  $("follow").addEventListener("change", (ev) => command("/api/follow", { enabled: ev.target.checked }, `follow ${ev.target.checked ? "on" : "off"}`));
  $("zoom-follow").addEventListener("change", (ev) => command("/api/zoom_follow", { enabled: ev.target.checked }, `zoom while following ${ev.target.checked ? "on" : "off"}`));
  $("home").addEventListener("click", () => command("/api/ptz/home", undefined, "PTZ sent home"));
  $("omni-overlay").addEventListener("click", (ev) => {
    const cv = ev.currentTarget, r = cv.getBoundingClientRect();
    // The canvas is letter-boxed like the image (object-fit: contain).
    const s = Math.min(r.width / cv.width, r.height / cv.height);
    const ox = (r.width - cv.width * s) / 2, oy = (r.height - cv.height * s) / 2;
    const x = (ev.clientX - r.left - ox) / s, y = (ev.clientY - r.top - oy) / s;
    if (x < 0 || y < 0 || x >= cv.width || y >= cv.height) return;
    command("/api/ptz/point", { x, y }, `PTZ pointed at (${x.toFixed(0)}, ${y.toFixed(0)})`);
  });
  $("recordings").addEventListener("click", (ev) => {
    const a = ev.target.closest("a");
    if (!a) return;
    ev.preventDefault();
    const p = $("player");
    p.hidden = false;
    p.muted = true; // no sound track; muted playback is never blocked by autoplay rules
    p.src = url(a.dataset.url);
    p.play().catch(() => {});
  });
  api("GET", "/api/classifications").then((r) => { state.records = r.records; renderLog(); }).catch(() => {});
  const loadCounts = () => api("GET", "/api/counts").then((r) => { state.counts = r.counts; state.history = r.history; renderCounts(); }).catch(() => {});
  loadCounts();
  setInterval(loadCounts, 10000);
  loadRecordings();
  setInterval(loadRecordings, 15000);
  setInterval(renderTracks, 200);
  // The activity so far first, then the live events (so none is listed twice).
  api("GET", "/api/activity").then((r) => r.entries.forEach(onActivity)).catch(() => {}).finally(connect);
}

init();
