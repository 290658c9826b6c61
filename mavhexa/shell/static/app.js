/* mavhexa live dashboard: frames from /ws into strip charts; controls back as JSON messages.
 * The frame schema and the control messages are documented in docs/dashboard.md. */
"use strict";

// The simulator parameters this page changes (ArduPilot SITL names), in one table: rename
// or re-range them here. min/max/step are the widgets' ranges; the parameter registry on the
// simulator side has the final say and refuses values outside its own range.
const PARAMS = {
  SIM_WIND_SPD:  {group: "wind",   label: "speed",          unit: "m/s", min: 0,   max: 20,  step: 0.5},
  SIM_WIND_DIR:  {group: "wind",   label: "from",           unit: "deg", min: 0,   max: 360, step: 5},
  SIM_WIND_TURB: {group: "wind",   label: "turbulence", unit: "m/s", min: 0,   max: 15,  step: 0.5},
  SIM_DIST_FN:   {group: "force",  label: "N", unit: "N",   min: -50, max: 50, step: 1},
  SIM_DIST_FE:   {group: "force",  label: "E", unit: "N",   min: -50, max: 50, step: 1},
  SIM_DIST_FD:   {group: "force",  label: "D", unit: "N",   min: -50, max: 50, step: 1},
  SIM_DIST_MN:   {group: "moment", label: "N", unit: "N m", min: -2,  max: 2,  step: 0.05},
  SIM_DIST_ME:   {group: "moment", label: "E", unit: "N m", min: -2,  max: 2,  step: 0.05},
  SIM_DIST_MD:   {group: "moment", label: "D", unit: "N m", min: -2,  max: 2,  step: 0.05},
  SIM_GPS1_NUMSATS: {group: "gps", label: "satellites", unit: "", min: 0, max: 20, step: 1},
  SIM_GPS1_HDOP:   {group: "gps", label: "HDOP", unit: "", min: 0.5, max: 10, step: 0.1},
  SIM_GPS1_JUMP_N: {group: "sensors", label: "GPS jump N", unit: "m", min: -100, max: 100, step: 1},
  SIM_GPS1_JUMP_E: {group: "sensors", label: "GPS jump E", unit: "m", min: -100, max: 100, step: 1},
  SIM_MAG1_OFS_X:  {group: "sensors", label: "compass X", unit: "mG", min: -1000, max: 1000, step: 10},
  SIM_BARO_DRIFT:  {group: "sensors", label: "baro drift", unit: "m/s", min: -1, max: 1, step: 0.05},
  SIM_ACC1_BIAS_X: {group: "sensors", label: "accel bias X", unit: "m/s²", min: -2, max: 2, step: 0.1},
  SIM_GYR1_BIAS_Z: {group: "sensors", label: "gyro bias Z", unit: "rad/s", min: -0.1, max: 0.1, step: 0.005},
};
// fleet: with several vehicles, the group can be set on all of them at once
const GROUPS = {
  wind:   {title: "Wind", note: "mean, from; Dryden turbulence W20", kind: "slider", fleet: true},
  force:  {title: "Force step", note: "disturbance force, N, NED", kind: "vector"},
  moment: {title: "Moment step", note: "disturbance moment, N m, NED axes", kind: "vector"},
  gps:    {title: "GPS", note: "fewer than 4 satellites: no fix (the EKF failsafe lands a second later)", kind: "slider"},
  sensors: {title: "Sensor faults", note: "what the estimator is fed; Zero clears them", kind: "vector"},
};

const BUFFER_S = 120;          // seconds of frames kept (charts and CSV)
const REDRAW_MS = 66;          // chart refresh period (about 15 per second)
const RECONNECT_MS = 1000;
const LOG_LINES = 8;
const PLOT_HEIGHT_PX = 165;
const DEG = 180 / Math.PI;
const TRAIL_S = 60;            // seconds of positions kept per vehicle on the map
const TRAIL_POINTS = 600;      // and never more points than this (the server sends 5 per s)
const MAP_MIN_SPAN_M = 20;     // the map shows at least this many metres across
const MAP_PICK_PX = 24;        // a click this close to a vehicle selects it
const MAP_LABELS_MAX = 40;     // vehicles labelled by system id (all of them, up to this many)

// ---------------------------------------------------------------- colours and series helpers

