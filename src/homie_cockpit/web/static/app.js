// The operator page: one websocket, JSON status in, JPEG frames in, actions out.
"use strict";
const $ = (id) => document.getElementById(id);
let ws = null;
let lastFrameAt = 0;
let frameUrl = null;
let nextFrame = null;  // the server names each frame (seq, camera) just before sending it
let outsideUrl = null, outsideAt = 0;
const NO_VIDEO_MS = 1000;
const FPV_LATE_MS = 150, FPV_SLOW_FPS = 20;  // the picture is called behind past either
const CONTROLS = ["take", "release", "engage", "standup"];  // need the control token; E-STOP does not

// The control token comes in the address the cockpit printed (#token=...): a fragment is
// never sent to a server. Kept for this tab only, and taken out of the address bar.
const token = (() => {
  const m = location.hash.match(/token=([^&]+)/);
  if (m) {
    sessionStorage.setItem("homie-token", decodeURIComponent(m[1]));
    history.replaceState(null, "", location.pathname);
  }
  return sessionStorage.getItem("homie-token");
})();
let authorized = false;
let driveFromPage = false;  // the cockpit runs --input web: this page's keys and gamepad are the pedals

// Driving from the page: held keys (w/s forward and back, a/d turn, q/e sideways, r/f height
// one step a press, space stops, 1-3 arm poses, o/c hands) or a gamepad's sticks (left stick:
// vx and vy, right stick x: yaw rate, triggers: height), sent 20 times a second while the page
// has the token. Nothing sent for half a second and the cockpit lets go of the pedals.
const DRIVE = { vx: 0.5, vy: 0.3, yaw: 0.5, heightStep: 0.02, deadzone: 0.12 };
const held = new Set();
let height = null, armPose = null, hands = null;

function gamepadCommand() {
  const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter((p) => p) : [];
  if (!pads.length) return null;
  const p = pads[0], dz = (x) => (Math.abs(x) < DRIVE.deadzone ? 0 : x);
  const trig = (i) => (p.buttons[i] ? p.buttons[i].value : 0);
  return { vx: -dz(p.axes[1] || 0) * 2 * DRIVE.vx, vy: -dz(p.axes[0] || 0) * DRIVE.vy,
           yaw: -dz(p.axes[2] || 0) * 2 * DRIVE.yaw, dh: (trig(7) - trig(6)) * DRIVE.heightStep / 4 };
}

function driveTick(defaultHeight) {
  if (!driveFromPage || !authorized || !ws || ws.readyState !== 1) return;
  if (height === null) height = defaultHeight;
  let vx = (held.has("w") ? DRIVE.vx : 0) - (held.has("s") ? DRIVE.vx : 0);
  let vy = (held.has("q") ? DRIVE.vy : 0) - (held.has("e") ? DRIVE.vy : 0);
  let yaw = (held.has("a") ? DRIVE.yaw : 0) - (held.has("d") ? DRIVE.yaw : 0);
  const pad = gamepadCommand();
  if (pad) { vx += pad.vx; vy += pad.vy; yaw += pad.yaw; height += pad.dh; }
  ws.send(JSON.stringify({ action: "drive", loco: [vx, vy, yaw, height], arm_pose: armPose, hands }));
}

document.addEventListener("keydown", (ev) => {
  if (!driveFromPage) return;
  const k = ev.key.toLowerCase();
  // Keys meant for a control (the robot picker's type-to-select, its arrows) never drive; space still stops.
  if (ev.target instanceof Element && ev.target.closest("input, select, textarea")) {
    if (k === " ") held.clear();
    return;
  }
  if (ev.repeat && k !== "r" && k !== "f") return;  // a held key stays held; r/f step on every repeat
  if ("wsadqe".includes(k) && k.length === 1) held.add(k);
  else if (k === "r" && height !== null) height += DRIVE.heightStep;
  else if (k === "f" && height !== null) height -= DRIVE.heightStep;
  else if (k === " ") held.clear();
  else if ("123".includes(k) && k.length === 1) armPose = Number(k);
  else if (k === "o" || k === "c") hands = k === "o" ? "open" : "closed";
  else return;
  ev.preventDefault();
});
document.addEventListener("keyup", (ev) => held.delete(ev.key.toLowerCase()));
window.addEventListener("blur", () => held.clear());  // keys released elsewhere never reach the page

function fmt(v, digits = 2, unit = "") {
  return v === null || v === undefined ? "-" : `${Number(v).toFixed(digits)}${unit}`;
}

