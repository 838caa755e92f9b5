// The live view's Foxglove WebSocket stream, read by an independent client (@foxglove/ws-protocol
// over ws): a short simulator run with --view; the client subscribes to /fused, /fused/pose, /rig
// and /stats and checks that every fused value received equals the one the run wrote to
// trajectory.csv and fused.tum, that the rig and the stage statistics arrive, and that the run's
// outputs are byte-identical to the same run without --view.
//   node protocol_test.js --cli build/apps/rgbdflow --source . --out DIR
"use strict";
const {FoxgloveClient} = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const fs = require("node:fs");
const path = require("node:path");
const {check, fail, startRun, compareOutputs, parseArgs} = require("./helpers");

const FRAMES = 150;

async function main() {
  const a = parseArgs(process.argv);
  const graph = path.join(a.source, "graphs/five_kinect.json");
  const outView = path.join(a.out, "with_view"), outPlain = path.join(a.out, "without_view");
  fs.rmSync(a.out, {recursive: true, force: true});
  const common = ["run", graph, "--frames", String(FRAMES), "--realtime", "-q", "--set", "trajectory.plots=false"];

  const run = startRun(a.cli, [...common, "--out", outView, "--view", "127.0.0.1:0"]);
  const url = await run.url;
  if (!url) fail("the run printed no view URL:\n" + (await run.done).stderr);
  const wsUrl = url.replace(/^http/, "ws");

  const received = {fused: [], pose: [], rig: null, stats: []};
  const ws = new WebSocket(wsUrl, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ws});
  const topics = new Map();  // subscription id -> topic
  let serverInfo = null;
  const statuses = [];
  client.on("serverInfo", (i) => (serverInfo = i));
  client.on("status", (s) => statuses.push(s));
  client.on("error", (e) => console.error("client error:", e && e.message));
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      check(ch.encoding === "json", `channel ${ch.topic} has encoding ${ch.encoding}`);
      JSON.parse(ch.schema);  // every schema is JSON Schema text
      if (["/fused", "/fused/pose", "/rig", "/stats"].includes(ch.topic)) topics.set(client.subscribe(ch.id), ch.topic);
    }
  });
  const decoder = new TextDecoder();
  client.on("message", ({subscriptionId, timestamp, data}) => {
    const topic = topics.get(subscriptionId);
    const m = JSON.parse(decoder.decode(data));
    if (topic === "/fused") received.fused.push(m);
    else if (topic === "/fused/pose") received.pose.push({timestamp, m});
    else if (topic === "/rig") received.rig = m;
    else if (topic === "/stats") received.stats.push(m);
  });
  const closed = new Promise((resolve) => client.on("close", (ev) => resolve(ev)));
  const result = await run.done;
  check(result.code === 0, `rgbdflow run --view exited with ${result.code} ${result.signal || ""}:\n${result.stderr}`);
  const closeEvent = await Promise.race([closed, new Promise((r) => setTimeout(() => r(null), 3000))]);
  check(closeEvent, "the server did not close the connection when the run ended");
  check(closeEvent.code === 1001, `close code ${closeEvent.code} (${closeEvent.reason}), expected 1001 (going away: run finished)`);

  check(serverInfo && serverInfo.name.startsWith("rgbdflow"), "no serverInfo");
  check(statuses.every((s) => s.level < 2), "error statuses: " + JSON.stringify(statuses));

  // Fused values against trajectory.csv (%.9f positions, %.9g covariance).
  const rows = new Map();
  const lines = fs.readFileSync(path.join(outView, "trajectory.csv"), "utf8").trim().split("\n");
  const head = lines[0].split(",");
  const col = (n) => head.indexOf(n);
  for (const l of lines.slice(1)) {
    const v = l.split(",");
    rows.set(Number(v[col("tick")]), v);
  }
  check(rows.size === FRAMES, `trajectory.csv has ${rows.size} rows, expected ${FRAMES}`);
  check(received.fused.length >= FRAMES / 2,
        `received ${received.fused.length} fused messages of ${FRAMES} ticks (the client connected late?)`);
  let compared = 0, valid = 0;
  let prevTick = -1;
  for (const m of received.fused) {
    check(m.tick > prevTick, `fused ticks out of order: ${m.tick} after ${prevTick}`);
    prevTick = m.tick;
    const r = rows.get(m.tick);
    check(r, `tick ${m.tick} is not in trajectory.csv`);
    check(Math.abs(Number(r[col("stamp")]) - m.stamp) < 1e-9, `tick ${m.tick}: stamp ${m.stamp} vs ${r[col("stamp")]}`);
    check((r[col("fused_valid")] === "1") === m.valid, `tick ${m.tick}: valid differs`);
    check(r[col("status")] === m.status, `tick ${m.tick}: status ${m.status} vs ${r[col("status")]}`);
    if (!m.valid) continue;
    valid++;
    const p = m.pose.position;
    for (const [k, x] of [["fused_x", p.x], ["fused_y", p.y], ["fused_z", p.z]])
      check(Math.abs(Number(r[col(k)]) - x) <= 5e-10, `tick ${m.tick}: ${k} ${x} vs ${r[col(k)]} in trajectory.csv`);
    const P = m.position_covariance;
    const pairs = [["p_xx", P[0]], ["p_xy", P[1]], ["p_xz", P[2]], ["p_yy", P[4]], ["p_yz", P[5]], ["p_zz", P[8]]];
    for (const [k, x] of pairs) {
      const want = Number(r[col(k)]);
      check(Math.abs(want - x) <= 1e-8 * Math.abs(want) + 1e-300, `tick ${m.tick}: ${k} ${x} vs ${want}`);
    }
    check(Math.abs(P[1] - P[3]) < 1e-15 && Math.abs(P[2] - P[6]) < 1e-15, `tick ${m.tick}: covariance not symmetric`);
    compared++;
  }
  check(valid > FRAMES / 3, `only ${valid} valid fused estimates received`);
  // The received ticks are consecutive: a fast client loses nothing.
  const ticks = received.fused.map((m) => m.tick);
  const span = ticks[ticks.length - 1] - ticks[0] + 1;
  check(ticks.length >= 0.9 * span, `received ${ticks.length} of the ${span} ticks between the first and the last`);

  // /fused/pose (foxglove.PoseInFrame) against fused.tum (t x y z qx qy qz qw, %.9f).
  const tum = new Map();
  for (const l of fs.readFileSync(path.join(outView, "fused.tum"), "utf8").trim().split("\n")) {
    const v = l.split(" ").map(Number);
    tum.set(Math.round(v[0] * 1e6), v);
  }
  check(received.pose.length === valid, `${received.pose.length} poses on /fused/pose, ${valid} valid on /fused`);
  for (const {timestamp, m} of received.pose) {
    const t = m.timestamp.sec + m.timestamp.nsec * 1e-9;
    check(Math.abs(Number(timestamp) * 1e-9 - t) < 1e-6, "message timestamp and pose timestamp differ");
    const v = tum.get(Math.round(t * 1e6));
    check(v, `no fused.tum line at t=${t}`);
    const got = [m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x, m.pose.orientation.y,
                 m.pose.orientation.z, m.pose.orientation.w];
    got.forEach((x, i) => check(Math.abs(v[i + 1] - x) <= 5e-10, `t=${t}: value ${i} ${x} vs ${v[i + 1]} in fused.tum`));
  }

  // The rig and the statistics.
  check(received.rig && received.rig.cameras.length === 5, "no /rig with 5 cameras");
  const cams = fs.readFileSync(path.join(outView, "cameras.dat"), "utf8").trim().split("\n").slice(1);
  cams.forEach((l, i) => {
    const [x, y, z, id] = l.split(",");
    const c = received.rig.cameras[i];
    check(c.id === id && Math.abs(c.pose.position.x - x) < 1e-6 && Math.abs(c.pose.position.y - y) < 1e-6 &&
          Math.abs(c.pose.position.z - z) < 1e-6, `rig camera ${i} differs from cameras.dat`);
  });
  check(received.stats.length >= 3, `only ${received.stats.length} /stats messages`);
  const last = received.stats[received.stats.length - 1];
  const ids = last.nodes.map((n) => n.id);
  for (const id of ["sim", "fusion", "depth_k0", "markers_k4", "rf_k2", "trajectory"])
    check(ids.includes(id), `/stats has no node ${id}`);
  check(last.ticks > 0 && last.nodes.find((n) => n.id === "fusion").count > 0, "/stats counts nothing");
  check(last.nodes.some((n) => n.rate_hz > 10), "/stats has no stage running above 10 Hz");

  // The same run without the view: identical outputs.
  const plain = await startRun(a.cli, [...common, "--out", outPlain]).done;
  check(plain.code === 0, `rgbdflow run exited with ${plain.code}:\n${plain.stderr}`);
  const files = compareOutputs(outView, outPlain);
  console.log(`ok: ${compared} fused values equal trajectory.csv, ${received.pose.length} poses equal fused.tum, ` +
              `${received.stats.length} stats messages; ${files.length} output files identical with and without --view`);
}

main().catch((e) => fail(e.stack || String(e)));
