// The operator's console in a real browser (docs/run.md, "Console"): Debian's chromium, driven by
// playwright-core, against `sparsecap run --http` fed by the IS-900 emulator (sim-is900 on a
// pseudo-terminal), as a crew would use it. Checks: the page loads; the skeleton canvas changes
// between frames; five sensor rows are live; Calibrate takes the daemon through a countdown to a
// new calibration; a take is started, stopped and downloaded, and the download is the take on
// disk; a control action by GET and a path out of the take folder are refused. Then the
// evaluation report (sparsecap-tool eval --report) from its file: tables, the error plot, the
// views of the truth and each method changing as it plays. Saves a screenshot of each.
// Usage: node console_test.js SPARSECAP SPARSECAP_TOOL WORK_DIR SCREENSHOT.png
// Exits 77 (skipped) when chromium or playwright-core is missing.
"use strict";
const fs = require("fs");
const path = require("path");
const {spawn, execFileSync} = require("child_process");
const {launch} = require("./browser.js");

const [sparsecap, tool, workArg, screenshot] = process.argv.slice(2);
if (!screenshot) {
  console.error("usage: node console_test.js SPARSECAP SPARSECAP_TOOL WORK_DIR SCREENSHOT.png");
  process.exit(2);
}
const started = Date.now();
const work = fs.mkdtempSync(path.join(workArg, "console-"));
const children = [];
function fail(message) {
  console.error("console_test: FAILED: " + message);
  cleanup();
  process.exit(1);
}
function cleanup() {
  for (const c of children) if (c.exitCode === null) c.kill("SIGTERM");
}
process.on("exit", cleanup);
const sleep = ms => new Promise(r => setTimeout(r, ms));
async function until(what, f, timeoutMs) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) fail(`timed out waiting for ${what}`);
    await sleep(100);
  }
}

function startDaemon(name, extra) {
  const link = path.join(work, name + "-is900");
  const takes = path.join(work, name + "-takes") + "/";
  // The emulator loops a short clip after a 3 s T-pose: a hold every 7 s for the Calibrate button.
  const sim = spawn(tool, ["sim-is900", "--clip", path.join(work, "play.bvh"), "--link", link, "--seed", "11", "--tpose-hold", "3"],
                    {stdio: ["ignore", "ignore", "ignore"]});
  children.push(sim);
  const run = spawn(sparsecap, ["run", "--db", path.join(work, "db.blob"), "--port", link, "--record", takes, "--http", "127.0.0.1:0",
                                "--no-mlock", "--status", "off", "--control", "off", "--calibration-countdown", "1", ...extra],
                    {stdio: ["ignore", "pipe", "pipe"]});
  children.push(run);
  let log = "";
  run.stdout.on("data", d => { log += d; });
  run.stderr.on("data", d => { log += d; });
  return {run, takes, log: () => log};
}

