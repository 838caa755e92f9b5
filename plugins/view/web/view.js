// rgbdflow live view: a Foxglove WebSocket protocol client (subprotocol foxglove.websocket.v1) that
// draws the room from above, the camera tiles and the stage table. Plain JavaScript, no build step.
"use strict";

const SUBPROTOCOL = "foxglove.websocket.v1";
const MAX_TRACK = 20000;
const CHI2_2D_95 = 5.991;  // 95% quantile of chi-square with 2 degrees of freedom

const view = {
  // What the page has received; read by tests (tests/view) and handy in the console.
  connected: false,
  sessionId: null,
  fused: [],       // [x, y] of valid fused estimates
  truth: [],       // [x, y]
  lastFused: null,
  lastTruth: null,
  rig: null,
  estimates: {},   // camera id -> last estimate
  images: {},      // camera id -> {image: n, depth: n}
  stats: null,
  messages: 0,
  ended: false,
};
window.rgbdflowView = view;

const $ = (id) => document.getElementById(id);
const canvas = $("room");
const ctx = canvas.getContext("2d");
let dirty = true;

// --- connection --------------------------------------------------------------------------------

let ws = null;
let channels = new Map();       // channel id -> channel
let subscriptions = new Map();  // subscription id -> topic
let retryTimer = null;

function wsUrl() {
  const q = new URLSearchParams(location.search);
  if (q.get("ws")) return q.get("ws");
  return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/";
}

function setStatus(kind, text) {
  const s = $("status");
  s.className = "status " + kind;
  s.textContent = text;
}

function connect() {
  retryTimer = null;
  setStatus(view.ended ? "ended" : "connecting", view.ended ? "run ended: waiting for the next run…" : "connecting…");
  try {
    ws = new WebSocket(wsUrl(), [SUBPROTOCOL]);
  } catch (e) {
    scheduleReconnect();
    return;
  }
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    view.connected = true;
    setStatus("live", "live");
  };
  ws.onclose = (ev) => {
    view.connected = false;
    if (ev.reason === "run finished") view.ended = true;
    setStatus(view.ended ? "ended" : "connecting",
              view.ended ? "run ended: waiting for the next run…" : "disconnected: reconnecting…");
    channels = new Map();
    subscriptions = new Map();
    scheduleReconnect();
  };
  ws.onerror = () => {};  // onclose follows
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onJson(JSON.parse(ev.data));
    else onBinary(ev.data);
  };
}

function scheduleReconnect() {
  if (!retryTimer) retryTimer = setTimeout(connect, 1000);
}

function send(obj) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj));
}

function wanted(topic) {
  return topic === "/fused" || topic === "/truth" || topic === "/rig" || topic === "/stats" ||
         /^\/cameras\/[^/]+\/(estimate|image|depth)$/.test(topic);
}

function onJson(msg) {
  switch (msg.op) {
    case "serverInfo":
      if (view.sessionId !== msg.sessionId) resetRun(msg.sessionId);
      view.ended = false;
      setImageFps();
      break;
    case "advertise": {
      const subs = [];
      for (const ch of msg.channels) {
        channels.set(ch.id, ch);
        if (wanted(ch.topic)) {
          const id = subscriptions.size + 1;
          subscriptions.set(id, ch.topic);
          subs.push({id, channelId: ch.id});
        }
      }
      if (subs.length) send({op: "subscribe", subscriptions: subs});
      break;
    }
    case "status":
      if (msg.message === "run finished") view.ended = true;
      break;
    default:
      break;
  }
}

function onBinary(buf) {
  const dv = new DataView(buf);
  if (dv.byteLength < 13 || dv.getUint8(0) !== 0x01) return;  // only Message Data
  const topic = subscriptions.get(dv.getUint32(1, true));
  if (!topic) return;
  const msg = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 13)));
  view.messages++;
  onMessage(topic, msg);
}

function setImageFps() {
  send({op: "setParameters", parameters: [{name: "image_fps", value: Number($("fps").value)}], id: "fps"});
}
$("fps").addEventListener("change", setImageFps);

