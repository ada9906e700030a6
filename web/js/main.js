// The dashboard's entry point: wires the store, the stream and the views together, and owns
// the always-visible emergency stop, the connection state and the access-token dialog.

import { api, getToken, setToken, streamUrl } from "./api.js";
import { BidsView } from "./bids.js";
import { ContractError, parseFleetRobot, parseFleetStop, parseMessage, parseRobot, parseTask } from "./contract.js";
import { esc, num, taskTitle } from "./format.js";
import { TaskForm } from "./form.js";
import { loadRest, loadWinners, refreshMap, refreshTime } from "./loading.js";
import { MapView } from "./mapview.js";
import { contractBroken, contractErrors, toast } from "./notices.js";
import { RobotsView } from "./robots.js";
import { Store } from "./store.js";
import { Stream } from "./stream.js";
import { TasksView } from "./tasks.js";
import { WinnersChart } from "./winners.js";

const $ = (id) => document.getElementById(id);
const store = new Store();

// ---- token dialog ---------------------------------------------------------------------------
const dialog = $("token-dialog");
function askToken(reason) {
  if (dialog.open) return;
  $("token-reason").textContent = reason || "This server requires an access token to command the robot and watch its stream.";
  $("token-input").value = getToken();
  // Not modal: the emergency stop must stay usable while the dialog is open.
  dialog.show();
  $("token-input").focus();
}
$("token-button").addEventListener("click", () => askToken("Enter the access token for this server (ABBRA_API_TOKEN)."));
$("token-cancel").addEventListener("click", () => dialog.close());
$("token-clear").addEventListener("click", () => {
  setToken("");
  dialog.close();
  stream.restart();
  toast("Token forgotten");
});
$("token-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  setToken($("token-input").value.trim());
  dialog.close();
  stream.restart();
  toast("Token saved", "ok");
});

// ---- views ----------------------------------------------------------------------------------
const mapView = new MapView($("map"), store, {
  onClick: (p) => form.mapClicked(p),
  onHover: (p) => {
    const el = $("map-cursor");
    el.hidden = !p;
    if (p) el.textContent = `${p.x.toFixed(1)}, ${p.y.toFixed(1)} m`;
  },
});
$("zoom-in").addEventListener("click", () => mapView.vp.zoomAt(mapView.cssW / 2, mapView.cssH / 2, 1.6));
$("zoom-out").addEventListener("click", () => mapView.vp.zoomAt(mapView.cssW / 2, mapView.cssH / 2, 1 / 1.6));
$("zoom-fit").addEventListener("click", () => mapView.vp.fit());
const chart = new WinnersChart($("winners"), store, { scrub: $("winners-scrub"), at: $("winners-at"), live: $("winners-live") });
const bids = new BidsView($("resource-tabs"), $("bids"), store);
const tasks = new TasksView(
  { list: $("task-list"), empty: $("tasks-empty"), count: $("task-count"), holders: $("holders"), filter: $("task-filter") },
  store,
  {
    onCancel: async (id, btn) => {
      try {
        const task = parseTask(await api(`api/v1/tasks/${encodeURIComponent(id)}`, { method: "DELETE" }), store.fleet);
        store.mergeRestTask(task);
        toast(`Cancelled ${taskTitle(task)}`);
      } catch (err) {
        btn.disabled = false;
        if (err.name === "AuthRequired") askToken(err.message);
        else toast(`Cancel failed: ${err.message}`, "bad");
      }
    },
  },
);
const robotsView = new RobotsView({ card: $("robots-card"), list: $("robot-list"), count: $("robot-count"), horizon: $("robots-horizon") }, store, { onStop: robotStop });
const form = new TaskForm(store, mapView, {
  onCreated: (task) => store.mergeRestTask(task),
  onAuth: (msg) => askToken(msg),
  toast,
});
window.abbra = { store, mapView, chart, form, robotsView, contractErrors }; // for the browser tests and curious people
$("window-group").addEventListener("change", (ev) => {
  chart.windowS = Number(ev.target.value);
  chart.draw();
});

// ---- connection, mode, e-stop ---------------------------------------------------------------
let conn = { state: "connecting", retryAt: null };
let estopBusy = false;

