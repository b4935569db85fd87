// The operator's console: reads /api/events (server-sent events, one JSON snapshot each,
// docs/run.md "Console API"), draws the skeleton (skeleton_view.js) and fills the tables;
// control actions are POSTs with the token (the ?token= of the address, or the field).
"use strict";
(() => {
  const $ = id => document.getElementById(id);
  const view = new SkeletonView($("skeleton"));
  const params = new URLSearchParams(location.search);
  if (params.get("token")) sessionStorage.setItem("sparsecap-token", params.get("token"));
  $("token").value = sessionStorage.getItem("sparsecap-token") || "";
  $("token").addEventListener("change", () => sessionStorage.setItem("sparsecap-token", $("token").value));
  let latest = null, drawn = -1, takesShown = "";

  const cell = (row, text) => { const td = row.insertCell(); td.textContent = text; return td; };
  const rows = (table, entries) => {
    const body = table.tBodies[0];
    body.replaceChildren();
    for (const [k, v] of entries) { const r = body.insertRow(); cell(r, k); cell(r, v); }
  };
  const fixed = (x, n) => (x === undefined || x < 0) ? "-" : Number(x).toFixed(n);

  async function post(path) {
    const headers = {};
    const token = $("token").value;
    if (token) headers["Authorization"] = "Bearer " + token;
    const r = await fetch(path, {method: "POST", headers});
    const body = await r.json().catch(() => ({}));
    $("message").textContent = r.ok ? "" : `${path}: ${r.status} ${body.error || ""}`;
    refreshTakes();
    return r.ok;
  }
  $("calibrate").onclick = () => post("/api/calibrate");
  $("take-start").onclick = () => post("/api/take/start");
  $("take-stop").onclick = () => post("/api/take/stop");

  async function refreshTakes() {
    const r = await fetch("/api/takes");
    if (!r.ok) return;
    const list = await r.json();
    const key = JSON.stringify(list.takes);
    if (key === takesShown) return;
    takesShown = key;
    const body = $("takes").tBodies[0];
    body.replaceChildren();
    for (const t of list.takes) {
      const row = body.insertRow();
      const a = document.createElement("a");
      a.href = "/takes/" + encodeURIComponent(t.name);
      a.textContent = t.name;
      a.setAttribute("download", t.name);
      row.insertCell().appendChild(a);
      cell(row, t.bytes);
      const d = row.insertCell();
      if (!t.recording) {
        const b = document.createElement("button");
        b.textContent = "delete";
        b.onclick = () => { if (confirm("Delete " + t.name + "?")) post("/api/take/delete?name=" + encodeURIComponent(t.name)); };
        d.appendChild(b);
      } else d.textContent = "recording";
    }
  }

  function show(s) {
    $("link-state").textContent = s.source_state;
    $("rate").textContent = `${s.rate_hz.toFixed(1)} Hz, latency ${s.latency_ms.toFixed(2)} ms, ${s.time_s.toFixed(0)} s`;
    const body = $("sensors").tBodies[0];
    body.replaceChildren();
    for (const t of s.sensors) {
      const r = body.insertRow();
      r.className = t.tracked ? "live" : "lost";
      r.dataset.sensor = t.name;
      cell(r, t.name); cell(r, t.tracked ? "yes" : "LOST"); cell(r, fixed(t.rate_hz, 1));
      cell(r, t.age_s < 0 ? "-" : (1000 * t.age_s).toFixed(0)); cell(r, fixed(t.noise_mm, 2));
      cell(r, fixed(t.noise_at_calibration_mm, 2)); cell(r, t.dropouts);
    }
    const c = s.calibration;
    $("cal-state").textContent = c.state;
    $("cal-number").textContent = c.number ? `#${c.number}` : "";
    $("hold").value = c.hold_progress;
    $("countdown").textContent = c.countdown_s > 0 ? `hold the T-pose in ${c.countdown_s.toFixed(1)} s` : "";
    $("refusal").textContent = c.refusal ? "refused: " + c.refusal : "";
    const q = c.quality;
    rows($("quality"), q ? [["scale", q.scale.toFixed(3)], ["offsets rms / max", `${q.rms_offset_cm.toFixed(1)} / ${q.max_offset_cm.toFixed(1)} cm, ${q.rms_offset_deg.toFixed(1)}°`],
      ["residual cost", q.offset_cost.toFixed(2)], ["stillness", `${q.position_spread_mm.toFixed(1)} mm`],
      ["arms down used", q.arm_pivots ? `yes (${q.arm_pivots} pivots, residual ${q.pivot_residual_mm.toFixed(1)} mm)` : "no " + q.arms_down_note],
      ["requests / failures", `${c.requests} / ${c.failures}`]] : [["requests / failures", `${c.requests} / ${c.failures}`]]);
    const k = s.take;
    $("take-state").textContent = !k.enabled ? "recording off (no --record)" : k.recording ? "RECORDING" : "not recording";
    $("take-name").textContent = k.name;
    $("take-frames").textContent = k.recording ? `${k.frames} frames` : "";
    $("take-duration").textContent = k.recording ? `${k.duration_s.toFixed(1)} s` : "";
    $("take-start").disabled = !k.enabled || k.recording;
    $("take-stop").disabled = !k.recording;
    const l = s.link;
    rows($("link"), [["bring-ups", l.bringups], ["reconnects", l.reconnects], ["watchdog resets", l.watchdog_resets],
      ["link losses", l.link_losses], ["bytes", l.bytes], ["parse errors", l.parse_errors], ["frames", l.frames],
      ["incomplete frames", l.incomplete]]);
    const vb = $("vmc").tBodies[0];
    vb.replaceChildren();
    for (const v of s.vmc) { const r = vb.insertRow(); cell(r, v.target); cell(r, v.sent); cell(r, v.poses); cell(r, v.errors); }
    if (!s.vmc.length) { const r = vb.insertRow(); cell(r, "off"); }
    $("token").parentElement.style.display = s.token_required ? "" : "none";
  }

  function frame() {
    if (latest && latest.sequence !== drawn) {
      drawn = latest.sequence;
      view.draw([{pose: {joints: latest.pose.valid ? latest.pose.joints : [], parents: latest.pose.parents, sensors: latest.sensors}, colour: "#e8eef5"}]);
      show(latest);
      document.body.dataset.sequence = latest.sequence;
    }
    requestAnimationFrame(frame);
  }
  const events = new EventSource("/api/events");
  events.onmessage = e => { latest = JSON.parse(e.data); };
  events.onerror = () => { $("link-state").textContent = "console disconnected (retrying)"; };
  refreshTakes();
  setInterval(refreshTakes, 2000);
  requestAnimationFrame(frame);
})();
