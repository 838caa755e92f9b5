// The live view under bad input, while a simulator run goes on: garbage text, a binary frame, an
// oversized frame, an unknown subscription, a WebSocket without the Foxglove subprotocol, 20
// clients connecting and leaving in a loop, and a client that subscribes to every image at 30 fps
// and never reads. The server closes what is bad (and only that), and the run completes with
// outputs byte-identical to the same run without --view.
//   node bad_input_test.js --cli build/apps/rgbdflow --source . --out DIR
"use strict";
const WebSocket = require("ws");
const http = require("node:http");
const fs = require("node:fs");
const path = require("node:path");
const {check, fail, startRun, compareOutputs, sleep, parseArgs} = require("./helpers");

const SUB = "foxglove.websocket.v1";
const FRAMES = 300;

// Opens a Foxglove connection; resolves with {ws, channels, next(): the next JSON message, closed}.
function open(url) {
  return new Promise((resolve, reject) => {
    const ws = new WebSocket(url, [SUB]);
    const queue = [], waiters = [];
    const channels = new Map();
    let binaries = 0;
    const closed = new Promise((r) => ws.on("close", (code, reason) => r({code, reason: reason.toString()})));
    ws.on("message", (data, isBinary) => {
      if (process.env.VIEW_TEST_DEBUG) console.error(Date.now() % 100000, isBinary ? "binary" : String(data).slice(0, 80));
      if (isBinary) {
        binaries++;
        return;
      }
      const m = JSON.parse(data.toString());
      if (m.op === "advertise") for (const c of m.channels) channels.set(c.topic, c.id);
      if (waiters.length) waiters.shift()(m);
      else queue.push(m);
    });
    const c = {ws, channels, closed, binaries: () => binaries,
               next: () => new Promise((r) => (queue.length ? r(queue.shift()) : waiters.push(r)))};
    ws.on("open", async () => {
      check(ws.protocol === SUB, `negotiated subprotocol '${ws.protocol}'`);
      const info = await c.next();
      check(info.op === "serverInfo", "first message is not serverInfo");
      const adv = await c.next();
      check(adv.op === "advertise", "second message is not advertise");
      resolve(c);
    });
    ws.on("error", reject);
  });
}

// `p`, or a failure naming `what` when it has not settled within `ms`.
function within(p, ms, what) {
  let timer;
  const timeout = new Promise((_, reject) => (timer = setTimeout(() => reject(new Error(`${what}: nothing within ${ms} ms`)), ms)));
  return Promise.race([p, timeout]).finally(() => clearTimeout(timer));
}

