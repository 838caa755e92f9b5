// Shared by the live-view tests: start `rgbdflow run ... --view`, read the URL it prints, wait for
// it to end; compare output folders; fail with a message.
"use strict";
const {spawn} = require("node:child_process");
const fs = require("node:fs");
const path = require("node:path");
const net = require("node:net");

function fail(msg) {
  console.error("FAIL: " + msg);
  process.exit(1);
}
function check(cond, msg) {
  if (!cond) fail(msg);
}

// Starts rgbdflow with `args`; resolves `url` when it prints "view: http://...", `done` with
// {code, stderr} when it exits. The run is killed after `timeoutS`.
function startRun(cli, args, {timeoutS = 120, env = process.env} = {}) {
  const proc = spawn(cli, args, {stdio: ["ignore", "pipe", "pipe"], env});
  let stderr = "";
  let urlResolve;
  const url = new Promise((resolve) => (urlResolve = resolve));
  proc.stderr.on("data", (d) => {
    stderr += d.toString();
    const m = /view: (http:\/\/\S+\/) /.exec(stderr);  // the whole URL, not a chunk of it
    if (m) urlResolve(m[1]);
  });
  proc.stdout.on("data", () => {});
  const timer = setTimeout(() => proc.kill("SIGKILL"), timeoutS * 1000);
  const done = new Promise((resolve) =>
    proc.on("exit", (code, signal) => {
      clearTimeout(timer);
      urlResolve(null);
      resolve({code, signal, stderr});
    }));
  return {proc, url, done};
}

// The files of a run that must not depend on the view (the statistics and the plots do not count).
const OUTPUTS = ["fused.tum", "ground_truth.tum", "trajectory.csv", "cameras.dat"];

function compareOutputs(a, b) {
  const names = OUTPUTS.concat(fs.readdirSync(a).filter((f) => /^accuracy_.*\.(md|json)$/.test(f)));
  for (const f of names) {
    const pa = path.join(a, f), pb = path.join(b, f);
    check(fs.existsSync(pa), `${pa} is missing`);
    check(fs.existsSync(pb), `${pb} is missing`);
    check(Buffer.compare(fs.readFileSync(pa), fs.readFileSync(pb)) === 0,
          `${f} differs between ${a} and ${b} (the view changed an output)`);
  }
  return names;
}

// A TCP port free on 127.0.0.1 now (for a test that restarts a run on the same port).
function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.listen(0, "127.0.0.1", () => {
      const {port} = s.address();
      s.close(() => resolve(port));
    });
    s.on("error", reject);
  });
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function parseArgs(argv) {
  const a = {};
  for (let i = 2; i < argv.length; i += 2) a[argv[i].replace(/^--/, "")] = argv[i + 1];
  for (const k of ["cli", "source", "out"]) check(a[k], `missing --${k}`);
  return a;
}

module.exports = {fail, check, startRun, compareOutputs, freePort, sleep, parseArgs};