const C = {
  n: "#ff6b6b", e: "#51cf66", d: "#4dabf7", meas: "#ffd43b", sp: "#ced4da", ref: "#868e96",
  u: "#da77f2", axis: "#aeb4bb", grid: "#2b3037", text: "#e9ecef",
  rotors: ["#ff6b6b", "#ffa94d", "#ffd43b", "#51cf66", "#4dabf7", "#cc5de8", "#f783ac", "#20c997"],
};
const NED = [["N", C.n], ["E", C.e], ["D", C.d]];

/** A getter for component i of vector key (times scale), or null when the vector is null. */
const vec = (key, i, scale = 1) => (f) => (f[key] == null ? null : f[key][i] * scale);
/** A getter for a scalar key (times scale), or null. */
const num = (key, scale = 1) => (f) => (f[key] == null ? null : f[key] * scale);

const line = (label, get, stroke, extra = {}) => ({label, get, stroke, width: 1.6, ...extra});
const dashed = {dash: [6, 4], width: 1.4};

/** The rotor speeds of a frame of ``count`` rotors (the hello message says how many). */
function rotorChart(count) {
  return {title: "Rotor speeds (rad/s)", y: "rad/s", span: 20, digits: 1, rotors: count, series:
    Array.from({length: count}, (_, i) =>
      line(`ω${i + 1}`, vec("omega_rad_s", i), C.rotors[i % C.rotors.length], {width: 1.3}))};
}

/** Component i of estKey less truthKey's, or null; ``angle``: radians wrapped, in degrees. */
const error = (estKey, truthKey, i, angle = false) => (f) => {
  if (f[estKey] == null || f[truthKey] == null) return null;
  const d = f[estKey][i] - f[truthKey][i];
  return angle ? Math.atan2(Math.sin(d), Math.cos(d)) * DEG : d;
};

/** Truth (solid) and estimate (dashed) per NED axis. */
function truthVsEstimate(truthKey, estKey) {
  return [...NED.map(([a, c], i) => line(`${a} true`, vec(truthKey, i), c)),
          ...NED.map(([a, c], i) => line(`${a} est`, vec(estKey, i), c, dashed))];
}

/** An Euler angle (deg) vs its set point, with its U (rad/s^2) on the right axis. */
function attitude(title, i, uLabel) {
  const series = [line(`${title.toLowerCase()}`, vec("att_rad", i, DEG), C.meas),
                  line("set point", vec("att_sp_rad", i, DEG), C.sp, dashed)];
  if (i === 2) series.push(line("target", num("yaw_sp_rad", DEG), C.ref, {dash: [2, 3], width: 1.2}));
  series.push(line(uLabel, vec("u_ang_rad_s2", i), C.u, {scale: "y2", width: 1.2}));
  return {title: `${title} (deg) and ${uLabel} (rad/s²)`, y: "deg", y2: "rad/s²", span: 2, span2: 0.5, series};
}