async function main() {
  const a = parseArgs(process.argv);
  fs.rmSync(a.out, {recursive: true, force: true});
  const graph = path.join(a.source, "graphs/five_kinect.json");
  const common = ["run", graph, "--frames", String(FRAMES), "--realtime", "-q", "--set", "trajectory.plots=false"];
  const outView = path.join(a.out, "with_view"), outPlain = path.join(a.out, "without_view");
  const run = startRun(a.cli, [...common, "--out", outView, "--view", ":0"]);
  const url = await run.url;
  if (!url) fail("no view URL:\n" + (await run.done).stderr);
  const ws = url.replace(/^http/, "ws");

  // A client that never reads: every channel, images at 30 fps, then its socket is paused.
  const stuck = await open(ws);
  stuck.ws.send(JSON.stringify({op: "setParameters", parameters: [{name: "image_fps", value: 30}]}));
  stuck.ws.send(JSON.stringify({op: "subscribe",
                                subscriptions: [...stuck.channels.values()].map((id) => ({id, channelId: id}))}));
  await sleep(200);
  stuck.ws._socket.pause();

  // Garbage text: a status error, then a close with policy error (1008).
  let c = await open(ws);
  c.ws.send("this is not json {");
  let m = await within(c.next(), 10000, "garbage");
  check(m.op === "status" && m.level === 2, "no error status for garbage: " + JSON.stringify(m));
  let cl = await within(c.closed, 10000, "close after garbage");
  check(cl.code === 1008, `garbage closed with ${cl.code}, expected 1008`);

  // JSON without an op.
  c = await open(ws);
  c.ws.send(JSON.stringify([1, 2, 3]));
  cl = await within(c.closed, 10000, "close after a JSON array");
  check(cl.code === 1008, `a JSON array closed with ${cl.code}`);

  // A binary frame (no clientPublish).
  c = await open(ws);
  c.ws.send(Buffer.from([1, 0, 0, 0, 0, 42]));
  cl = await within(c.closed, 10000, "close after a binary frame");
  check(cl.code === 1008, `a binary frame closed with ${cl.code}`);

  // A frame over 64 KiB: closed as too big (1009).
  c = await open(ws);
  c.ws.send(JSON.stringify({op: "subscribe", subscriptions: [], pad: "x".repeat(100000)}));
  cl = await within(c.closed, 10000, "close after an oversized frame");
  check(cl.code === 1009, `an oversized frame closed with ${cl.code}, expected 1009`);

  // Unknown channel, bad subscription, unknown op, bad parameter: error statuses, the connection stays and works.
  c = await open(ws);
  c.ws.send(JSON.stringify({op: "subscribe", subscriptions: [{id: 1, channelId: 99999}]}));
  m = await within(c.next(), 10000, "unknown channel");
  check(m.op === "status" && m.level === 2 && /unknown channel 99999/.test(m.message), JSON.stringify(m));
  c.ws.send(JSON.stringify({op: "subscribe", subscriptions: [{id: -1, channelId: "x"}]}));
  m = await within(c.next(), 10000, "malformed subscription");
  check(m.op === "status" && m.level === 2, JSON.stringify(m));
  c.ws.send(JSON.stringify({op: "frobnicate"}));
  m = await within(c.next(), 10000, "unknown op");
  check(m.op === "status" && m.level === 2 && /unsupported op/.test(m.message), JSON.stringify(m));
  c.ws.send(JSON.stringify({op: "setParameters", parameters: [{name: "image_fps", value: 1e9}], id: "p"}));
  m = await within(c.next(), 10000, "bad parameter");
  check(m.op === "status" && m.level === 2, JSON.stringify(m));
  m = await within(c.next(), 10000, "parameter values");
  check(m.op === "parameterValues" && m.id === "p" && m.parameters[0].value === 5, JSON.stringify(m));
  // A rate so low that 1e9 / image_fps overflows an int64 interval: refused, the rate kept.
  c.ws.send(JSON.stringify({op: "setParameters", parameters: [{name: "image_fps", value: 1e-12}], id: "q"}));
  m = await within(c.next(), 10000, "too low a rate");
  check(m.op === "status" && m.level === 2 && /image_fps must be a number in \[0.0166/.test(m.message), JSON.stringify(m));
  m = await within(c.next(), 10000, "parameter values after a too low rate");
  check(m.op === "parameterValues" && m.id === "q" && m.parameters[0].value === 5, JSON.stringify(m));
  c.ws.send(JSON.stringify({op: "subscribe", subscriptions: [{id: 7, channelId: c.channels.get("/fused")}]}));
  c.ws.send(JSON.stringify({op: "subscribe", subscriptions: [{id: 7, channelId: c.channels.get("/stats")}]}));
  m = await within(c.next(), 10000, "reused subscription id");
  check(m.op === "status" && /already in use/.test(m.message), JSON.stringify(m));
  await sleep(500);
  check(c.binaries() > 5, `the connection that had errors received ${c.binaries()} messages on /fused`);
  c.ws.close();

  // A WebSocket without the Foxglove subprotocol: HTTP 400.
  const status = await new Promise((resolve) => {
    const w = new WebSocket(ws);
    w.on("unexpected-response", (req, res) => resolve(res.statusCode));
    w.on("open", () => resolve("opened"));
    w.on("error", () => {});
  });
  check(status === 400, `a WebSocket without the subprotocol got ${status}, expected HTTP 400`);
  // Not a WebSocket, not a file: 404; the page itself: 200.
  const get = (p) => new Promise((r) => http.get(url + p, (res) => { res.resume(); r(res.statusCode); }));
  check(await get("no-such-file") === 404, "an unknown path is not 404");
  check(await get("") === 200 && await get("view.js") === 200, "the page is not served");

  // 20 clients connecting and leaving, 5 rounds.
  for (let round = 0; round < 5; round++) {
    const clients = await Promise.all(Array.from({length: 20}, () => open(ws)));
    for (const k of clients)
      k.ws.send(JSON.stringify({op: "subscribe", subscriptions: [...k.channels.values()].map((id) => ({id, channelId: id}))}));
    await sleep(150);
    clients.forEach((k, i) => (i % 2 ? k.ws.close() : k.ws.terminate()));
  }

  const result = await run.done;
  check(result.code === 0, `the run exited with ${result.code} ${result.signal || ""}:\n${result.stderr}`);
  stuck.ws._socket.resume();  // it reads again: what the server left in its socket, then the end
  const stuckClose = await within(stuck.closed, 15000, "the stuck client's close");
  const plain = await startRun(a.cli, [...common, "--out", outPlain]).done;
  check(plain.code === 0, `the run without --view exited with ${plain.code}`);
  const files = compareOutputs(outView, outPlain);
  const stats = JSON.parse(fs.readFileSync(path.join(outView, "stats.json"), "utf8"));
  check(stats.ticks === FRAMES, `the run with --view completed ${stats.ticks} ticks of ${FRAMES}`);
  console.log(`ok: bad frames closed (1008, 1009), errors reported without closing, HTTP 400/404, 100 clients ` +
              `came and went, the stuck client was closed (${stuckClose.code}); ${FRAMES} ticks and ` +
              `${files.length} output files identical to the run without --view`);
}

main().catch((e) => fail(e.stack || String(e)));
