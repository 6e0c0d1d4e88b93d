// The operator page: one websocket, JSON status in, JPEG frames in, actions out.
"use strict";
const $ = (id) => document.getElementById(id);
let ws = null;
let lastFrameAt = 0;
let frameUrl = null;
const NO_VIDEO_MS = 1000;

function fmt(v, digits = 2, unit = "") {
  return v === null || v === undefined ? "-" : `${Number(v).toFixed(digits)}${unit}`;
}

function showStatus(s) {
  const r = s.robot, c = s.cockpit, v = s.video;
  const mode = $("mode");
  if (r) {
    mode.textContent = r.mode;
    mode.className = `mode ${r.mode}`;
    $("reason").textContent = r.reason || "";
    const mine = r.lease_holder === c.source_id;
    $("lease").textContent = r.lease_holder === null ? "free" :
      `${r.lease_name || "source"} (${r.lease_holder})${mine ? " — you" : ""}, epoch ${r.lease_epoch}`;
    $("latency").textContent = `p50 ${fmt(r.latency_p50_ms)} ms, p99 ${fmt(r.latency_p99_ms)} ms`;
    $("link").textContent = `state ${fmt(r.age_ms, 0)} ms old, ${r.accepted} accepted, ${r.rejected} rejected${r.repeats ? ` (+${r.repeats} repeats)` : ""}`;
  } else {
    mode.textContent = "no robot";
    mode.className = "mode damping";
    $("reason").textContent = "no state from the robot";
  }
  $("me").textContent = `source ${c.source_id}, ${c.holding ? "holding" : "not holding"}${c.estop ? ", E-STOP" : ""}`;
  $("command").textContent = c.loco ? `vx ${fmt(c.loco[0])} m/s, yaw ${fmt(c.loco[2])} rad/s, h ${fmt(c.loco[3])} m` : "-";
  $("arms").textContent = c.arms ? c.arms.map((x) => x.toFixed(2)).join(" ") : "-";
  $("rate").textContent = `${fmt(c.rate_hz, 1)} Hz (${c.sent} sent)`;
  $("devices").textContent = `${c.input}, ${c.holding ? "sending" : "not sending"}`;
  $("videostat").textContent = v.available ?
    `${fmt(v.fps, 1)} fps, capture→decoded ${fmt(v.glass_to_decoded_ms, 1)} ms, ${v.width}x${v.height}, ${v.corrupt} corrupt` :
    (v.reason || "no video");
  if (!v.available) setNoVideo(v.reason || "No video");
}

function setNoVideo(text) {
  $("video").hidden = true;
  const nv = $("novideo");
  nv.hidden = false;
  nv.textContent = `No video${text && text !== "No video" ? ": " + text : ""}`;
}

function showFrame(blob) {
  const url = URL.createObjectURL(blob);
  const img = $("video");
  img.onload = () => { if (frameUrl) URL.revokeObjectURL(frameUrl); frameUrl = url; };
  img.src = url;
  img.hidden = false;
  $("novideo").hidden = true;
  lastFrameAt = performance.now();
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "blob";
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      const msg = JSON.parse(ev.data);
      if (msg.type === "status") showStatus(msg);
      else if (msg.type === "result") $("result").textContent = `${msg.action}: ${msg.ok ? "ok" : "refused"}${msg.reason ? " — " + msg.reason : ""}`;
    } else {
      showFrame(ev.data);
    }
  };
  ws.onclose = () => {
    $("mode").textContent = "disconnected";
    $("mode").className = "mode damping";
    setNoVideo("cockpit disconnected");
    setTimeout(connect, 1000);
  };
}

// A frozen last frame is never shown as if live.
setInterval(() => { if (performance.now() - lastFrameAt > NO_VIDEO_MS) setNoVideo("No video"); }, 200);

for (const action of ["take", "release", "engage", "estop"]) {
  $(action).addEventListener("click", () => ws && ws.readyState === 1 && ws.send(JSON.stringify({ action })));
}
connect();