function resetRun(sessionId) {
  view.sessionId = sessionId;
  view.fused = [];
  view.truth = [];
  view.lastFused = null;
  view.lastTruth = null;
  view.estimates = {};
  view.images = {};
  view.stats = null;
  dirty = true;
}

// --- messages ----------------------------------------------------------------------------------

function onMessage(topic, m) {
  if (topic === "/fused") {
    if (m.valid) {
      const p = m.pose.position;
      if (view.fused.length >= MAX_TRACK) view.fused.splice(0, view.fused.length - MAX_TRACK + 1);
      view.fused.push([p.x, p.y]);
      view.lastFused = m;
    }
    $("track-info").textContent = `${view.fused.length} fused points · ${m.status}` +
        (m.status === "coasting" ? ` ${m.coast_s.toFixed(2)} s` : "");
    dirty = true;
  } else if (topic === "/truth") {
    if (m.valid) {
      const p = m.pose.position;
      if (view.truth.length >= MAX_TRACK) view.truth.splice(0, view.truth.length - MAX_TRACK + 1);
      view.truth.push([p.x, p.y]);
      view.lastTruth = m;
      dirty = true;
    }
  } else if (topic === "/rig") {
    view.rig = m;
    buildTiles();
    dirty = true;
  } else if (topic === "/stats") {
    view.stats = m;
    renderStats();
  } else {
    const [, , cam, kind] = topic.split("/");
    if (kind === "estimate") {
      view.estimates[cam] = m;
      updateTileHead(cam);
      dirty = true;
    } else {
      const img = document.querySelector(`#tile-${cssId(cam)} img.${kind}`);
      if (img) img.src = "data:image/jpeg;base64," + m.data;
      view.images[cam] = view.images[cam] || {image: 0, depth: 0};
      view.images[cam][kind]++;
    }
  }
}

// --- camera tiles ------------------------------------------------------------------------------

function cssId(s) { return String(s).replace(/[^A-Za-z0-9_-]/g, "_"); }

function buildTiles() {
  const tiles = $("tiles");
  tiles.textContent = "";
  for (const c of view.rig.cameras) {
    const t = document.createElement("div");
    t.className = "tile";
    t.id = "tile-" + cssId(c.id);
    t.innerHTML = `<div class="head"><span class="id"></span><span class="state"></span></div>
      <div class="imgs"><img class="image" alt="colour"><img class="depth" alt="depth"></div>`;
    t.querySelector(".id").textContent = c.id;
    tiles.appendChild(t);
  }
}

function updateTileHead(cam) {
  const t = document.getElementById("tile-" + cssId(cam));
  if (!t) return;
  const e = view.estimates[cam];
  const s = t.querySelector(".state");
  const state = !e.valid ? "lost" : e.measured ? "measured" : "predicted";
  s.className = "state " + state;
  s.textContent = `${e.markers_found}/3 markers · ${state}` + (e.valid ? ` · ${e.distance.toFixed(2)} m` : "");
}

// --- stage table -------------------------------------------------------------------------------

function renderStats() {
  const s = view.stats;
  $("summary").textContent = `tick ${s.ticks} · ${s.rate_hz.toFixed(1)} ticks/s · tick p50 ` +
      `${s.tick_latency_p50_ms.toFixed(1)} ms, p99 ${s.tick_latency_p99_ms.toFixed(1)} ms`;
  const body = document.querySelector("#stages tbody");
  const worst = Math.max(...s.nodes.map((n) => n.p99_ms));
  const rows = [];
  for (const n of s.nodes) {
    const tr = document.createElement("tr");
    if (n.p99_ms === worst && worst > 0) tr.className = "slow";
    for (const v of [n.id, n.stage, n.rate_hz.toFixed(1), n.p50_ms.toFixed(2), n.p99_ms.toFixed(2), n.drops,
                     n.skipped, n.count]) {
      const td = document.createElement("td");
      td.textContent = v;
      tr.appendChild(td);
    }
    rows.push(tr);
  }
  body.replaceChildren(...rows);
}

// --- the room from above -----------------------------------------------------------------------