// The robot picker: every robot that answers, with its mode and lease holder; choosing one
// releases the lease here and points this cockpit at it (nothing is sent until Take control).
let pickerItems = "";
function showRobots(s) {
  $("robot-name").textContent = s.robot_name || "";
  const items = (s.robots || []).map((r) =>
    [r.robot, `${r.robot} — ${r.mode || "no state"}, lease ${r.lease_name || "free"}${r.cameras.length ? ", video" : ""}`]);
  if (!items.some(([name]) => name === s.robot_name)) items.unshift([s.robot_name, `${s.robot_name} — not answering`]);
  const key = JSON.stringify(items);
  $("picker").hidden = !s.can_switch;
  const sel = $("robots");
  if (key !== pickerItems && document.activeElement !== sel) {
    pickerItems = key;
    sel.replaceChildren(...items.map(([name, text]) => new Option(text, name, false, name === s.robot_name)));
  }
  sel.disabled = s.page.token_required && !authorized;
}

function showStatus(s) {
  const r = s.robot, c = s.cockpit, v = s.video;
  showRobots(s);
  const mode = $("mode");
  const viewOnly = s.page.token_required && !authorized;
  $("access").textContent = viewOnly ? (token ? "view only: the control token was refused" :
    "view only: open the address the cockpit printed (…/#token=…) to drive; E-STOP works") : "";
  for (const a of CONTROLS) $(a).disabled = viewOnly;
  if (r) {
    mode.textContent = r.mode;
    mode.className = `mode ${r.mode}`;
    $("reason").textContent = r.reason || "";
    $("condition").textContent = r.condition || "";
    $("rtf").textContent = r.realtime || "";
    $("rtf").className = r.rtf_slow ? "slow" : "";
    const mine = r.lease_holder === c.source_id;
    $("lease").textContent = r.lease_holder === null ? "free" :
      `${r.lease_name || "source"} (${r.lease_holder})${mine ? " — you" : ""}, epoch ${r.lease_epoch}`;
    $("latency").textContent = `p50 ${fmt(r.latency_p50_ms)} ms, p99 ${fmt(r.latency_p99_ms)} ms`;
    $("link").textContent = `state ${fmt(r.age_ms, 0)} ms old, ${r.accepted} accepted, ${r.rejected} rejected${r.repeats ? ` (+${r.repeats} repeats)` : ""}`;
  } else {
    mode.textContent = "no robot";
    mode.className = "mode damping";
    $("reason").textContent = "no state from the robot";
    $("condition").textContent = "";
    $("rtf").textContent = "";
  }
  $("me").textContent = `source ${c.source_id}, ${c.holding ? "holding" : "not holding"}${c.estop ? ", E-STOP" : ""}`;
  $("command").textContent = c.loco ? `vx ${fmt(c.loco[0])} m/s, yaw ${fmt(c.loco[2])} rad/s, h ${fmt(c.loco[3])} m` : "-";
  $("arms").textContent = c.arms ? c.arms.map((x) => x.toFixed(2)).join(" ") : "-";
  $("rate").textContent = `${fmt(c.rate_hz, 1)} Hz (${c.sent} sent)`;
  const devs = Object.entries(c.devices || {}).map(([name, d]) =>
    d.health ? `${name}: ${d.health}` :
    `${name}: ${d.healthy ? "ok" : "NOT OK"}${d.hz !== undefined ? ` ${[].concat(d.hz).map((x) => fmt(x, 0)).join("/")} Hz` : ""}${d.error ? " " + d.error : ""}`);
  $("devices").textContent = `${c.input}, ${c.holding ? "sending" : "not sending"}${devs.length ? "; " + devs.join("; ") : ""}`;
  driveFromPage = c.input.startsWith("web");
  const sh = v.shown && v.shown.n ? `, capture→shown p50 ${fmt(v.shown.glass_to_shown_ms.p50, 1)} / p95 ${fmt(v.shown.glass_to_shown_ms.p95, 1)} ms` : "";
  const st = v.stages_ms ? ` (→encoded ${fmt(v.stages_ms.capture_to_encoded, 1)}, →received ${fmt(v.stages_ms.encoded_to_received, 1)})` : "";
  $("videostat").textContent = v.available ?
    `${fmt(v.fps, 1)} fps, capture→cockpit ${fmt(v.glass_to_decoded_ms, 1)} ms${st}${sh}, ${v.width}x${v.height}, ${v.corrupt} corrupt` :
    (v.reason || "no video");
  showStages(c.command_path);
  if (!v.available) setNoVideo(v.reason || "No video");
  // On the picture itself: how old what the operator sees is, and a warning when it falls behind.
  const age = v.shown && v.shown.n ? v.shown.glass_to_shown_ms.p50 : v.glass_to_decoded_ms;
  const behind = v.available && ((age !== undefined && age > FPV_LATE_MS) || v.fps < FPV_SLOW_FPS);
  $("videometa").textContent = v.available ? `${fmt(v.fps, 0)} fps, ${fmt(age, 0)} ms old${behind ? " — FALLING BEHIND" : ""}` : "";
  $("videometa").className = behind ? "late" : "";
}

