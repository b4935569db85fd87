// The demo's picture of the console: opens URL, waits until the skeleton is drawn and five
// sensor rows are live (at most 20 s), saves OUT.png. Usage: node screenshot.js URL OUT.png
"use strict";
const {launch} = require("./browser.js");
(async () => {
  const [url, out] = process.argv.slice(2);
  const b = await launch();
  if (b.missing) {
    console.log("screenshot: skipped: " + b.missing);
    process.exit(0);
  }
  await b.page.goto(url);
  const end = Date.now() + 20000;
  while (Date.now() < end) {
    const live = await b.page.evaluate(() => {
      const rows = [...document.querySelectorAll("#sensors tbody tr")];
      return rows.length === 5 && rows.every(r => r.cells[1].textContent === "yes") &&
             document.getElementById("cal-state").textContent === "calibrated";
    });
    if (live) break;
    await new Promise(r => setTimeout(r, 200));
  }
  await new Promise(r => setTimeout(r, 500));
  await b.page.screenshot({path: out});
  await b.close();
  console.log("screenshot: " + out);
})().catch(e => { console.error("screenshot: " + e.message); process.exit(1); });
