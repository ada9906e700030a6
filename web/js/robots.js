// The fleet's robots (shown only for a fleet service): each robot's colour, mode (lost when its
// heartbeat stopped), its own stop/release, and a timeline of the tasks it plans to do, in
// order, each ending at its predicted completion (`plan[].eta`, robot seconds).

import { duration, esc, taskTitle } from "./format.js";

const MODE_TEXT = { running: "running", estopped: "e-stopped", fault: "fault", lost: "lost" };
const MIN_WINDOW_S = 60;

export class RobotsView {
  constructor({ card, list, count, horizon }, store, { onStop }) {
    this.card = card;
    this.horizon = horizon;
    this.list = list;
    this.count = count;
    this.store = store;
    this.rows = new Map();
    list.addEventListener("click", (ev) => {
      const btn = ev.target.closest("button[data-robot]");
      if (!btn) return;
      btn.disabled = true;
      onStop(btn.dataset.robot, btn.dataset.verb, btn);
    });
  }

  render() {
    const fleet = this.store.fleet;
    this.card.hidden = !fleet;
    document.body.classList.toggle("fleet", fleet);
    if (!fleet) return;
    const robots = [...this.store.robots.values()].sort((a, b) => a.colour - b.colour || a.robot_id.localeCompare(b.robot_id));
    this.count.textContent = String(robots.length);
    const now = this.store.now();
    const horizon = Math.max(
      MIN_WINDOW_S,
      ...robots.flatMap((r) => r.plan.map((p) => (p.eta != null && now != null ? p.eta - now : 0))),
    );
    this.horizon.textContent = `planned tasks, now → +${duration(horizon * 1.1)}`;
    const keep = new Set();
    let prev = null;
    for (const robot of robots) {
      const id = robot.robot_id;
      keep.add(id);
      let li = this.rows.get(id);
      if (!li) {
        li = document.createElement("li");
        li.className = "robot";
        li.dataset.robotId = id;
        this.rows.set(id, li);
      }
      const html = this.html(robot, now, horizon * 1.1);
      if (li._html !== html) {
        li._html = html;
        li.innerHTML = html;
      }
      li.dataset.mode = robot.mode;
      const want = prev ? prev.nextSibling : this.list.firstChild;
      if (want !== li) this.list.insertBefore(li, want);
      prev = li;
    }
    for (const [id, li] of this.rows) {
      if (!keep.has(id)) {
        li.remove();
        this.rows.delete(id);
      }
    }
  }

  html(robot, now, windowS) {
    const color = this.store.robotColor(robot.robot_id);
    const stopped = robot.mode === "estopped";
    const lost = !robot.alive;
    const seen = lost && robot.last_seen ? ` · last seen ${ago(robot.last_seen)}` : "";
    const button = lost
      ? ""
      : `<button type="button" class="robot-stop${stopped ? " release" : ""}" data-robot="${esc(robot.robot_id)}" data-verb="${stopped ? "release" : "estop"}" title="${stopped ? "Let this robot drive again" : "Stop this robot now"}">${stopped ? "Release" : "Stop"}</button>`;
    return `
      <div class="robot-line">
        <i class="dot" style="background:${color}"></i>
        <b class="robot-name">${esc(robot.robot_id)}</b>
        <span class="status robot-mode mode-${esc(robot.mode)}">${MODE_TEXT[robot.mode] ?? esc(robot.mode)}</span>
        <span class="robot-meta">${robot.plan.length} planned${esc(seen)}${robot.fault ? ` · ${esc(robot.fault)}` : ""}</span>
        ${button}
      </div>
      <div class="lane" aria-label="Planned tasks of ${esc(robot.robot_id)}">${this.slots(robot, now, windowS)}</div>`;
  }

  /** The plan as bars from now: each from the previous task's ETA to its own. */
  slots(robot, now, windowS) {
    if (robot.plan.length === 0) return `<span class="lane-empty">idle</span>`;
    let start = 0;
    const out = [];
    for (const step of robot.plan) {
      const task = this.store.tasks.get(step.task);
      const title = task ? taskTitle(task) : step.task;
      if (step.eta == null || now == null) {
        out.push(`<span class="slot slot-unknown" data-task-id="${esc(step.task)}" style="left:${pct(start, windowS)}" title="${esc(title)}: no estimate yet">${esc(title)} ?</span>`);
        continue;
      }
      const end = Math.max(start, step.eta - now);
      const late = step.feasible === false ? " slot-late" : "";
      const tip = `${title}: done in ${duration(end)}${step.feasible === false ? " (predicted late)" : ""}`;
      out.push(
        `<span class="slot${late}" data-task-id="${esc(step.task)}" style="left:${pct(start, windowS)};width:${pct(Math.max(end - start, windowS * 0.02), windowS)};background:${this.store.color(step.task)}" title="${esc(tip)}">${esc(title)}</span>`,
      );
      start = end;
    }
    return out.join("");
  }
}

function pct(s, windowS) {
  return `${Math.max(0, Math.min(100, (100 * s) / windowS)).toFixed(2)}%`;
}

function ago(iso) {
  const s = (Date.now() - Date.parse(iso)) / 1000;
  return Number.isFinite(s) ? `${duration(Math.max(0, s))} ago` : iso;
}