function renderStatus() {
  const pill = $("conn-pill");
  const mode = store.mode();
  const live = conn.state === "live";
  const secs = conn.retryAt ? Math.max(0, Math.ceil((conn.retryAt - Date.now()) / 1000)) : 0;
  const connText = {
    connecting: "Connecting…",
    live: "Live",
    reconnecting: secs > 0 ? `Reconnecting in ${secs} s` : "Reconnecting…",
    auth: "Token needed",
  }[conn.state];
  pill.dataset.state = conn.state;
  $("conn-text").textContent = connText;
  document.body.dataset.conn = conn.state;

  const mp = $("mode-pill");
  mp.dataset.mode = mode ?? "unknown";
  $("mode-text").textContent = modeText(mode);
  document.body.dataset.mode = mode ?? "unknown";

  const btn = $("estop");
  const stopped = mode === "estopped";
  btn.dataset.state = estopBusy ? "busy" : stopped ? "stopped" : "ready";
  if (!estopBusy) $("estop-text").textContent = stopped ? "Release" : "Emergency stop";
  btn.title = stopped ? "Let the auctions drive the robot again" : "Stop the robot now (POST robot/estop)";

  let banner = null;
  if (mode === "estopped") {
    const who = store.fleet ? "every robot is halted and stays" : "the robot is halted and stays";
    banner = { kind: "stop", text: `Emergency stop engaged — ${who} stopped until released.`, action: "Release", run: release };
  }
  else if (mode === "fault") {
    const why = store.robot?.fault;
    banner = { kind: "stop", text: `Robot fault${why ? `: ${why}` : ""} — the robot is stopped.` };
  }
  if (conn.state === "reconnecting" && !banner) banner = { kind: "warn", text: `Connection lost — ${connText.toLowerCase()}. The view is frozen at the last known state.`, action: "Retry now", run: () => stream.retryNow() };
  if (conn.state === "auth" && !banner) banner = { kind: "warn", text: "The server refused the live stream: an access token is needed.", action: "Enter token", run: () => askToken() };
  const b = $("banner");
  b.hidden = !banner;
  if (banner) {
    b.dataset.kind = banner.kind;
    $("banner-text").textContent = banner.text;
    const a = $("banner-action");
    a.hidden = !banner.action;
    a.textContent = banner.action ?? "";
    a.onclick = banner.run ?? null;
  }
  const overlay = $("map-overlay");
  overlay.hidden = live;
  overlay.textContent = conn.state === "auth" ? "Token needed" : conn.state === "connecting" ? "Connecting…" : connText;
}

async function estop() {
  await robotAction("estop", "Stopping…", "Emergency stop engaged", "estopped");
}
async function release() {
  await robotAction("release", "Releasing…", "Released: the auctions drive the robot again", "running");
}
async function robotAction(verb, busyText, doneText, mode) {
  if (estopBusy) return;
  estopBusy = true;
  $("estop-text").textContent = busyText;
  renderStatus();
  try {
    const res = await api(`api/v1/robot/${verb}`, { method: "POST" });
    try {
      if (store.fleet) store.fleetMode = parseFleetStop(res).mode;
      else store._setRobot(parseRobot(res));
    } catch (err) {
      contractBroken(`the ${verb} answer`, err);
      if (store.fleet) store.fleetMode = mode;
      else if (store.robot) store._setRobot({ ...store.robot, mode });
    }
    store._changed("robot");
    if (verb !== "estop") toast(doneText, "ok"); // the stop has its own banner
  } catch (err) {
    if (err.name === "AuthRequired") askToken(err.message);
    toast(`${verb === "estop" ? "EMERGENCY STOP NOT SENT" : "Release failed"}: ${err.message}`, "bad");
  } finally {
    estopBusy = false;
    renderStatus();
  }
}
$("estop").addEventListener("click", () => (store.mode() === "estopped" ? release() : estop()));

function modeText(mode) {
  const base = { running: "Running", estopped: "E-stopped", fault: "Fault" }[mode] ?? "Robot —";
  if (!store.fleet) return base;
  const robots = [...store.robots.values()];
  const lost = robots.filter((r) => !r.alive).length;
  return `${base} · ${robots.length} robot${robots.length === 1 ? "" : "s"}${lost ? ` · ${lost} lost` : ""}`;
}

/** One robot of a fleet: stop or release it alone. */
async function robotStop(id, verb, btn) {
  try {
    const res = await api(`api/v1/robots/${encodeURIComponent(id)}/${verb}`, { method: "POST" });
    store._setRobot(parseFleetRobot(res));
    store._changed("robot");
  } catch (err) {
    if (err instanceof ContractError) contractBroken(`the ${id} ${verb} answer`, err);
    else if (err.name === "AuthRequired") askToken(err.message);
    toast(`${id}: ${verb === "estop" ? "STOP NOT SENT" : "release failed"}: ${err.message}`, "bad");
  } finally {
    btn.disabled = false;
  }
}