(async () => {
  // Motion the project makes itself: a database clip and a short played one.
  execFileSync(tool, ["synth-clip", "-o", path.join(work, "db.bvh"), "--seconds", "60", "--seed", "1"]);
  execFileSync(tool, ["synth-clip", "-o", path.join(work, "play.bvh"), "--seconds", "4", "--seed", "2"]);
  execFileSync(tool, ["bake", "-o", path.join(work, "db.blob"), "--tpose", "--fps", "60", "--units", "cm", path.join(work, "db.bvh")],
               {stdio: "ignore"});
  const prepared = Date.now();

  const daemon = startDaemon("main", []);
  const url = (await until("the console's address", () => (daemon.log().match(/console on (http:\/\/\S+)/) || [])[1], 20000));
  const browser = await launch();
  if (browser.missing) {
    console.log("console_test: skipped: " + browser.missing);
    process.exit(77);
  }
  const page = browser.page;
  page.on("pageerror", e => fail("page error: " + e.message));
  await page.goto(url);

  // Five sensor rows, every one tracked, with a rate.
  await until("five live sensor rows", () => page.evaluate(() => {
    const rows = [...document.querySelectorAll("#sensors tbody tr")];
    return rows.length === 5 && rows.every(r => r.cells[1].textContent === "yes" && parseFloat(r.cells[2].textContent) > 30);
  }), 30000);
  // The first calibration (hands-free, the emulator's hold), then a skeleton that moves.
  await until("the first calibration", () => page.evaluate(() => document.getElementById("cal-state").textContent === "calibrated"), 30000);
  const canvas = () => page.evaluate(() => document.getElementById("skeleton").toDataURL());
  const a = await canvas();
  await sleep(300);
  const b = await canvas();
  if (a === b) fail("the skeleton canvas did not change between frames");
  const seqA = Number(await page.evaluate(() => document.body.dataset.sequence));
  await sleep(500);
  const seqB = Number(await page.evaluate(() => document.body.dataset.sequence));
  const eventHz = (seqB - seqA) / 0.5;
  if (eventHz < 15) fail(`the page drew ${eventHz} snapshots a second`);

  // Calibrate: a countdown, then calibration #2. A request that finds no still T-pose in its
  // wait (the emulator's hold every 7 s came too late, on a loaded machine) fails and keeps #1:
  // then the button is pressed again, up to three times.
  const state = () => page.evaluate(async () => (await (await fetch("/api/state")).json()).calibration);
  let calibrated = false;
  for (let attempt = 0; attempt < 3 && !calibrated; ++attempt) {
    const failures = (await state()).failures;
    await page.click("#calibrate");
    await until("the countdown or the request", () => page.evaluate(() => ["countdown", "requested", "holding"].includes(document.getElementById("cal-state").textContent)), 5000);
    const end = await until("calibration #2 or a failed request", async () => {
      const c = await state();
      return c.number === 2 ? "calibrated" : c.failures > failures ? "failed" : null;
    }, 40000);
    calibrated = end === "calibrated";
    if (!calibrated) console.log("console_test: the calibration request found no hold; pressing Calibrate again");
  }
  if (!calibrated) fail("three calibration requests from the page failed");
  await until("calibration #2 on the page", () => page.evaluate(() => document.getElementById("cal-number").textContent === "#2"), 5000);

  // Takes: stop the running one, start a new one, stop it, download it.
  await until("a take recording", () => page.evaluate(() => document.getElementById("take-state").textContent === "RECORDING"), 10000);
  await page.click("#take-stop");
  await until("the take stopped", () => page.evaluate(() => document.getElementById("take-state").textContent === "not recording"), 5000);
  await page.click("#take-start");
  await until("a new take recording", () => page.evaluate(() => document.getElementById("take-state").textContent === "RECORDING"), 5000);
  const takeName = await page.evaluate(() => document.getElementById("take-name").textContent);
  await sleep(1500);
  await page.screenshot({path: screenshot});  // while recording: skeleton, five sensors live
  await page.click("#take-stop");
  await until("the take stopped again", () => page.evaluate(() => document.getElementById("take-state").textContent === "not recording"), 5000);
  await sleep(800);  // the take is closed by a thread of the daemon
  const link = `#takes a[download="${takeName}"]`;
  await until("the take in the list", async () => (await page.$(link)) !== null, 5000);
  const [download] = await Promise.all([page.waitForEvent("download"), page.click(link)]);
  const downloaded = fs.readFileSync(await download.path());
  const onDisk = fs.readFileSync(path.join(daemon.takes, takeName));
  if (!downloaded.equals(onDisk)) fail(`the download of ${takeName} (${downloaded.length} bytes) is not the take on disk (${onDisk.length} bytes)`);
  if (!/^HIERARCHY/.test(downloaded.toString("latin1", 0, 16)) || !/Frames:\s+\d+/.test(downloaded.toString("latin1"))) fail("the download is not a BVH take");

  // Security from the browser's side: GET on a control action, a path out of the take folder.
  const answers = await page.evaluate(async () => ({
    get: (await fetch("/api/calibrate")).status,
    traversal: (await fetch("/takes/..%2f..%2fetc%2fpasswd")).status,
  }));
  if (answers.get !== 405 || answers.traversal !== 404) fail("control by GET or path traversal not refused: " + JSON.stringify(answers));
  daemon.run.kill("SIGINT");
  await until("the daemon's summary", () => /summary:/.test(daemon.log()), 10000);
  const consoleDone = Date.now();

  // The evaluation report (sparsecap-tool eval --report): one self-contained page with the same
  // renderer. Opened from the file alone: tables, the error plot, the views playing together.
  const reportDir = path.join(work, "report");
  execFileSync(tool, ["eval", path.join(work, "play.bvh"), "--db", path.join(work, "db.blob"), "--methods", "ik,krr", "--sensors", "5",
                      "--report", reportDir], {stdio: "ignore"});
  const reportPage = path.resolve(reportDir, "report.html");
  if (/(src|href)="(https?:)?\/\//.test(fs.readFileSync(reportPage, "utf8"))) fail("the report loads something from the network");
  await page.goto("file://" + reportPage);
  const report = await page.evaluate(() => ({
    rows: document.querySelectorAll("#results tbody tr").length,
    views: document.querySelectorAll("#views canvas").length,
    frame: Number(document.body.dataset.frame),
  }));
  if (report.rows < 4 || report.views !== 3 || report.frame !== 0) fail("the report is incomplete: " + JSON.stringify(report));
  const before = await page.evaluate(() => [...document.querySelectorAll("#views canvas")].map(c => c.toDataURL()));
  await page.click("#play");
  await until("the report's playback", () => page.evaluate(() => Number(document.body.dataset.frame) > 30), 10000);
  await page.click("#play");
  const after = await page.evaluate(() => [...document.querySelectorAll("#views canvas")].map(c => c.toDataURL()));
  if (before.some((b, i) => b === after[i])) fail("a view of the report did not change while playing");
  const reportShot = path.join(path.dirname(screenshot), "report.png");
  await page.screenshot({path: reportShot, fullPage: true});
  await browser.close();
  const total = (Date.now() - started) / 1000;
  console.log(`console_test: ok: ${url}, ${eventHz.toFixed(0)} snapshots/s drawn, take ${takeName} (${onDisk.length} bytes) downloaded equal, ` +
              `screenshots ${screenshot} and ${reportShot}; ${((prepared - started) / 1000).toFixed(1)} s preparing, ` +
              `${((consoleDone - prepared) / 1000).toFixed(1)} s the console, ${((Date.now() - consoleDone) / 1000).toFixed(1)} s the report, ${total.toFixed(1)} s in all`);
  fs.rmSync(work, {recursive: true, force: true});
  process.exit(0);
})().catch(e => fail(e.stack || String(e)));
