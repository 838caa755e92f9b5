// The live view's page in a real headless browser (Debian's chromium driven by playwright-core):
// a short simulator run with --view on a fixed free port; the page connects, shows the five
// camera tiles with their colour and depth images, a fused track that grows and a stage table;
// a screenshot is written. Then the run ends and a second run starts on the same port: the page
// says the run ended, reconnects by itself and draws the new run's track.
//   node browser_test.js --cli build/apps/rgbdflow --source . --out DIR [--screenshot FILE]
"use strict";
const {chromium} = require("playwright-core");
const fs = require("node:fs");
const path = require("node:path");
const {check, fail, startRun, freePort, sleep, parseArgs} = require("./helpers");

function findChromium() {
  for (const p of [process.env.CHROMIUM, "/usr/bin/chromium", "/usr/bin/chromium-browser"])
    if (p && fs.existsSync(p)) return p;
  console.error("SKIP: no chromium (apt-get install chromium; scripts/common.sh installs it)");
  process.exit(77);
}

async function main() {
  const a = parseArgs(process.argv);
  fs.rmSync(a.out, {recursive: true, force: true});
  fs.mkdirSync(a.out, {recursive: true});
  const shot = a.screenshot || path.join(a.out, "live-view.png");
  const graph = path.join(a.source, "graphs/five_kinect.json");
  const port = await freePort();
  const args = (out, frames) => ["run", graph, "--frames", String(frames), "--realtime", "-q", "--out", out,
                                  "--set", "trajectory.plots=false", "--view", `127.0.0.1:${port}`];

  const run1 = startRun(a.cli, args(path.join(a.out, "run1"), 240));
  const url = await run1.url;
  if (!url) fail("the run printed no view URL:\n" + (await run1.done).stderr);
  check(url === `http://127.0.0.1:${port}/`, `URL ${url}, expected port ${port}`);

  const browser = await chromium.launch({executablePath: findChromium(), headless: true,
                                         args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]});
  try {
    const page = await browser.newPage({viewport: {width: 1500, height: 1100}});
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(url);
    // Five tiles, each with a decoded colour and depth image.
    await page.waitForFunction(() => {
      const imgs = [...document.querySelectorAll("#tiles .tile img")];
      return imgs.length === 10 && imgs.every((i) => i.complete && i.naturalWidth > 0);
    }, null, {timeout: 20000});
    const n1 = await page.evaluate(() => window.rgbdflowView.fused.length);
    await sleep(2000);
    const n2 = await page.evaluate(() => window.rgbdflowView.fused.length);
    check(n2 - n1 >= 10, `the fused track did not grow: ${n1} then ${n2} points in 2 s`);
    await page.waitForFunction(() => document.querySelectorAll("#stages tbody tr").length >= 10, null, {timeout: 5000});
    const info = await page.evaluate(() => {
      const c = document.getElementById("room");
      const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      let painted = 0, orange = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i + 3] > 0) painted++;
        if (d[i] > 180 && d[i + 1] > 60 && d[i + 1] < 130 && d[i + 2] < 60) orange++;  // the fused track's colour
      }
      const tiles = [...document.querySelectorAll("#tiles .tile .id")].map((e) => e.textContent);
      const rows = [...document.querySelectorAll("#stages tbody tr")].map((r) => r.cells[0].textContent);
      return {painted, orange, tiles, rows, status: document.getElementById("status").textContent,
              images: window.rgbdflowView.images};
    });
    check(info.tiles.join(",") === "k0,k1,k2,k3,k4", `tiles ${info.tiles}`);
    check(info.status === "live", `status '${info.status}'`);
    check(info.painted > 10000, `the room canvas is almost empty (${info.painted} painted pixels)`);
    check(info.orange > 30, `no fused track drawn on the canvas (${info.orange} pixels of its colour)`);
    for (const id of ["sim", "fusion", "depth_k0", "rf_k4"]) check(info.rows.includes(id), `no stage row ${id}`);
    await page.screenshot({path: shot});
    check(fs.statSync(shot).size > 20000, `screenshot ${shot} is suspiciously small`);

    // The run ends; the page says so, then reconnects to the next run on the same port.
    const r1 = await run1.done;
    check(r1.code === 0, `first run exited with ${r1.code}:\n${r1.stderr}`);
    await page.waitForFunction(() => !window.rgbdflowView.connected, null, {timeout: 5000});
    const ended = await page.evaluate(() => document.getElementById("status").textContent);
    check(/ended/.test(ended), `after the run the status is '${ended}'`);
    const session1 = await page.evaluate(() => window.rgbdflowView.sessionId);
    const run2 = startRun(a.cli, args(path.join(a.out, "run2"), 120));
    check(await run2.url, "the second run printed no URL");
    await page.waitForFunction((s) => window.rgbdflowView.connected && window.rgbdflowView.sessionId !== s &&
                                      window.rgbdflowView.fused.length > 10, session1, {timeout: 15000});
    const r2 = await run2.done;
    check(r2.code === 0, `second run exited with ${r2.code}:\n${r2.stderr}`);
    check(errors.length === 0, "errors in the page: " + errors.join("; "));
    console.log(`ok: 5 tiles with images, track ${n1} -> ${n2} points in 2 s, ${info.orange} track pixels, ` +
                `${info.rows.length} stage rows, reconnected to the next run; screenshot ${shot}`);
  } finally {
    await browser.close();
  }
}

main().catch((e) => fail(e.stack || String(e)));