// The charts, in reading order: what the vehicle does, then why (disturbances, control).
const CHARTS = [
  {title: "Altitude (m) and U_z (m/s²)", y: "m", y2: "m/s²", span: 1, span2: 1, series: [
    line("altitude", vec("pos_ned_m", 2, -1), C.meas),
    line("set point", vec("pos_sp_ned_m", 2, -1), C.sp, dashed),
    line("reference", vec("pos_ref_ned_m", 2, -1), C.ref, {width: 1.2}),
    line("U_z", vec("u_thrust_ned_m_s2", 2), C.u, {scale: "y2", width: 1.2})]},
  {title: "Horizontal position (m, NED)", y: "m", span: 0.5, digits: 3, series: [
    line("N", vec("pos_ned_m", 0), C.n), line("E", vec("pos_ned_m", 1), C.e),
    line("N set point", vec("pos_sp_ned_m", 0), C.n, dashed),
    line("E set point", vec("pos_sp_ned_m", 1), C.e, dashed)]},
  rotorChart(C.rotors.length),
  attitude("Roll", 0, "U_p"),
  attitude("Pitch", 1, "U_q"),
  attitude("Yaw", 2, "U_r"),
  {title: "Wind (m/s, NED)", y: "m/s", span: 1, series:
    NED.map(([a, c], i) => line(a, vec("wind_ned_m_s", i), c))},
  {title: "Linear disturbance (m/s², NED): truth vs estimate", y: "m/s²", span: 0.5, digits: 3,
    series: truthVsEstimate("dist_acc_ned_m_s2", "dist_acc_est_ned_m_s2")},
  {title: "Angular disturbance (rad/s²): truth vs estimate", y: "rad/s²", span: 0.5, digits: 3,
    series: truthVsEstimate("dist_ang_rad_s2", "dist_ang_est_rad_s2")},
  {title: "Sliding surfaces, position (m/s)", y: "m/s", span: 0.2, series:
    ["S_x", "S_y", "S_z"].map((s, i) => line(s, vec("surface_pos_m_s", i), NED[i][1]))},
  {title: "Sliding surfaces, attitude (rad/s)", y: "rad/s", span: 0.2, series:
    ["S_roll", "S_pitch", "S_yaw"].map((s, i) => line(s, vec("surface_att_rad_s", i), NED[i][1]))},
  {title: "Velocity (m/s, NED) vs reference", y: "m/s", span: 0.5, series: [
    ...NED.map(([a, c], i) => line(a, vec("vel_ned_m_s", i), c)),
    ...NED.map(([a, c], i) => line(`${a} ref`, vec("vel_ref_ned_m_s", i), c, dashed))]},
  {title: "Estimate − truth: position (m, NED) and attitude (deg)", y: "m", y2: "deg", span: 0.1,
    span2: 0.1, digits: 3, series: [
    ...NED.map(([a, c], i) => line(a, error("pos_est_ned_m", "pos_ned_m", i), c)),
    ...["roll", "pitch", "yaw"].map((a, i) =>
      line(a, error("att_est_rad", "att_rad", i, true), C.rotors[4 + i], {scale: "y2", width: 1.2}))]},
];

// ---------------------------------------------------------------- state

const state = {
  frames: [],          // received frames, oldest first, at most BUFFER_S of simulation time
  latest: null,        // the newest frame
  status: null,        // the newest frame or status message
  params: {},          // parameter values as the simulator last reported them
  lastSeq: null,
  dropped: 0,          // frames the server dropped for this page (gaps in seq)
  received: 0,
  fps: 0,
  redraws: 0,
  windowS: 20,
  dirty: false,
  ws: null,
  nextId: 1,
  pending: {},         // request id -> what the log should say
  sysid: null,         // the vehicle watched (from the first frame, then from select's ack)
  sysids: [],          // every vehicle (from the fleet messages; empty with one vehicle)
  fleet: null,         // the newest fleet message
  trails: new Map(),   // sysid -> [[time_s, north_m, east_m], ...], the last TRAIL_S
  mapDirty: false,
  mapDraws: 0,
  mapMarkers: [],      // where the last map drew each vehicle: {sysid, x, y} in CSS pixels
};
window.mavhexa = state;  // for people at the console, and for the browser test

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------- websocket

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  state.ws = ws;
  setBadge("h-link", "connecting…", "");
  ws.onopen = () => {
    setBadge("h-link", "● live", "ok");
    send({type: "get_params", names: Object.keys(PARAMS)}, null);
  };
  ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  ws.onclose = () => {
    setBadge("h-link", "○ disconnected", "alarm");
    setTimeout(connect, RECONNECT_MS);
  };
}

/** Send a control message; ``note`` is logged when the simulator acknowledges it. */
function send(msg, note) {
  if (!state.ws || state.ws.readyState !== WebSocket.OPEN) {
    log("not connected: " + (note || msg.type), "error");
    return;
  }
  msg.id = state.nextId++;
  state.pending[msg.id] = note;
  state.ws.send(JSON.stringify(msg));
}

function onMessage(m) {
  switch (m.type) {
    case "frame": onFrame(m); break;
    case "status": if (isWatched(m)) state.status = m; break;
    case "fleet": onFleet(m); break;
    case "hello": $("rate-hz").value = String(m.frame_rate_hz); setRotorCount(m.rotor_count); break;
    case "params": delete state.pending[m.id];
      Object.entries(m.values).forEach(([k, v]) => showParam(k, v));
      if (m.unknown.length) log("simulator lacks " + m.unknown.join(", "), "error");
      break;
    case "param": showParam(m.name, m.value); log(`${m.name} = ${fmt(m.value)}`, "param"); break;
    case "ack": {
      const note = state.pending[m.id];
      delete state.pending[m.id];
      if (m.request === "select") watch(m.sysid, m.rotor_count);
      if (note) log(note, "ok");
      break;
    }
    case "error": delete state.pending[m.id]; log(m.error, "error"); break;
  }
}

