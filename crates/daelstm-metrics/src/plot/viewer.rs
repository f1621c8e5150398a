//! A self-contained HTML viewer: one file, no network (the script and every joint position are
//! inline), that plays several sequences side by side in 3D with play / pause, a scrubbing slider,
//! a speed choice and a camera that orbits when dragged. The drawing is a hand-written perspective
//! projection onto a 2D canvas, so that the file opens in any browser, offline, years from now.
//!
//! The page also reads its starting state from the address' fragment, so that a test (or a link
//! in a report) can show a given moment: `view.html#t=2.5&paused&speed=2&yaw=30&pitch=20`.

use std::path::Path;

use daelstm_core::Result;
use daelstm_core::io::write_atomically;
use serde::Serialize;

use super::figure::Scene;
use super::{Sequence, create_parent};

/// Positions are written in millimetres of display units: finer than the eye sees, and it keeps
/// the file a few hundred kilobytes for 12 s of three sequences.
const DECIMALS: f64 = 1000.0;

#[derive(Serialize)]
struct Data<'a> {
    title: &'a str,
    parents: Vec<i64>,
    sides: Vec<u8>,
    root: usize,
    yaw: f64,
    tracks: Vec<TrackData>,
}

#[derive(Serialize)]
struct TrackData {
    name: String,
    fps: f64,
    frames: usize,
    joints: usize,
    /// `[frames][joints][x, y, z]` flattened, y up, about a metre per unit.
    p: Vec<f64>,
}

/// Writes the viewer of `sequences` (one skeleton, ground truth first by convention) titled
/// `title` to `out` (an `.html` file).
pub fn viewer(title: &str, sequences: &[Sequence], out: &Path) -> Result<()> {
    let html = viewer_html(title, sequences)?;
    create_parent(out)?;
    write_atomically(out, html.as_bytes())
}

/// The viewer's HTML text (see [`viewer`]).
pub fn viewer_html(title: &str, sequences: &[Sequence]) -> Result<String> {
    let scene = Scene::new(sequences)?;
    let data = Data {
        title,
        parents: scene
            .parents
            .iter()
            .map(|p| p.map_or(-1, |p| p as i64))
            .collect(),
        sides: scene.sides.iter().map(|s| s.code()).collect(),
        root: scene.root,
        yaw: scene.view.to_degrees(),
        tracks: scene
            .tracks
            .iter()
            .map(|t| TrackData {
                name: t.name.clone(),
                fps: t.fps,
                frames: t.frames(),
                joints: t.points.dim().1,
                p: t.points
                    .iter()
                    .map(|v| (v * DECIMALS).round() / DECIMALS)
                    .collect(),
            })
            .collect(),
    };
    // `<` only occurs inside JSON strings, where \u003c means the same: no name can end the
    // script element early.
    let json = serde_json::to_string(&data)
        .expect("viewer data serialises")
        .replace('<', "\\u003c");
    Ok(PAGE
        .replace("__TITLE__", &escape_html(title))
        .replace("__DATA__", &json))
}

