// doorway static replay: draws the embedded scene on a 2-D canvas with a perspective camera.
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const canvas = document.getElementById("scene");
const ctx = canvas.getContext("2d");
const slider = document.getElementById("slider");
const clock = document.getElementById("clock");
const playButton = document.getElementById("play");
const sched = document.getElementById("schedule");
const N = D.t.length;
slider.max = String(N - 1);
document.getElementById("title").textContent =
  "doorway: " + D.scene + " (" + D.source + ")  drag: orbit, wheel: zoom";

// camera: orbit about a target point, z up
const pts = D.plan_path.concat(D.exec_path);
const cx = pts.reduce((s, p) => s + p[0], 0) / pts.length;
const cy = pts.reduce((s, p) => s + p[1], 0) / pts.length;
// look from the start side, 35 degrees off the line from the doorway to the start
const cam = { yaw: Math.atan2(D.start[1] - D.door_centre[1], D.start[0] - D.door_centre[0]) - 0.6,
              pitch: 0.9, dist: 7.0, target: [D.door_centre[0], D.door_centre[1], 0.5] };
let frame = 0;
let playing = false;

function apply(T, p) {
  return [T[0] * p[0] + T[1] * p[1] + T[2] * p[2] + T[3],
          T[4] * p[0] + T[5] * p[1] + T[6] * p[2] + T[7],
          T[8] * p[0] + T[9] * p[1] + T[10] * p[2] + T[11]];
}
function rotate(T, v) {
  return [T[0] * v[0] + T[1] * v[1] + T[2] * v[2],
          T[4] * v[0] + T[5] * v[1] + T[6] * v[2],
          T[8] * v[0] + T[9] * v[1] + T[10] * v[2]];
}
function compose(A, B) {
  const C = new Array(12);
  for (let r = 0; r < 3; r++) {
    for (let c = 0; c < 4; c++) {
      let s = c === 3 ? A[r * 4 + 3] : 0;
      for (let k = 0; k < 3; k++) s += A[r * 4 + k] * B[k * 4 + c];
      C[r * 4 + c] = s;
    }
  }
  return C;
}
function camera() {
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
  const eye = [cam.target[0] + cam.dist * cp * Math.cos(cam.yaw),
               cam.target[1] + cam.dist * cp * Math.sin(cam.yaw),
               cam.target[2] + cam.dist * sp];
  const f = [cam.target[0] - eye[0], cam.target[1] - eye[1], cam.target[2] - eye[2]];
  const n = Math.hypot(f[0], f[1], f[2]);
  const fw = [f[0] / n, f[1] / n, f[2] / n];
  let right = [fw[1], -fw[0], 0];
  const rn = Math.hypot(right[0], right[1]);
  right = [right[0] / rn, right[1] / rn, 0];
  const up = [right[1] * fw[2] - right[2] * fw[1], right[2] * fw[0] - right[0] * fw[2],
              right[0] * fw[1] - right[1] * fw[0]];
  return { eye, fw, right, up };
}
function project(C, p, w, h) {
  const d = [p[0] - C.eye[0], p[1] - C.eye[1], p[2] - C.eye[2]];
  const z = d[0] * C.fw[0] + d[1] * C.fw[1] + d[2] * C.fw[2];
  const x = d[0] * C.right[0] + d[1] * C.right[1] + d[2] * C.right[2];
  const y = d[0] * C.up[0] + d[1] * C.up[1] + d[2] * C.up[2];
  const s = 0.9 * h / Math.max(z, 0.05);
  return [w / 2 + x * s, h / 2 - y * s, z, s];
}
const LIGHT = (() => { const l = [0.4, 0.3, 0.85]; const n = Math.hypot(...l); return l.map(v => v / n); })();
function shade(color, normal, alpha) {
  const k = 0.45 + 0.55 * Math.abs(normal[0] * LIGHT[0] + normal[1] * LIGHT[1] + normal[2] * LIGHT[2]);
  const rgb = color.map(c => Math.round(255 * Math.min(1, c * k))).join(",");
  return "rgba(" + rgb + "," + (alpha === undefined ? 1 : alpha) + ")";
}
// faces of a shape in world coordinates: {pts: [[x,y,z]...], normal, color} or spheres
function faces(shape, T, out) {
  const M = compose(T, shape.T);
  const col = shape.color;
  if (shape.type === "sphere") {
    out.push({ sphere: apply(M, [0, 0, 0]), r: shape.size[0], color: col });
    return;
  }
  let rings;
  if (shape.type === "box") {
    const [a, b, c] = shape.size.map(v => v / 2);
    const v = (x, y, z) => apply(M, [x * a, y * b, z * c]);
    const quads = [
      [[1, -1, -1], [1, 1, -1], [1, 1, 1], [1, -1, 1], [1, 0, 0]],
      [[-1, -1, -1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1], [-1, 0, 0]],
      [[-1, 1, -1], [-1, 1, 1], [1, 1, 1], [1, 1, -1], [0, 1, 0]],
      [[-1, -1, -1], [1, -1, -1], [1, -1, 1], [-1, -1, 1], [0, -1, 0]],
      [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1], [0, 0, 1]],
      [[-1, -1, -1], [-1, 1, -1], [1, 1, -1], [1, -1, -1], [0, 0, -1]],
    ];
    for (const q of quads) {
      out.push({ pts: q.slice(0, 4).map(p => v(...p)), normal: rotate(M, q[4]), color: col,
                 alpha: shape.alpha });
    }
    return;
  }
  // cylinder: radius, length along z
  const [r, len] = shape.size;
  const n = 14;
  rings = [[], []];
  for (let i = 0; i < n; i++) {
    const a = (2 * Math.PI * i) / n;
    rings[0].push(apply(M, [r * Math.cos(a), r * Math.sin(a), -len / 2]));
    rings[1].push(apply(M, [r * Math.cos(a), r * Math.sin(a), len / 2]));
  }
  for (let i = 0; i < n; i++) {
    const j = (i + 1) % n, a = (2 * Math.PI * (i + 0.5)) / n;
    out.push({ pts: [rings[0][i], rings[0][j], rings[1][j], rings[1][i]],
               normal: rotate(M, [Math.cos(a), Math.sin(a), 0]), color: col });
  }
  out.push({ pts: rings[1], normal: rotate(M, [0, 0, 1]), color: col });
  out.push({ pts: rings[0], normal: rotate(M, [0, 0, -1]), color: col });
}
const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0];
function drawPath(C, w, h, path, color, dashed) {
  ctx.beginPath();
  path.forEach((p, i) => {
    const q = project(C, [p[0], p[1], 0.01], w, h);
    if (i === 0) ctx.moveTo(q[0], q[1]); else ctx.lineTo(q[0], q[1]);
  });
  ctx.strokeStyle = color;
  ctx.lineWidth = 2.5;
  ctx.setLineDash(dashed ? [8, 6] : []);
  ctx.stroke();
  ctx.setLineDash([]);
}
function drawFloor(C, w, h) {
  ctx.strokeStyle = "#c5cad0";
  ctx.lineWidth = 1;
  const x0 = Math.floor(cx) - 6, y0 = Math.floor(cy) - 6;
  for (let i = 0; i <= 12; i++) {
    for (const [a, b] of [[[x0 + i, y0, 0], [x0 + i, y0 + 12, 0]], [[x0, y0 + i, 0], [x0 + 12, y0 + i, 0]]]) {
      const p = project(C, a, w, h), q = project(C, b, w, h);
      if (p[2] > 0.05 && q[2] > 0.05) { ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke(); }
    }
  }
}
function draw() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  ctx.fillStyle = "#eef1f4";
  ctx.fillRect(0, 0, w, h);
  const C = camera();
  drawFloor(C, w, h);
  drawPath(C, w, h, D.plan_path, "#d95f02", true);
  drawPath(C, w, h, D.exec_path.slice(0, frame + 1), "#6a3d9a", false);
  const g = project(C, [D.goal[0], D.goal[1], 0.02], w, h);
  ctx.fillStyle = "#111"; ctx.beginPath(); ctx.arc(g[0], g[1], 5, 0, 2 * Math.PI); ctx.fill();
  const list = [];
  for (const s of D.world) faces(s, IDENTITY, list);
  for (const name in D.frames) {
    const T = D.poses[name][frame];
    for (const s of D.frames[name]) faces(s, T, list);
  }
  const items = [];
  for (const f of list) {
    if (f.sphere) {
      const p = project(C, f.sphere, w, h);
      if (p[2] > 0.05) items.push({ z: p[2], sphere: p, r: f.r * p[3], color: f.color });
      continue;
    }
    const ps = f.pts.map(p => project(C, p, w, h));
    if (ps.some(p => p[2] <= 0.05)) continue;
    const z = ps.reduce((s, p) => s + p[2], 0) / ps.length;
    items.push({ z, ps, color: f.color, normal: f.normal, alpha: f.alpha });
  }
  items.sort((a, b) => b.z - a.z);
  for (const it of items) {
    if (it.sphere) {
      ctx.fillStyle = shade(it.color, [0, 0, 1]);
      ctx.beginPath(); ctx.arc(it.sphere[0], it.sphere[1], it.r, 0, 2 * Math.PI); ctx.fill();
      continue;
    }
    ctx.beginPath();
    it.ps.forEach((p, i) => (i === 0 ? ctx.moveTo(p[0], p[1]) : ctx.lineTo(p[0], p[1])));
    ctx.closePath();
    ctx.fillStyle = shade(it.color, it.normal, it.alpha);
    ctx.fill();
    ctx.strokeStyle = "rgba(0,0,0,0.12)";
    ctx.lineWidth = 0.5;
    ctx.stroke();
  }
  clock.textContent = "t = " + D.t[frame].toFixed(1) + " s of " + D.t[N - 1].toFixed(1) +
    " s, door " + D.door_deg[frame].toFixed(0) + " deg" + (D.grasped[frame] ? ", grasping" : "");
  drawSchedule();
}
function drawSchedule() {
  const w = sched.clientWidth, h = sched.clientHeight;
  if (sched.width !== w || sched.height !== h) { sched.width = w; sched.height = h; }
  const c = sched.getContext("2d");
  c.fillStyle = "#f4f4f4"; c.fillRect(0, 0, w, h);
  const t0 = D.t[0], t1 = D.t[N - 1];
  const x = t => ((t - t0) / Math.max(t1 - t0, 1e-9)) * w;
  const rows = [["planned", "#1b9e77"], ["executed", "#1f78b4"], ["forbidden", "#e31a1c"]];
  rows.forEach(([key, color], i) => {
    for (const e of D.contacts[key] || []) {
      c.fillStyle = color;
      c.fillRect(x(e.start_s), (i * h) / 3, Math.max(2, x(e.end_s) - x(e.start_s)), h / 3 - 1);
    }
  });
  c.fillStyle = "#000"; c.fillRect(x(D.t[frame]) - 1, 0, 2, h);
}
function setFrame(k) { frame = Math.max(0, Math.min(N - 1, k)); slider.value = String(frame); draw(); }
slider.addEventListener("input", () => setFrame(Number(slider.value)));
let last = null;
function tick(now) {
  if (!playing) return;
  if (last !== null) {
    const target = D.t[frame] + (now - last) / 1000;
    let k = frame;
    while (k < N - 1 && D.t[k + 1] <= target) k++;
    if (k === frame && frame < N - 1 && D.t[frame + 1] <= target + 1e-9) k++;
    if (k !== frame) { setFrame(k); last = now; }
    if (frame >= N - 1) { playing = false; playButton.textContent = "play"; return; }
  } else last = now;
  requestAnimationFrame(tick);
}
playButton.addEventListener("click", () => {
  playing = !playing;
  playButton.textContent = playing ? "pause" : "play";
  if (frame >= N - 1) setFrame(0);
  last = null;
  if (playing) requestAnimationFrame(tick);
});
let drag = null;
canvas.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", e => {
  if (!drag) return;
  cam.yaw -= (e.clientX - drag[0]) * 0.01;
  cam.pitch = Math.max(0.05, Math.min(1.5, cam.pitch + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY];
  draw();
});
canvas.addEventListener("wheel", e => {
  e.preventDefault();
  cam.dist = Math.max(1.5, Math.min(40, cam.dist * Math.exp(e.deltaY * 0.001)));
  draw();
}, { passive: false });
window.addEventListener("resize", draw);
function fromHash() {
  const m = /t=([0-9.]+)/.exec(location.hash);
  if (!m) return 0;
  const t = Number(m[1]);
  let k = 0;
  while (k < N - 1 && D.t[k + 1] <= t) k++;
  return k;
}
window.addEventListener("hashchange", () => setFrame(fromHash()));
setFrame(fromHash());