/** Whether a frame or status is about the vehicle watched (not one from before a select). */
function isWatched(m) {
  return state.sysid === null || m.sysid == null || m.sysid === state.sysid;
}

function onFrame(f) {
  if (state.sysid === null) state.sysid = f.sysid;
  if (!isWatched(f)) return;
  const frames = state.frames;
  const last = state.latest;
  if (last && f.time_s < last.time_s) frames.length = 0;  // reset: time went back
  if (state.lastSeq !== null && f.seq > state.lastSeq + 1) state.dropped += f.seq - state.lastSeq - 1;
  state.lastSeq = f.seq;
  frames.push(f);
  state.latest = state.status = f;
  state.received++;
  if (frames.length % 256 === 0) {
    const keep = lowerBound(frames, f.time_s - BUFFER_S);
    if (keep > 0) frames.splice(0, keep);
  }
  state.dirty = true;
}

/** Index of the first frame at or after time t (frames sorted by time_s). */
function lowerBound(frames, t) {
  let lo = 0, hi = frames.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (frames[mid].time_s < t) lo = mid + 1; else hi = mid;
  }
  return lo;
}

// ---------------------------------------------------------------- the fleet

/** The selection acknowledged: from now on the page is about vehicle ``sysid``. */
function watch(sysid, rotorCount) {
  state.sysid = sysid;
  $("vehicle").value = String(sysid);
  state.frames.length = 0;
  state.latest = null;
  state.lastSeq = null;
  state.status = null;
  setRotorCount(rotorCount);
  send({type: "get_params", names: Object.keys(PARAMS)}, null);
  state.dirty = state.mapDirty = true;
}

function onFleet(m) {
  if (m.sysids.join() !== state.sysids.join()) setVehicles(m.sysids);
  state.fleet = m;
  const t = m.time_s;
  m.sysids.forEach((id, i) => {
    const trail = state.trails.get(id);
    if (trail.length && t < trail[trail.length - 1][0]) trail.length = 0;  // time went back
    trail.push([t, m.pos_ned_m[i][0], m.pos_ned_m[i][1]]);
    let old = 0;
    while (old < trail.length && trail[old][0] < t - TRAIL_S) old++;
    trail.splice(0, Math.max(old, trail.length - TRAIL_POINTS));
  });
  state.mapDirty = true;
}

/** The vehicles of the fleet: the selector's choices, a trail each; the fleet's widgets show. */
function setVehicles(sysids) {
  state.sysids = sysids.slice();
  const sel = $("vehicle");
  sel.replaceChildren(...sysids.map((id) => new Option(`${id}`, String(id))));
  if (state.sysid !== null) sel.value = String(state.sysid);
  const trails = new Map(sysids.map((id) => [id, state.trails.get(id) || []]));
  state.trails = trails;
  $("map-origin").textContent = sysids[0];
  document.querySelectorAll(".fleet-only").forEach((el) => { el.hidden = sysids.length < 2; });
}

function select(sysid) {
  if (sysid !== state.sysid) send({type: "select", sysid}, `watching vehicle ${sysid}`);
}

/** A step of 1, 2 or 5 times a power of ten: about ``target`` metres. */
function niceStep(target) {
  const p = 10 ** Math.floor(Math.log10(target));
  return [1, 2, 5, 10].map((k) => k * p).find((s) => s >= target);
}