const STAGE_NAMES = {
  sample_to_mapped: "device → mapped", mapped_to_sent: "mapped → sent", sent_to_received: "sent → robot",
  received_to_validated: "received → validated", validated_to_applied: "validated → PD target",
  sample_to_applied: "device → PD target",
};

function showStages(cp) {
  const body = $("stages");
  if (!cp || !cp.n) { body.textContent = "-"; return; }
  const rows = Object.entries(cp.stages_ms).map(([k, v]) =>
    `<tr><td>${STAGE_NAMES[k] || k}</td><td>${fmt(v.p50)}</td><td>${fmt(v.p99)}</td></tr>`).join("");
  const ev = cp.sent_to_applied_every_packet_ms;
  const every = ev && ev.n ? `<tr><td>sent → PD target, every packet</td><td>${fmt(ev.p50)}</td><td>${fmt(ev.p99)}</td></tr>` : "";
  body.innerHTML = `<table><tr><th></th><th>p50 ms</th><th>p99 ms</th></tr>${rows}${every}</table>` +
    `<small>${cp.n} echoed packets (the newest at each state), ${ev && ev.n ? ev.n : 0} applied; clock offset ` +
    `${cp.same_clock ? "0 (one clock)" : fmt(cp.clock_offset_ms, 3) + " ms"}</small>`;
}

function setNoVideo(text) {
  $("video").hidden = true;
  const nv = $("novideo");
  nv.hidden = false;
  nv.textContent = `No video${text && text !== "No video" ? ": " + text : ""}`;
}

function reportShown(seq) {
  // The first animation frame after decoding is when the picture reached the screen.
  requestAnimationFrame(() => {
    if (ws && ws.readyState === WebSocket.OPEN && seq !== null)
      ws.send(JSON.stringify({ action: "shown", seq, t_shown_ms: performance.timeOrigin + performance.now() }));
  });
}

function showOutside(blob) {
  const url = URL.createObjectURL(blob);
  const img = $("outsidevideo");
  img.onload = () => { if (outsideUrl) URL.revokeObjectURL(outsideUrl); outsideUrl = url; };
  img.src = url;
  $("outside").hidden = false;
  outsideAt = performance.now();
}

// One frame decodes at a time: a frame that comes while the one before is still loading
// waits for it (a newer one replaces it there), because setting the image's source anew
// would abort that load, and the frame before would never reach the screen.
let loading = false, waiting = null;

function showFrame(blob, seq) {
  lastFrameAt = performance.now();
  if (loading) { waiting = { blob, seq }; return; }
  loading = true;
  const url = URL.createObjectURL(blob);
  const img = $("video");
  const next = () => {
    loading = false;
    if (waiting) { const w = waiting; waiting = null; showFrame(w.blob, w.seq); }
  };
  img.onload = () => { if (frameUrl) URL.revokeObjectURL(frameUrl); frameUrl = url; reportShown(seq); next(); };
  img.onerror = () => { URL.revokeObjectURL(url); next(); };
  img.src = url;
  img.hidden = false;
  $("novideo").hidden = true;
}

function connect() {
  ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.binaryType = "blob";
  authorized = false;
  ws.onopen = () => { if (token) ws.send(JSON.stringify({ action: "auth", token })); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      const msg = JSON.parse(ev.data);
      if (msg.type === "status") { showStatus(msg); lastStatus = msg; }
      else if (msg.type === "frame") nextFrame = msg;
      else if (msg.type === "result" && msg.action === "auth") authorized = msg.ok;
      else if (msg.type === "result") $("result").textContent = `${msg.action}: ${msg.ok ? "ok" : "refused"}${msg.reason ? " — " + msg.reason : ""}`;
    } else {
      if (nextFrame && nextFrame.camera === "outside") showOutside(ev.data);
      else showFrame(ev.data, nextFrame ? nextFrame.seq : null);
      nextFrame = null;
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
let lastStatus = null;
// The height starts where the robot stands now (the C_t it applies), never a jump.
setInterval(() => { if (lastStatus && lastStatus.robot) driveTick(lastStatus.robot.loco[3]); }, 50);

setInterval(() => {
  if (performance.now() - lastFrameAt > NO_VIDEO_MS) setNoVideo("No video");
  if (performance.now() - outsideAt > NO_VIDEO_MS) $("outside").hidden = true;
}, 200);

for (const action of [...CONTROLS, "estop"]) {
  $(action).addEventListener("click", () => ws && ws.readyState === 1 && ws.send(JSON.stringify({ action })));
}
$("robots").addEventListener("change", (ev) => {
  if (ws && ws.readyState === 1) ws.send(JSON.stringify({ action: "switch", robot: ev.target.value }));
  ev.target.blur();
});
connect();
