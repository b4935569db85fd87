// Debian's chromium (/usr/bin/chromium) through playwright-core, as the browser tests and the
// demo's screenshot start it: headless, a fresh profile, no network of its own, never a
// downloaded browser build. null when chromium or playwright-core is missing (why in .missing).
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");

const CHROMIUM = "/usr/bin/chromium";

async function launch(options = {}) {
  if (!fs.existsSync(CHROMIUM)) return {missing: `${CHROMIUM} is missing (apt-get install chromium)`};
  let chromium;
  try {
    ({chromium} = require("playwright-core"));
  } catch (e) {
    return {missing: "playwright-core is missing (npm ci in tests/browser)"};
  }
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "sparsecap-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    acceptDownloads: true,
    viewport: {width: 1280, height: 1100},
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
           "--disable-component-update", "--disable-sync"],
    ...options,
  });
  const page = context.pages()[0] || await context.newPage();
  return {context, page, close: async () => { await context.close(); fs.rmSync(profile, {recursive: true, force: true}); }};
}

module.exports = {launch, CHROMIUM};