/** The top view: north up, east right, equal scales; trails, then the vehicles on top. */
function drawMap() {
  if (!state.mapDirty || !state.fleet || state.sysids.length < 2) return;
  state.mapDirty = false;
  const canvas = $("map");
  const w = canvas.clientWidth, h = canvas.clientHeight, dpr = window.devicePixelRatio || 1;
  if (!w || !h) return;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  let minN = Infinity, maxN = -Infinity, minE = Infinity, maxE = -Infinity;
  for (const trail of state.trails.values()) {
    for (const [, n, e] of trail) {
      minN = Math.min(minN, n); maxN = Math.max(maxN, n);
      minE = Math.min(minE, e); maxE = Math.max(maxE, e);
    }
  }
  const cn = (minN + maxN) / 2, ce = (minE + maxE) / 2, pad = 28;
  const span = Math.max(maxN - minN, maxE - minE, MAP_MIN_SPAN_M) * 1.15;
  const scale = Math.min(w - 2 * pad, h - 2 * pad) / span;  // px per metre
  const x = (e) => w / 2 + (e - ce) * scale;
  const y = (n) => h / 2 - (n - cn) * scale;
  // grid: a line every nice step, labelled in metres
  const step = niceStep(80 / scale);
  ctx.strokeStyle = C.grid; ctx.fillStyle = C.axis; ctx.lineWidth = 1; ctx.font = "10px sans-serif";
  for (let e = Math.ceil((ce - w / 2 / scale) / step) * step; x(e) < w; e += step) {
    ctx.beginPath(); ctx.moveTo(x(e), 0); ctx.lineTo(x(e), h); ctx.stroke();
    ctx.fillText(`E ${+e.toFixed(3)}`, x(e) + 2, h - 3);
  }
  for (let n = Math.ceil((cn - h / 2 / scale) / step) * step; y(n) > 0; n += step) {
    ctx.beginPath(); ctx.moveTo(0, y(n)); ctx.lineTo(w, y(n)); ctx.stroke();
    ctx.fillText(`N ${+n.toFixed(3)}`, 2, y(n) - 2);
  }
  const colour = (i) => C.rotors[i % C.rotors.length];
  ctx.lineWidth = 1.4;
  ctx.globalAlpha = 0.55;
  state.sysids.forEach((id, i) => {
    const trail = state.trails.get(id);
    ctx.strokeStyle = colour(i);
    ctx.beginPath();
    trail.forEach(([, n, e], k) => (k ? ctx.lineTo(x(e), y(n)) : ctx.moveTo(x(e), y(n))));
    ctx.stroke();
  });
  ctx.globalAlpha = 1;
  const markers = [];
  const labels = state.sysids.length <= MAP_LABELS_MAX;
  state.fleet.sysids.forEach((id, i) => {
    const [n, e] = state.fleet.pos_ned_m[i];
    const px = x(e), py = y(n), watched = id === state.sysid;
    markers.push({sysid: id, x: px, y: py});
    ctx.fillStyle = colour(i);
    ctx.beginPath(); ctx.arc(px, py, watched ? 6 : 4, 0, 2 * Math.PI); ctx.fill();
    if (watched) {
      ctx.strokeStyle = C.text; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(px, py, 9, 0, 2 * Math.PI); ctx.stroke();
    }
    if (labels || watched) {
      ctx.fillStyle = watched ? C.text : C.axis;
      ctx.fillText(String(id), px + 8, py - 8);
    }
  });
  state.mapMarkers = markers;
  state.mapDraws++;
}

/** A click on the map: the nearest vehicle within MAP_PICK_PX is selected. */
function pickOnMap(ev) {
  const r = $("map").getBoundingClientRect();
  const cx = ev.clientX - r.left, cy = ev.clientY - r.top;
  let best = null, bestD = MAP_PICK_PX;
  for (const m of state.mapMarkers) {
    const d = Math.hypot(m.x - cx, m.y - cy);
    if (d < bestD) { best = m; bestD = d; }
  }
  if (best) select(best.sysid);
}

// ---------------------------------------------------------------- header

function setBadge(id, text, cls) {
  const el = $(id);
  el.textContent = text;
  el.className = "badge " + (el.classList.contains("mode") ? "mode " : "") + cls;
}

function fmt(v, digits = 2) {
  return v == null ? "—" : Number(v).toFixed(digits);
}