/// `text` safe inside HTML markup.
fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const PAGE: &str = r##"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__</title>
<style>
  body { margin: 0; font: 14px sans-serif; background: #fff; color: #222; overflow: hidden; }
  #bar { display: flex; gap: 10px; align-items: center; padding: 6px 10px; border-bottom: 1px solid #ddd; }
  #bar h1 { font-size: 15px; margin: 0 10px 0 0; font-weight: 600; }
  #scrub { flex: 1; }
  #time { font-variant-numeric: tabular-nums; min-width: 6em; }
  canvas { display: block; cursor: grab; }
  .hint { color: #888; }
</style>
</head>
<body>
<div id="bar">
  <h1>__TITLE__</h1>
  <button id="play">pause</button>
  <input id="scrub" type="range" min="0" max="1" step="0.001" value="0" aria-label="time">
  <span id="time">0.00 s</span>
  <label>speed <select id="speed">
    <option>0.25</option><option>0.5</option><option selected>1</option><option>2</option><option>4</option>
  </select></label>
  <span class="hint">drag to orbit, space to play / pause, arrows to step</span>
</div>
<canvas id="view"></canvas>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
(() => {
  const D = JSON.parse(document.getElementById("data").textContent);
  const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
  const bar = document.getElementById("bar"), play = document.getElementById("play");
  const scrub = document.getElementById("scrub"), timeLabel = document.getElementById("time");
  const speedBox = document.getElementById("speed");
  const colours = ["#3c3c3c", "#1f77b4", "#d62728"];
  const duration = Math.max(...D.tracks.map(t => t.frames / t.fps));
  const state = { t: 0, playing: true, speed: 1, yaw: D.yaw, pitch: 15 };
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.has("t")) state.t = Math.min(Math.max(+hash.get("t") || 0, 0), duration);
  if (hash.has("paused")) state.playing = false;
  if (hash.has("speed")) state.speed = +hash.get("speed") || 1;
  if (hash.has("yaw")) state.yaw = +hash.get("yaw");
  if (hash.has("pitch")) state.pitch = +hash.get("pitch");
  speedBox.value = String(state.speed);
  window.viewer = state;

  function resize() {
    canvas.width = window.innerWidth;
    canvas.height = Math.max(160, window.innerHeight - bar.offsetHeight);
  }

  function frameOf(track, t) {
    return Math.min(track.frames - 1, Math.max(0, Math.round(t * track.fps)));
  }

  function draw() {
    const W = canvas.width, H = canvas.height, n = D.tracks.length, w = W / n;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, W, H);
    const yaw = state.yaw * Math.PI / 180, pitch = state.pitch * Math.PI / 180;
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const scale = Math.min(w, H) / 2.6, distance = 5;
    D.tracks.forEach((track, i) => {
      const f = frameOf(track, state.t), base = f * track.joints * 3, p = track.p;
      const rx = p[base + 3 * D.root], rz = p[base + 3 * D.root + 2];
      const left = i * w;
      // The camera follows the body root horizontally and looks at hip height.
      const project = (x, y, z) => {
        x -= rx; z -= rz; y -= 0.9;
        const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;
        const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
        const k = distance / Math.max(0.5, distance - z2);
        return [left + w / 2 + x1 * k * scale, H / 2 - y2 * k * scale];
      };
      ctx.save();
      ctx.beginPath();
      ctx.rect(left, 0, w, H);
      ctx.clip();
      // A floor grid fixed in the world: it slides under a body that travels.
      ctx.strokeStyle = "#e4e4e4";
      ctx.lineWidth = 1;
      const gx = Math.round(rx * 2) / 2, gz = Math.round(rz * 2) / 2;
      for (let k = -4; k <= 4; k++) {
        const a = project(gx + k / 2, 0, gz - 2), b = project(gx + k / 2, 0, gz + 2);
        const c = project(gx - 2, 0, gz + k / 2), d = project(gx + 2, 0, gz + k / 2);
        ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
        ctx.moveTo(c[0], c[1]); ctx.lineTo(d[0], d[1]); ctx.stroke();
      }
      ctx.lineWidth = Math.max(2, scale / 60);
      ctx.lineCap = "round";
      for (const side of [0, 1, 2]) {
        ctx.strokeStyle = colours[side];
        ctx.beginPath();
        for (let j = 0; j < track.joints; j++) {
          const q = D.parents[j];
          if (q < 0 || D.sides[j] !== side) continue;
          const a = project(p[base + 3 * j], p[base + 3 * j + 1], p[base + 3 * j + 2]);
          const b = project(p[base + 3 * q], p[base + 3 * q + 1], p[base + 3 * q + 2]);
          ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
        }
        ctx.stroke();
      }
      ctx.restore();
      ctx.fillStyle = "#222";
      ctx.font = "15px sans-serif";
      ctx.fillText(track.name, left + 12, 22);
      ctx.fillStyle = "#888";
      ctx.font = "12px sans-serif";
      const ended = state.t * track.fps > track.frames - 1 ? " (ended)" : "";
      ctx.fillText("frame " + f + " of " + track.frames + ended, left + 12, 40);
      if (i > 0) { ctx.fillStyle = "#ddd"; ctx.fillRect(left, 0, 1, H); }
    });
    timeLabel.textContent = state.t.toFixed(2) + " s";
    scrub.value = String(state.t / duration);
    play.textContent = state.playing ? "pause" : "play";
  }

  // Time advances by the clock, from whichever caller comes first: animation frames where the
  // page is shown, a timer where they are throttled (a hidden tab, a headless browser's virtual
  // time), so that a screenshot after N seconds shows the pose N seconds in.
  let last = null;
  function advance() {
    const now = performance.now();
    if (last !== null && state.playing) {
      state.t += (now - last) / 1000 * state.speed;
      if (state.t >= duration) state.t %= duration;
    }
    last = now;
    draw();
  }
  function tick() {
    advance();
    requestAnimationFrame(tick);
  }
  setInterval(() => { if (performance.now() - last > 60) advance(); }, 40);

  play.addEventListener("click", () => { state.playing = !state.playing; draw(); });
  scrub.addEventListener("input", () => { state.t = +scrub.value * duration; draw(); });
  speedBox.addEventListener("change", () => { state.speed = +speedBox.value; });
  let drag = null;
  canvas.addEventListener("pointerdown", e => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", e => {
    if (!drag) return;
    state.yaw += (e.clientX - drag[0]) * 0.5;
    state.pitch = Math.min(80, Math.max(-10, state.pitch + (e.clientY - drag[1]) * 0.3));
    drag = [e.clientX, e.clientY];
    draw();
  });
  window.addEventListener("keydown", e => {
    const step = 1 / D.tracks[0].fps;
    if (e.key === " ") { state.playing = !state.playing; e.preventDefault(); }
    else if (e.key === "ArrowRight") state.t = Math.min(duration, state.t + step);
    else if (e.key === "ArrowLeft") state.t = Math.max(0, state.t - step);
    draw();
  });
  window.addEventListener("resize", () => { resize(); draw(); });
  resize();
  advance();
  requestAnimationFrame(tick);
})();
</script>
</body>
</html>
"##;
