#include "sparsecap/eval/html_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string_view>

#include "sparsecap/console/web_files.h"

namespace sparsecap::eval {
namespace {

std::string escape_json(const std::string& text) {
  std::string out;
  for (const char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out;
}

std::string number(double v, const char* format = "%.4g") {
  char text[48];
  std::snprintf(text, sizeof(text), format, std::isfinite(v) ? v : 0.0);
  return text;
}

void append_frame(std::string* out, const std::vector<Vec3>& joints) {
  *out += '[';
  for (std::size_t j = 0; j < joints.size(); ++j) {
    if (j > 0) *out += ',';
    *out += '[' + number(joints[j].x(), "%.3f") + ',' + number(joints[j].y(), "%.3f") + ',' +
            number(joints[j].z(), "%.3f") + ']';
  }
  *out += ']';
}

std::string_view web_file(const char* name) {
  for (const console::WebFile& f : console::web_files()) {
    if (std::string_view(f.name) == name) return {reinterpret_cast<const char*>(f.data), f.size};
  }
  return {};
}

const char* kPage = R"PAGE(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>sparsecap evaluation</title>
<style>
body { margin: 0; font: 14px/1.4 system-ui, sans-serif; background: #0b0f14; color: #dce4ec; padding: 0.5em 1em; }
table { border-collapse: collapse; margin: 0.5em 0; } td, th { padding: 2px 8px; text-align: right; } td:first-child, th:first-child { text-align: left; }
th { color: #8296a8; font-weight: normal; } h1 { font-size: 1.2em; } h2 { font-size: 1em; color: #9fb0c2; }
.views { display: flex; flex-wrap: wrap; gap: 0.5em; } .views figure { margin: 0; } figcaption { color: #9fb0c2; }
button { font-size: 1em; padding: 0.2em 0.8em; }
</style></head><body>
<h1>sparsecap evaluation</h1>
<h2>Results (every set and clip)</h2>
<table id="results"><thead><tr><th>method</th><th>sensors</th><th>set</th><th>clip</th><th>MPJPE cm</th><th>EE cm</th><th>rot deg</th><th>jitter</th><th>p50 µs</th></tr></thead><tbody></tbody></table>
<h2 id="clip-title"></h2>
<canvas id="errors" width="1100" height="300"></canvas>
<div><button id="play">play</button> <input id="time" type="range" min="0" value="0" style="width:60%"> <span id="clock"></span></div>
<div class="views" id="views"></div>
<script>/*SKELETON_VIEW*/</script>
<script>
"use strict";
const report = /*DATA*/;
const colours = ["#7cc4ff", "#ffb35c", "#3fd17a", "#ff6b9a", "#c9a0ff", "#f4e36b", "#6be4e0"];
for (const r of report.table) {
  const row = document.querySelector("#results tbody").insertRow();
  for (const v of [r.method, r.sensors, r.test, r.clip, r.mpjpe_cm.toFixed(2), r.ee_cm.toFixed(2), r.rot_deg.toFixed(2), r.jitter.toFixed(3), r.p50_us.toFixed(0)]) row.insertCell().textContent = v;
}
const clip = report.clip;
document.getElementById("clip-title").textContent = clip ? `Clip ${clip.name}: per-frame error and the poses, ${clip.sensors} sensors` : "No per-clip rows";
const plot = document.getElementById("errors");
function niceStep(span, count) {
  const raw = span / count, p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 5, 10].map(m => m * p).find(s => s >= raw);
}
function drawPlot(cursor) {
  const g = plot.getContext("2d"), w = plot.width, h = plot.height, L = 60, R = 20, T = 20, B = 45;
  g.fillStyle = "#10151c"; g.fillRect(0, 0, w, h);
  if (!clip) return;
  const seconds = clip.errors_length / clip.rate;
  const top = Math.max(1, ...clip.methods.map(m => Math.max(...m.errors)));
  const x = t => L + (w - L - R) * t / seconds, y = e => h - B - (h - T - B) * e / top;
  g.strokeStyle = "#33404d"; g.fillStyle = "#9fb0c2"; g.font = "11px sans-serif"; g.lineWidth = 1;
  const ts = niceStep(seconds, 10), es = niceStep(top, 5);
  for (let t = 0; t <= seconds + 1e-9; t += ts) { g.beginPath(); g.moveTo(x(t), T); g.lineTo(x(t), h - B + 4); g.stroke(); g.fillText(t.toFixed(ts < 1 ? 1 : 0), x(t) - 8, h - B + 16); }
  for (let e = 0; e <= top + 1e-9; e += es) { g.beginPath(); g.moveTo(L - 4, y(e)); g.lineTo(w - R, y(e)); g.stroke(); g.fillText(e.toFixed(es < 1 ? 1 : 0), L - 34, y(e) + 4); }
  g.fillText("time (s)", w / 2 - 20, h - 8);
  g.save(); g.translate(14, h / 2 + 40); g.rotate(-Math.PI / 2); g.fillText("MPJPE (cm)", 0, 0); g.restore();
  clip.methods.forEach((m, i) => {
    g.strokeStyle = colours[i % colours.length]; g.lineWidth = 1.5; g.beginPath();
    m.errors.forEach((e, f) => { const px = x(f / clip.rate), py = y(e); if (f === 0) g.moveTo(px, py); else g.lineTo(px, py); });
    g.stroke(); g.fillStyle = g.strokeStyle; g.fillText(m.label, w - R - 160, T + 14 * (i + 1));
  });
  if (cursor !== undefined) { g.strokeStyle = "#e8eef5"; g.beginPath(); g.moveTo(x(cursor), T); g.lineTo(x(cursor), h - B); g.stroke(); }
}
const views = [];
if (clip) {
  const panels = [{label: "ground truth", frames: null, colour: "#e8eef5"}, ...clip.methods.map((m, i) => ({label: m.label, frames: m.frames, colour: colours[i % colours.length]}))];
  for (const p of panels) {
    const fig = document.createElement("figure"), c = document.createElement("canvas");
    c.width = 520; c.height = 300; fig.appendChild(c);
    const cap = document.createElement("figcaption"); cap.textContent = p.label; fig.appendChild(cap);
    document.getElementById("views").appendChild(fig);
    views.push({view: new SkeletonView(c, {halfWidthM: 1.5}), panel: p});
  }
}
const slider = document.getElementById("time");
slider.max = clip ? clip.truth.length - 1 : 0;
function show(i) {
  if (!clip) { drawPlot(); return; }
  const t = i * clip.step / clip.rate;
  document.getElementById("clock").textContent = `${t.toFixed(2)} s`;
  for (const {view, panel} of views) {
    const truth = {joints: clip.truth[i], parents: report.parents};
    const poses = panel.frames ? [{pose: truth, colour: "#4a5a6a"}, {pose: {joints: panel.frames[i], parents: report.parents}, colour: panel.colour}] : [{pose: truth, colour: panel.colour}];
    view.draw(poses);
  }
  drawPlot(t);
  document.body.dataset.frame = i;
}
slider.oninput = () => show(Number(slider.value));
let playing = null;
document.getElementById("play").onclick = () => {
  if (playing) { clearInterval(playing); playing = null; return; }
  playing = setInterval(() => { slider.value = (Number(slider.value) + 1) % (Number(slider.max) + 1); show(Number(slider.value)); }, 1000 * clip.step / clip.rate);
};
show(0);
</script></body></html>
)PAGE";

}  // namespace

std::string html_report(const std::vector<EvalRow>& rows, const Skeleton& skeleton) {
  std::string data = "{\"table\":[";
  bool first = true;
  for (const EvalRow& r : rows) {
    data += (first ? "" : ",") + std::string("{\"method\":\"") + escape_json(r.method) +
            "\",\"sensors\":" + std::to_string(r.sensors) + ",\"test\":\"" + escape_json(r.test) + "\",\"clip\":\"" +
            escape_json(r.clip) + "\",\"mpjpe_cm\":" + number(r.metrics.mpjpe_cm) +
            ",\"ee_cm\":" + number(r.metrics.ee_cm) + ",\"rot_deg\":" + number(r.metrics.rot_deg) +
            ",\"jitter\":" + number(r.metrics.jitter) + ",\"p50_us\":" + number(r.time_p50_us) + "}";
    first = false;
  }
  data += "],\"parents\":[";
  for (int j = 0; j < skeleton.joint_count(); ++j) data += (j > 0 ? "," : "") + std::to_string(skeleton.parent(j));
  data += "],\"clip\":";
  // The first clip of the per-clip rows, its sensor count: every method's row of it.
  const auto chosen = std::find_if(rows.begin(), rows.end(),
                                   [](const EvalRow& r) { return r.clip != "all" && !r.frame_truth.empty(); });
  if (chosen == rows.end()) {
    data += "null}";
  } else {
    const double rate = chosen->rate_hz > 0.0 ? chosen->rate_hz : 60.0;
    const std::size_t step = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(rate / 30.0)));
    const std::size_t frames = std::min(chosen->frame_truth.size(), static_cast<std::size_t>(kReportSeconds * rate));
    data += "{\"name\":\"" + escape_json(chosen->clip) + "\",\"sensors\":" + std::to_string(chosen->sensors) +
            ",\"rate\":" + number(rate) + ",\"step\":" + std::to_string(step) +
            ",\"errors_length\":" + std::to_string(frames) + ",\"truth\":[";
    for (std::size_t f = 0; f < frames; f += step) {
      if (f > 0) data += ',';
      append_frame(&data, chosen->frame_truth[f]);
    }
    data += "],\"methods\":[";
    bool first_method = true;
    for (const EvalRow& r : rows) {
      if (r.clip != chosen->clip || r.sensors != chosen->sensors || r.frame_positions.size() < frames) continue;
      data += (first_method ? "" : ",") + std::string("{\"label\":\"") + escape_json(r.method) + "\",\"errors\":[";
      first_method = false;
      for (std::size_t f = 0; f < frames; ++f) data += (f > 0 ? "," : "") + number(r.frame_error_cm[f], "%.2f");
      data += "],\"frames\":[";
      for (std::size_t f = 0; f < frames; f += step) {
        if (f > 0) data += ',';
        append_frame(&data, r.frame_positions[f]);
      }
      data += "]}";
    }
    data += "]}}";
  }
  std::string page = kPage;
  const std::string data_marker = "/*DATA*/", view_marker = "/*SKELETON_VIEW*/";
  page.replace(page.find(data_marker), data_marker.size(), data);
  const std::string_view view = web_file("skeleton_view.js");
  page.replace(page.find(view_marker), view_marker.size(), std::string(view));
  return page;
}

}  // namespace sparsecap::eval