function updateHeader() {
  const s = state.status;
  if (!s) return;
  $("h-mode").textContent = s.mode ?? "—";
  setBadge("h-armed", s.armed ? "ARMED" : "DISARMED", s.armed ? "armed" : "");
  setBadge("h-landed", s.landed ? "LANDED" : "FLYING", s.landed ? "" : "ok");
  setBadge("h-gcs", s.gcs_connected ? "GCS connected" : "no GCS", s.gcs_connected ? "ok" : "");
  const pct = s.battery_pct ?? 0;
  $("h-battery-text").textContent = `${fmt(s.battery_v, 1)} V · ${fmt(pct, 0)} %`;
  const fill = $("h-battery-fill");
  fill.style.width = `${Math.max(0, Math.min(100, pct))}%`;
  fill.className = "battery-fill " + (pct > 50 ? "ok" : pct > 20 ? "warn" : "alarm");
  $("h-paused").hidden = !s.paused;
  $("pause").textContent = s.paused ? "Resume" : "Pause";
  $("h-rtf").textContent = fmt(s.rtf);
  $("h-overruns").textContent = s.tick_overruns ?? "—";
  const f = state.latest;
  if (f) {
    $("h-time").textContent = fmt(f.time_s, 1);
    const failed = f.failed_rotors || [];
    $("h-failed").hidden = failed.length === 0;
    $("h-failed").textContent = "ROTOR " + failed.map((i) => i + 1).join(", ") + " FAILED";
    $("h-saturated").hidden = !f.mixer_saturated;
    const sel = $("fail-rotor");
    if (document.activeElement !== sel) sel.value = String(failed.length ? failed[0] : -1);
    if (document.activeElement !== $("rate-hz")) $("rate-hz").value = String(f.frame_rate_hz);
  }
  const vehicle = $("vehicle");
  if (state.sysid !== null && document.activeElement !== vehicle) vehicle.value = String(state.sysid);
  $("h-fps").textContent = fmt(state.fps, 0);
  $("h-dropped").textContent = state.dropped;
}

// ---------------------------------------------------------------- charts

/** A y-range of at least ``span`` around the data, padded, so noise does not fill the plot.
 *  ``band`` "top" or "bottom" keeps the data in that half of the plot (two axes, no overlap). */
function rangeWithSpan(span, band = "all") {
  return (u, min, max) => {
    const mid = min == null || max == null ? 0 : (min + max) / 2;
    const half = min == null || max == null ? span / 2 : Math.max((max - min) / 2 * 1.1, span / 2);
    if (band === "top") return [mid - 3.4 * half, mid + 1.1 * half];
    if (band === "bottom") return [mid - 1.1 * half, mid + 3.4 * half];
    return [mid - half, mid + half];
  };
}

/** An axis tick filter: only the ticks in the upper (or lower) half of the scale. */
function ticksIn(scale, upper) {
  return (u, splits) => {
    const {min, max} = u.scales[scale];
    const half = min + (max - min) / 2;
    return splits.map((v) => ((upper ? v >= half : v <= half) ? v : null));
  };
}

function axis(label, extra = {}) {
  return {label, stroke: C.axis, grid: {stroke: C.grid, width: 1}, ticks: {stroke: C.grid, width: 1},
          labelSize: 18, size: 52, ...extra};
}

function makeChart(def, parent, before = null) {
  const cell = document.createElement("div");
  cell.className = "chart";
  parent.insertBefore(cell, before);
  const scales = {x: {time: false, range: (u, min, max) => [max - state.windowS, max]},
                  y: {range: rangeWithSpan(def.span, def.y2 ? "top" : "all")}};
  const axes = [axis("simulation time (s)", {size: 36}), axis(def.y, def.y2 ? {filter: ticksIn("y", true), space: 14} : {})];
  if (def.y2) {  // the signal in the upper half, its control effort in the lower half
    scales.y2 = {range: rangeWithSpan(def.span2, "bottom")};
    axes.push(axis(def.y2, {scale: "y2", side: 1, grid: {show: false}, filter: ticksIn("y2", false),
                                      space: 14}));
  }
  const opts = {
    title: def.title, width: 400, height: PLOT_HEIGHT_PX, scales, axes,
    series: [{label: "t (s)", value: (u, v) => fmt(v, 2)},
             ...def.series.map((s) => ({label: s.label, stroke: s.stroke, width: s.width,
                                        dash: s.dash, scale: s.scale || "y",
                                        value: (u, v) => fmt(v, def.digits ?? 2),
                                        points: {show: false}}))],
    legend: {live: true},
    cursor: {drag: {x: false, y: false}},
  };
  const u = new uPlot(opts, [[], ...def.series.map(() => [])], cell);
  const observer = new ResizeObserver(() => u.setSize({width: cell.clientWidth, height: PLOT_HEIGHT_PX}));
  observer.observe(cell);
  return {def, u, cell, observer};
}