function bounds() {
  let x0 = 0, y0 = 0, x1 = 4, y1 = 4;
  if (view.rig) {
    x1 = view.rig.room_size.x;
    y1 = view.rig.room_size.y;
    for (const c of view.rig.cameras) {
      const p = c.pose.position;
      x0 = Math.min(x0, p.x); y0 = Math.min(y0, p.y);
      x1 = Math.max(x1, p.x); y1 = Math.max(y1, p.y);
    }
  }
  const m = 0.3;
  return {x0: x0 - m, y0: y0 - m, x1: x1 + m, y1: y1 + m};
}

// Where the ray from the camera through an image corner meets the floor (capped at 6 m).
function floorPoint(c, sx, sy) {
  const th = Math.tan((c.fov_h_deg * Math.PI / 180) / 2), tv = Math.tan((c.fov_v_deg * Math.PI / 180) / 2);
  const d = {
    x: c.forward.x + sx * th * c.right.x + sy * tv * c.down.x,
    y: c.forward.y + sx * th * c.right.y + sy * tv * c.down.y,
    z: c.forward.z + sx * th * c.right.z + sy * tv * c.down.z,
  };
  const p = c.pose.position;
  const n = Math.hypot(d.x, d.y, d.z);
  let t = 6 / n;
  if (d.z < 0) t = Math.min(t, -p.z / d.z);
  return [p.x + t * d.x, p.y + t * d.y];
}

function draw() {
  requestAnimationFrame(draw);
  if (!dirty) return;
  dirty = false;
  const W = canvas.width, H = canvas.height;
  const b = bounds();
  const s = Math.min(W / (b.x1 - b.x0), H / (b.y1 - b.y0));
  const ox = (W - s * (b.x1 - b.x0)) / 2, oy = (H - s * (b.y1 - b.y0)) / 2;
  const X = (x) => ox + (x - b.x0) * s;
  const Y = (y) => H - oy - (y - b.y0) * s;  // y up
  ctx.clearRect(0, 0, W, H);
  // Room and a 1 m grid.
  ctx.strokeStyle = "#e3e6eb";
  ctx.lineWidth = 1;
  for (let g = Math.ceil(b.x0); g <= b.x1; g++) { ctx.beginPath(); ctx.moveTo(X(g), Y(b.y0)); ctx.lineTo(X(g), Y(b.y1)); ctx.stroke(); }
  for (let g = Math.ceil(b.y0); g <= b.y1; g++) { ctx.beginPath(); ctx.moveTo(X(b.x0), Y(g)); ctx.lineTo(X(b.x1), Y(g)); ctx.stroke(); }
  if (view.rig) {
    ctx.strokeStyle = "#9aa3b2";
    ctx.lineWidth = 2;
    ctx.strokeRect(X(0), Y(view.rig.room_size.y), view.rig.room_size.x * s, view.rig.room_size.y * s);
    // Cameras: the floor area each one sees, and the camera itself.
    for (const c of view.rig.cameras) {
      const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([sx, sy]) => floorPoint(c, sx, sy));
      ctx.beginPath();
      corners.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
      ctx.closePath();
      const e = view.estimates[c.id];
      ctx.fillStyle = e && e.measured ? "rgba(27,127,59,0.10)" : "rgba(74,85,104,0.07)";
      ctx.fill();
      ctx.strokeStyle = "rgba(74,85,104,0.35)";
      ctx.lineWidth = 1;
      ctx.stroke();
      const p = c.pose.position;
      ctx.beginPath();
      ctx.moveTo(X(p.x), Y(p.y));
      const f = Math.hypot(c.forward.x, c.forward.y) || 1;
      ctx.lineTo(X(p.x + 0.35 * c.forward.x / f), Y(p.y + 0.35 * c.forward.y / f));
      ctx.strokeStyle = "#4a5568";
      ctx.lineWidth = 2;
      ctx.stroke();
      ctx.fillStyle = "#4a5568";
      ctx.fillRect(X(p.x) - 6, Y(p.y) - 6, 12, 12);
      ctx.font = "12px system-ui, sans-serif";
      ctx.fillText(c.id, X(p.x) + 9, Y(p.y) - 8);
    }
  }
  // Ground truth, then the fused track.
  const line = (pts, colour, width) => {
    if (pts.length < 2) return;
    ctx.beginPath();
    ctx.moveTo(X(pts[0][0]), Y(pts[0][1]));
    for (let i = 1; i < pts.length; i++) ctx.lineTo(X(pts[i][0]), Y(pts[i][1]));
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.stroke();
  };
  line(view.truth, "#1b9e77", 3);
  line(view.fused, "#d95f02", 1.5);
  // Each camera's own estimate (world frame).
  for (const [id, e] of Object.entries(view.estimates)) {
    if (!e.valid) continue;
    ctx.fillStyle = e.measured ? "rgba(55,126,184,0.9)" : "rgba(55,126,184,0.35)";
    ctx.beginPath();
    ctx.arc(X(e.position.x), Y(e.position.y), 3, 0, 2 * Math.PI);
    ctx.fill();
  }
  const f = view.lastFused;
  if (f) {
    const p = f.pose.position;
    ctx.fillStyle = "#d95f02";
    ctx.beginPath();
    ctx.arc(X(p.x), Y(p.y), 5, 0, 2 * Math.PI);
    ctx.fill();
    drawEllipse(X(p.x), Y(p.y), f.position_covariance, s, "#d95f02");
    drawInset(f);
  }
}