// ---- readouts -------------------------------------------------------------------------------
function renderReadouts() {
  const r = store.robot;
  const p = r?.pose;
  const parts = [];
  if (p) parts.push(`x ${num(p.x, 2)}`, `y ${num(p.y, 2)}`, `${num(((p.heading ?? 0) * 180) / Math.PI, 0)}°`);
  if (r?.velocity) parts.push(`${num(r.velocity.linear, 2)} m/s`);
  if (r?.holding) parts.push(`holding ${esc(r.holding)}`);
  $("robot-readout").innerHTML = parts.map((s) => `<span>${s}</span>`).join("");
  const t = store.now();
  $("robot-time").textContent = t == null ? "—" : `${t.toFixed(1)} s`;
  const m = store.metrics;
  $("cycle-p99").textContent = m && typeof m.cycle_ms_p99 === "number" ? `${m.cycle_ms_p99.toFixed(2)} ms` : "—";
  const footer = [];
  footer.push(`driver ${r?.driver.name ?? "—"}`);
  if (store.rate && Math.abs(store.rate - 1) > 0.05) footer.push(`sim speed ×${num(store.rate, 1)}`);
  if (m) {
    footer.push(`cycle p50 ${num(m.cycle_ms_p50, 2)} ms`, `p99 ${num(m.cycle_ms_p99, 2)} ms`, `jitter p99 ${num(m.jitter_ms_p99, 2)} ms`);
    footer.push(`overruns ${m.overruns}`, `${m.cycles} cycles`);
  }
  $("footer").textContent = footer.join("  ·  ");
}

// ---- the render loop: redraw what changed, at most once a frame -----------------------------
const dirty = new Set(["robot", "map", "tasks", "auctions", "metrics"]);
let frameQueued = false;
let lastHolding = undefined;
let lastMapFetch = 0;
store.subscribe((parts) => {
  for (const p of parts) dirty.add(p);
  if (parts.includes("robot") && store.robot) {
    // Objects move when picked or dropped and become known when first seen: refetch the map.
    const holding = store.robot.holding;
    const holdingChanged = lastHolding !== undefined && holding !== lastHolding;
    lastHolding = holding;
    const unknown = new Set((store.map?.objects ?? []).filter((o) => o.position == null).map((o) => o.name));
    const spotted = store.robot.blobs.some((b) => b.object && unknown.has(b.object));
    if ((holdingChanged || spotted) && performance.now() - lastMapFetch > 1000) {
      lastMapFetch = performance.now();
      refreshMap(store);
    }
  }
  queueFrame();
});
function queueFrame() {
  if (frameQueued) return;
  frameQueued = true;
  requestAnimationFrame(frame);
}
let lastBids = 0;
function frame() {
  frameQueued = false;
  if (dirty.has("map")) mapView.resize();
  if (dirty.has("map") || dirty.has("robot") || dirty.has("tasks")) mapView.draw();
  if (dirty.has("tasks") || dirty.has("robot") || dirty.has("auctions")) tasks.render();
  if (dirty.has("tasks") || dirty.has("robot")) robotsView.render();
  if (dirty.has("auctions")) {
    const now = performance.now();
    if (now - lastBids > 200) {
      bids.render();
      lastBids = now;
      dirty.delete("auctions");
    } else {
      setTimeout(queueFrame, 220);
    }
  }
  if (dirty.has("robot") || dirty.has("map")) form.update();
  renderReadouts();
  renderStatus();
  for (const p of ["map", "robot", "tasks", "metrics"]) dirty.delete(p);
}
// A fleet's stream carries no robot time: read its clock every few seconds.
setInterval(() => {
  if (store.fleet) refreshTime(store);
}, 3000);
// Clocks move between messages: countdowns and the chart's time axis.
setInterval(() => {
  chart.draw();
  tasks.render();
  robotsView.render();
  renderReadouts();
  renderStatus();
}, 250);

// ---- data -----------------------------------------------------------------------------------
/** Task events worth telling a person about. */
function announce(msg) {
  const { task } = msg;
  const { kind } = msg.event;
  const name = taskTitle(task);
  if (kind === "completed" && task.status === "completed") toast(`${name}${task.late ? " (late)" : ""}`, "ok", "completed");
  else if (kind === "missed") toast(name, "bad", "missed");
  else if (kind === "failed") toast(`${name} failed: ${msg.event.detail ?? "error"}`, "bad");
}

const stream = new Stream({
  url: streamUrl,
  onMessage: (raw) => {
    let msg;
    try {
      msg = parseMessage(raw, store.fleet);
    } catch (err) {
      contractBroken(`a ${raw.type} message`, err);
      return;
    }
    store.apply(msg);
    if (msg.type === "task") announce(msg);
    if (msg.type === "snapshot" && !store.fleet) loadWinners(store, msg.t);
  },
  onState: (state, retryAt) => {
    conn = { state, retryAt };
    renderStatus();
  },
  onRefused: async (how) => {
    if (how === "closed") {
      askToken("The server refused the live stream. Enter its access token.");
      return;
    }
    // The socket never opened twice in a row: is the server up (then it wants a token)?
    try {
      const res = await fetch("healthz", { cache: "no-store" });
      if (!res.ok) return;
      stream.markRefused();
      askToken(
        getToken()
          ? "The server refused the live stream with the stored token. Enter the right one."
          : "The server is up but refused the live stream: it needs an access token.",
      );
    } catch {
      /* down: keep reconnecting */
    }
  },
});

window.addEventListener("resize", () => {
  mapView.resize();
  chart.draw();
});
loadRest(store);
stream.start();
renderStatus();