function redraw() {
  const frames = state.frames;
  if (!state.dirty || frames.length === 0) return;
  state.dirty = false;
  const tEnd = frames[frames.length - 1].time_s;
  const view = frames.slice(lowerBound(frames, tEnd - state.windowS));
  const t = view.map((f) => f.time_s);
  for (const chart of state.charts) {
    chart.u.setData([t, ...chart.def.series.map((s) => view.map(s.get))]);
    if (chart.u.cursor.left == null || chart.u.cursor.left < 0) chart.u.setLegend({idx: t.length - 1});
  }
  state.redraws++;
}

// ---------------------------------------------------------------- controls

function showParam(name, value) {
  state.params[name] = value;
  const input = document.querySelector(`[data-param="${name}"]`);
  if (!input || document.activeElement === input) return;
  input.value = value;
  const out = document.querySelector(`[data-param-value="${name}"]`);
  if (out) out.textContent = fmt(value, 1);
}

/** Set a parameter on the vehicle watched, or on every vehicle when its group says so. */
function setParam(name, value) {
  const all = GROUPS[PARAMS[name].group].fleet && state.sysids.length > 1
    && $(`${PARAMS[name].group}-all`).checked;
  send({type: all ? "set_fleet_param" : "set_param", name, value: Number(value)},
       `${name} = ${fmt(value)} ${PARAMS[name].unit}` + (all ? " on every vehicle" : ""));
}

function buildParamControls() {
  const root = $("param-panels");
  for (const [group, g] of Object.entries(GROUPS)) {
    const panel = document.createElement("div");
    panel.className = "group";
    panel.innerHTML = `<h2>${g.title} <small>${g.note}</small></h2>`;
    if (g.fleet) {
      const all = document.createElement("label");
      all.className = "fleet-only";
      all.hidden = true;
      all.title = "set these on every vehicle, not only the one watched";
      const box = Object.assign(document.createElement("input"), {type: "checkbox", id: `${group}-all`});
      all.append(box, " all vehicles");
      panel.appendChild(all);
    }
    const names = Object.keys(PARAMS).filter((n) => PARAMS[n].group === group);
    const box = document.createElement("div");
    box.className = g.kind === "vector" ? "row3" : "sliders";
    for (const name of names) {
      const p = PARAMS[name];
      const label = document.createElement("label");
      label.title = name;
      const input = document.createElement("input");
      Object.assign(input, {type: g.kind === "slider" ? "range" : "number", min: p.min, max: p.max,
                            step: p.step, value: 0});
      input.dataset.param = name;
      if (g.kind === "slider") {
        const out = document.createElement("output");
        out.dataset.paramValue = name;
        out.textContent = "0.0";
        input.addEventListener("input", () => { out.textContent = fmt(input.value, 1); });
        input.addEventListener("change", () => setParam(name, input.value));
        label.append(`${p.label} `, input, out, ` ${p.unit}`);
      } else {
        label.append(`${p.label} `, input);
      }
      box.appendChild(label);
    }
    panel.appendChild(box);
    if (g.kind === "vector") {
      const row = document.createElement("div");
      row.className = "row";
      const apply = button("Apply step", "primary", () => names.forEach((n) =>
        setParam(n, document.querySelector(`[data-param="${n}"]`).value)));
      const zero = button("Zero", "", () => names.forEach((n) => setParam(n, 0)));
      apply.id = `${group}-apply`;
      row.append(apply, zero);
      panel.appendChild(row);
    }
    root.appendChild(panel);
  }
}

function button(text, cls, onclick) {
  const b = document.createElement("button");
  b.textContent = text;
  b.className = cls;
  b.addEventListener("click", onclick);
  return b;
}