// The 95% ellipse of the x-y block of a row-major 3x3 covariance, at scale s px/m.
function drawEllipse(cx, cy, P, s, colour) {
  const a = P[0], b = P[1], c = P[4];
  const mid = (a + c) / 2, r = Math.sqrt(((a - c) / 2) ** 2 + b * b);
  const l1 = Math.max(mid + r, 0), l2 = Math.max(mid - r, 0);
  const angle = 0.5 * Math.atan2(2 * b, a - c);
  ctx.beginPath();
  ctx.ellipse(cx, cy, Math.sqrt(CHI2_2D_95 * l1) * s, Math.sqrt(CHI2_2D_95 * l2) * s, -angle, 0, 2 * Math.PI);
  ctx.strokeStyle = colour;
  ctx.lineWidth = 1.5;
  ctx.stroke();
}

// A magnified corner (+-5 cm around the fused point): the ellipse, the recent track and the truth.
function drawInset(f) {
  const size = 150, half = 0.05, x0 = canvas.width - size - 8, y0 = 8;
  const s = size / (2 * half);
  const p = f.pose.position;
  const X = (x) => x0 + size / 2 + (x - p.x) * s;
  const Y = (y) => y0 + size / 2 - (y - p.y) * s;
  ctx.save();
  ctx.fillStyle = "rgba(255,255,255,0.94)";
  ctx.fillRect(x0, y0, size, size);
  ctx.strokeStyle = "#9aa3b2";
  ctx.strokeRect(x0, y0, size, size);
  ctx.beginPath();
  ctx.rect(x0, y0, size, size);
  ctx.clip();
  const tail = (pts, colour) => {
    const from = Math.max(0, pts.length - 60);
    ctx.beginPath();
    for (let i = from; i < pts.length; i++) (i === from ? ctx.moveTo : ctx.lineTo).call(ctx, X(pts[i][0]), Y(pts[i][1]));
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.stroke();
  };
  tail(view.truth, "#1b9e77");
  tail(view.fused, "#d95f02");
  drawEllipse(X(p.x), Y(p.y), f.position_covariance, s, "#d95f02");
  if (view.lastTruth) {
    ctx.fillStyle = "#1b9e77";
    ctx.beginPath();
    ctx.arc(X(view.lastTruth.pose.position.x), Y(view.lastTruth.pose.position.y), 3, 0, 2 * Math.PI);
    ctx.fill();
  }
  ctx.restore();
  ctx.fillStyle = "#6b7280";
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillText("10 cm x 10 cm around the fused point", x0 - 2, y0 + size + 14);
}

requestAnimationFrame(draw);
connect();
