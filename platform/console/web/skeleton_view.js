// The skeleton renderer of the operator's console and of the evaluation report: front (X-Y)
// and top (X-Z) views of poses on one canvas, with the floor grid in metres. A pose is
// {joints: [[x,y,z]...] (metres, Y up), parents: [...], sensors: [{position, tracked}...]};
// several poses are drawn over each other in their own colours.
"use strict";
class SkeletonView {
  constructor(canvas, options = {}) {
    this.canvas = canvas;
    this.halfWidthM = options.halfWidthM || 1.5;  // metres shown either side of the centre
    this.heightM = options.heightM || 2.2;
    this.centre = [0, 0];                          // x, z followed (the first pose's root)
  }
  // poses: [{pose, colour, label}]
  draw(poses) {
    const c = this.canvas, g = c.getContext("2d");
    const w = c.width, h = c.height, half = w / 2;
    g.fillStyle = "#10151c";
    g.fillRect(0, 0, w, h);
    const first = poses.find(p => p.pose && p.pose.joints && p.pose.joints.length);
    if (first) {
      const r = first.pose.joints[0];
      this.centre = [0.9 * this.centre[0] + 0.1 * r[0], 0.9 * this.centre[1] + 0.1 * r[2]];
    }
    const scale = Math.min((half - 20) / (2 * this.halfWidthM), (h - 40) / this.heightM);
    const views = [
      {name: "front (x-y)", x0: half / 2, y0: h - 20, map: p => [p[0] - this.centre[0], p[1]]},
      {name: "top (x-z)", x0: half + half / 2, y0: h / 2, map: p => [p[0] - this.centre[0], -(p[2] - this.centre[1])]},
    ];
    for (const v of views) {
      this.grid(g, v, scale, w, h);
      for (const {pose, colour} of poses) {
        if (!pose) continue;
        const J = pose.joints || [], P = pose.parents || [];
        g.strokeStyle = colour || "#e8eef5";
        g.lineWidth = 2;
        g.beginPath();
        for (let j = 1; j < J.length; ++j) {
          if (P[j] < 0) continue;
          const a = v.map(J[P[j]]), b = v.map(J[j]);
          g.moveTo(v.x0 + scale * a[0], v.y0 - scale * a[1]);
          g.lineTo(v.x0 + scale * b[0], v.y0 - scale * b[1]);
        }
        g.stroke();
        for (const s of pose.sensors || []) {
          const q = v.map(s.position);
          g.fillStyle = s.tracked ? "#3fd17a" : "#ff3b3b";
          g.beginPath();
          g.arc(v.x0 + scale * q[0], v.y0 - scale * q[1], 5, 0, 2 * Math.PI);
          g.fill();
        }
      }
      g.fillStyle = "#9fb0c2";
      g.font = "12px sans-serif";
      g.fillText(v.name, v.x0 - half / 2 + 8, 16);
    }
    g.strokeStyle = "#33404d";
    g.beginPath();
    g.moveTo(half, 0);
    g.lineTo(half, h);
    g.stroke();
    let y = 32;
    for (const {colour, label} of poses) {
      if (!label) continue;
      g.fillStyle = colour;
      g.fillText(label, 8, y);
      y += 14;
    }
  }
  grid(g, v, scale, w, h) {
    g.strokeStyle = "#25303b";
    g.fillStyle = "#5d6d7e";
    g.lineWidth = 1;
    g.font = "10px sans-serif";
    const n = Math.ceil(this.halfWidthM);
    for (let m = -n; m <= n; ++m) {  // metre lines across, labelled
      const x = v.x0 + scale * m;
      g.beginPath();
      g.moveTo(x, v.y0 - scale * (v.name.startsWith("top") ? n : this.heightM));
      g.lineTo(x, v.y0 + (v.name.startsWith("top") ? scale * n : 0));
      g.stroke();
      g.fillText(m + " m", x + 2, v.name.startsWith("top") ? v.y0 + scale * n - 2 : v.y0 + 12);
    }
    const rows = v.name.startsWith("top") ? [...Array(2 * n + 1).keys()].map(i => i - n) : [...Array(Math.floor(this.heightM) + 1).keys()];
    for (const m of rows) {
      const y = v.y0 - scale * m;
      g.beginPath();
      g.moveTo(v.x0 - scale * n, y);
      g.lineTo(v.x0 + scale * n, y);
      g.stroke();
    }
    if (!v.name.startsWith("top")) {
      g.strokeStyle = "#4a5a6a";
      g.beginPath();
      g.moveTo(v.x0 - scale * n, v.y0);
      g.lineTo(v.x0 + scale * n, v.y0);
      g.stroke();
    }
  }
}
if (typeof module !== "undefined") module.exports = {SkeletonView};