function bindControls() {
  $("gust").addEventListener("click", () => {
    const v = ["gust-n", "gust-e", "gust-d"].map((id) => Number($(id).value));
    const duration = Number($("gust-duration").value);
    send({type: "command", action: "gust", vector_ned_n: v, duration_s: duration},
         `gust [${v.join(", ")}] N for ${duration} s`);
  });
  const sel = $("fail-rotor");
  setRotorCount(C.rotors.length);
  sel.addEventListener("change", () => {
    const index = Number(sel.value);
    send({type: "command", action: "fail_rotor", index},
         index < 0 ? "all rotors working" : `rotor ${index + 1} failed`);
  });
  $("pause").addEventListener("click", () => {
    const action = state.status && state.status.paused ? "resume" : "pause";
    send({type: "command", action}, action === "pause" ? "paused" : "resumed");
  });
  $("reset").addEventListener("click", () => send({type: "command", action: "reset"}, "reset"));
  $("window-s").addEventListener("change", (e) => { state.windowS = Number(e.target.value); state.dirty = true; });
  $("rate-hz").addEventListener("change", (e) =>
    send({type: "set_rate", rate_hz: Number(e.target.value)}, `frames at ${e.target.value} Hz`));
  $("csv").addEventListener("click", () => downloadCsv(Number($("csv-seconds").value)));
  $("vehicle").addEventListener("change", (e) => select(Number(e.target.value)));
  $("map").addEventListener("click", pickOnMap);
  new ResizeObserver(() => { state.mapDirty = true; }).observe($("map"));
}

/** The frame's rotor count: the fail-rotor choices (none, rotor 1..count: 1-based on the
 *  page, index 0.. on the wire) and the rotor speed chart's series. */
function setRotorCount(count) {
  const sel = $("fail-rotor");
  while (sel.options.length > 1) sel.remove(1);
  for (let i = 0; i < count; i++) sel.add(new Option(`rotor ${i + 1}`, String(i)));
  const i = (state.charts || []).findIndex((c) => c.def.rotors !== undefined);
  if (i < 0 || state.charts[i].def.rotors === count) return;
  const old = state.charts[i];
  state.charts[i] = makeChart(rotorChart(count), old.cell.parentNode, old.cell);
  old.observer.disconnect();
  old.u.destroy();
  old.cell.remove();
  state.dirty = true;
}

function log(text, cls) {
  const li = document.createElement("li");
  li.className = cls;
  const t = state.latest ? `${fmt(state.latest.time_s, 1)} s ` : "";
  li.textContent = t + text;
  const list = $("log");
  list.prepend(li);
  while (list.children.length > LOG_LINES) list.lastChild.remove();
}

// ---------------------------------------------------------------- CSV

/** The last ``seconds`` of frames as CSV text: one column per scalar, key[i] per component. */
function framesToCsv(frames) {
  if (frames.length === 0) return "";
  const first = frames[0];
  const cols = [];
  for (const [key, v] of Object.entries(first)) {
    if (key === "type") continue;
    if (Array.isArray(v) && key !== "failed_rotors") v.forEach((_, i) => cols.push([key, i]));
    else cols.push([key, null]);
  }
  const cell = (f, [key, i]) => {
    let v = f[key];
    if (i !== null) v = v == null ? null : v[i];
    if (Array.isArray(v)) v = v.join(" ");
    return v == null ? "" : String(v);
  };
  const header = cols.map(([key, i]) => (i === null ? key : `${key}[${i}]`)).join(",");
  return [header, ...frames.map((f) => cols.map((c) => cell(f, c)).join(","))].join("\n") + "\n";
}

function downloadCsv(seconds) {
  const frames = state.frames;
  if (!frames.length) { log("no frames to save yet", "error"); return; }
  const tEnd = frames[frames.length - 1].time_s;
  const part = frames.slice(lowerBound(frames, tEnd - seconds));
  const blob = new Blob([framesToCsv(part)], {type: "text/csv"});
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `mavhexa-${fmt(part[0].time_s, 1)}-${fmt(tEnd, 1)}s.csv`;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  log(`saved ${part.length} frames (${fmt(tEnd - part[0].time_s, 1)} s) as CSV`, "ok");
}
state.framesToCsv = framesToCsv;

// ---------------------------------------------------------------- start

function start() {
  buildParamControls();
  bindControls();
  const grid = $("charts");
  state.charts = CHARTS.map((def) => makeChart(def, grid));
  let count = 0, since = performance.now();
  setInterval(() => {
    redraw();
    drawMap();
    updateHeader();
    const now = performance.now();
    if (now - since >= 1000) {
      state.fps = (state.received - count) * 1000 / (now - since);
      count = state.received;
      since = now;
    }
  }, REDRAW_MS);
  connect();
}

start();
