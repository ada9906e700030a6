// The "new task" form: kind, target (typed or clicked on the map) or object, label, deadline
// and constraint; says at once whether the deadline looks feasible, then posts the task and
// shows the server's own estimate.

import { api } from "./api.js";
import { parseTask } from "./contract.js";
import { duration, esc, num, taskTitle } from "./format.js";
import { judgeDeadline, taskPoint } from "./feasibility.js";

const HELP = {
  goto: "Drive to a point. Click the map to place it.",
  visit: "Drive to a colour marker; it searches when the location is unknown.",
  find: "Find a colour and centre robot and camera on it.",
  pick: "Take an object into the gripper.",
  drop: "Put what the gripper holds down at a point. Click the map to place it.",
};
const TARGET_KINDS = new Set(["goto", "drop"]);

function uuid() {
  if (globalThis.crypto?.randomUUID) return crypto.randomUUID();
  return "k-" + Date.now().toString(36) + "-" + Math.random().toString(36).slice(2, 12);
}

export class TaskForm {
  constructor(store, mapView, { onCreated, onAuth, toast }) {
    this.store = store;
    this.mapView = mapView;
    this.onCreated = onCreated;
    this.onAuth = onAuth;
    this.toast = toast;
    this.form = document.getElementById("task-form");
    this.x = document.getElementById("target-x");
    this.y = document.getElementById("target-y");
    this.object = document.getElementById("object-select");
    this.label = document.getElementById("task-label");
    this.deadline = document.getElementById("deadline");
    this.feasibility = document.getElementById("feasibility");
    this.error = document.getElementById("form-error");
    this.submit = document.getElementById("submit-task");
    this.help = document.getElementById("kind-help");
    this.serverVerdict = null;
    this.objectsKey = "";
    this.form.addEventListener("change", (ev) => {
      if (ev.target.name === "kind") this.kindChanged();
      this.serverVerdict = null;
      this.update();
    });
    this.form.addEventListener("input", () => {
      this.serverVerdict = null;
      this.syncPending();
      this.update();
    });
    this.form.addEventListener("submit", (ev) => {
      ev.preventDefault();
      this.send();
    });
    this.kindChanged();
  }

  get kind() {
    return this.form.querySelector('input[name="kind"]:checked').value;
  }

  setKind(kind) {
    const input = this.form.querySelector(`input[name="kind"][value="${kind}"]`);
    if (input && !input.checked) {
      input.checked = true;
      this.kindChanged();
    }
  }

  get constraint() {
    return this.form.querySelector('input[name="constraint"]:checked').value;
  }

  kindChanged() {
    const targetKind = TARGET_KINDS.has(this.kind);
    document.getElementById("target-row").hidden = !targetKind;
    document.getElementById("object-row").hidden = targetKind;
    this.help.textContent = HELP[this.kind] ?? "";
    this.objectsKey = "";
    this.refreshObjects();
    this.syncPending();
  }

  /** A click on the map: an object for visit/find/pick, else a target (switching to goto). */
  mapClicked(p) {
    if (!TARGET_KINDS.has(this.kind)) {
      const obj = this.mapView.objectNear(p);
      if (obj) {
        this.object.value = obj.name;
        this.syncPending();
        this.serverVerdict = null;
        this.update();
        return;
      }
      this.setKind("goto");
    }
    this.x.value = p.x.toFixed(1);
    this.y.value = p.y.toFixed(1);
    this.serverVerdict = null;
    this.syncPending();
    this.update();
  }

  syncPending() {
    if (TARGET_KINDS.has(this.kind)) {
      const x = parseFloat(this.x.value);
      const y = parseFloat(this.y.value);
      this.mapView.pending = Number.isFinite(x) && Number.isFinite(y) ? { x, y } : null;
      this.mapView.selectedObject = null;
    } else {
      this.mapView.pending = null;
      this.mapView.selectedObject = this.object.value || null;
    }
    this.mapView.draw();
  }

  refreshObjects() {
    const objects = this.store.map?.objects ?? [];
    const usable = objects.filter((o) => this.kind !== "pick" || o.portable);
    const key = this.kind + "|" + usable.map((o) => `${o.name}:${o.position ? 1 : 0}`).join(",");
    if (key === this.objectsKey) return;
    this.objectsKey = key;
    const current = this.object.value;
    this.object.innerHTML = usable.length
      ? usable
          .map((o) => {
            const where = o.position ? "" : " — location unknown";
            return `<option value="${esc(o.name)}">${esc(o.name)} (${esc(o.color)})${where}</option>`;
          })
          .join("")
      : `<option value="">no objects on the map</option>`;
    if (usable.some((o) => o.name === current)) this.object.value = current;
  }

  values() {
    return {
      x: parseFloat(this.x.value),
      y: parseFloat(this.y.value),
      object: this.object.value,
      deadlineS: parseFloat(this.deadline.value),
    };
  }

  /** Recompute the feasibility line (called on input and as the robot moves). */
  update() {
    this.refreshObjects();
    const v = this.values();
    const pose = this.store.robot?.pose;
    const point = taskPoint(this.kind, v, this.store.map);
    const speed = this.store.maxSpeed();
    const j = judgeDeadline({ pose, point, speedMps: speed, deadlineS: v.deadlineS });
    const el = this.feasibility;
    let html = "";
    let state = j.state;
    if (this.serverVerdict) {
      state = this.serverVerdict.state;
      html = this.serverVerdict.html;
    } else if (j.state === "none") {
      html = j.needed_s != null ? `<b>${num(j.distance_m)} m</b> away · at least <b>${duration(j.needed_s)}</b> at ${num(speed)} m/s` : "";
    } else if (j.state === "unknown") {
      html = "Location unknown: the robot will have to search, so no estimate yet.";
    } else if (j.state === "infeasible") {
      html = `<b>Deadline looks infeasible.</b> Needs at least ${duration(j.needed_s)} (${num(j.distance_m)} m at ${num(speed)} m/s), ${duration(-j.slack_s)} more than the deadline allows.`;
    } else if (j.state === "tight") {
      html = `<b>Tight.</b> Needs at least ${duration(j.needed_s)}; only ${duration(j.slack_s)} to spare, before walls and other tasks.`;
    } else {
      html = `<b>Looks feasible.</b> At least ${duration(j.needed_s)} needed, ${duration(j.slack_s)} to spare.`;
    }
    const holding = this.store.robot?.holding ?? null; // null also before the first robot message
    let note = "";
    if (this.kind === "drop" && this.store.robot && !holding) note = "The gripper is empty: a drop needs a pick first.";
    else if (this.kind === "pick" && holding) note = `The gripper already holds ${esc(holding)}.`;
    if (note) {
      html = html ? `${html}<br><span class="note">${note}</span>` : `<span class="note">${note}</span>`;
      if (state === "none" || state === "ok") state = "tight";
    }
    el.dataset.state = state;
    if (el._html !== html) {
      el._html = html;
      el.innerHTML = html;
    }
  }

  showError(message) {
    this.error.hidden = !message;
    this.error.textContent = message || "";
  }

  body() {
    const v = this.values();
    const body = { kind: this.kind };
    if (TARGET_KINDS.has(this.kind)) {
      if (!Number.isFinite(v.x) || !Number.isFinite(v.y)) throw new Error("target: click the map or type x and y");
      const map = this.store.map;
      if (map) {
        const [x0, y0] = map.origin;
        const [w, h] = map.size;
        if (v.x < x0 || v.y < y0 || v.x > x0 + w || v.y > y0 + h) throw new Error(`target: (${v.x}, ${v.y}) is outside the map (x ${x0} to ${x0 + w}, y ${y0} to ${y0 + h} m)`);
      }
      body.target = { x: v.x, y: v.y };
    } else {
      if (!v.object) throw new Error("object: choose one");
      body.object = v.object;
    }
    const label = this.label.value.trim();
    if (label) body.label = label;
    if (this.deadline.value !== "") {
      if (!Number.isFinite(v.deadlineS) || v.deadlineS <= 0) throw new Error("deadline: a positive number of seconds");
      body.deadline_s = v.deadlineS;
      body.constraint = this.constraint;
    }
    return body;
  }

  async send() {
    let body;
    try {
      body = this.body();
    } catch (err) {
      this.showError(err.message);
      return;
    }
    this.showError("");
    this.submit.disabled = true;
    this.submit.textContent = "Adding…";
    try {
      const task = parseTask(await api("api/v1/tasks", { method: "POST", body, headers: { "Idempotency-Key": uuid() } }), this.store.fleet);
      this.onCreated(task);
      const est = task.estimate;
      const unknown = !TARGET_KINDS.has(this.kind) && !taskPoint(this.kind, this.values(), this.store.map);
      const eta = unknown ? "unknown until it is found" : typeof est.time_left_s === "number" ? duration(est.time_left_s) : "unknown";
      const name = esc(taskTitle(task));
      if (body.deadline_s != null) {
        this.serverVerdict =
          est.feasible === false
            ? { state: "infeasible", html: `<b>Server: “${name}” is not feasible</b> — estimate ${eta}, deadline ${duration(body.deadline_s)}.` }
            : { state: "ok", html: `<b>Server: “${name}” is feasible</b> — estimate ${eta}, deadline ${duration(body.deadline_s)}.` };
      } else {
        this.serverVerdict = { state: "ok", html: `<b>Added “${name}”.</b> Server estimate ${eta}.` };
      }
      if (est.feasible === false) this.toast(`${taskTitle(task)}: deadline not feasible`, "warn");
      this.label.value = "";
      if (TARGET_KINDS.has(this.kind)) {
        this.x.value = "";
        this.y.value = "";
      }
      this.syncPending();
    } catch (err) {
      if (err.name === "AuthRequired") {
        this.showError("The server needs an access token.");
        this.onAuth(err.message);
      } else {
        this.showError(err.message);
      }
    } finally {
      this.submit.disabled = false;
      this.submit.textContent = "Add task";
      this.update();
    }
  }
}
