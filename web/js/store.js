// The dashboard's state: everything the server told us, plus what we derive from it (the
// robot clock between messages, the history of auction winners per resource).
//
// Views never write here; `main.js` feeds messages in with `apply(msg)` and views read.
// Everything that arrives has been through contract.js: the fields named there exist and
// have their types, so nothing here guesses.

import { isOpen } from "./contract.js";
import { Palette, ROBOT_PALETTE } from "./format.js";

export { isOpen };

const MAX_SEGMENTS = 4000;
const MAX_TRAIL = 400;
const MAX_STEP_M = 2; // between two heartbeats (4 Hz), farther than any base drives
const MAX_HISTORY_T = 3600;

export class Store {
  constructor() {
    this.t = null; // robot seconds at the last message
    this.wallAt = 0; // performance.now() when `t` arrived
    this.rate = 1; // robot seconds per wall second (the --speed factor)
    this.rateFromServer = false;
    this.time = null;
    this.robot = null; // the robot of a one-robot service; in a fleet, the first one seen
    this.robots = new Map(); // robot_id ("" for a one-robot service) -> its latest view
    this.fleet = false; // a fleet service (its snapshot says so)
    this.fleetMode = null; // a fleet's own stop state: "running" | "estopped", from e-stop answers
    this.map = null;
    this.tasks = new Map();
    this.auctions = {};
    this.history = {}; // resource -> [{t0, t1, behavior, task, label, kind}]
    this.historyStart = null;
    this.metrics = null;
    this.version = { robot: 0, map: 0, tasks: 0, auctions: 0, metrics: 0 };
    this.listeners = new Set();
    this.palette = new Palette((id) => this.tasks.has(id));
    this.robotPalette = new Palette(() => true, ROBOT_PALETTE);
  }

  /** The colour of a task everywhere on the page. */
  color(taskId) {
    return this.palette.color(taskId);
  }

  /** The colour of a robot of a fleet everywhere on the page. */
  robotColor(robotId) {
    const index = this.robots.get(robotId ?? "")?.colour; // a fleet's stable index, in join order
    if (index != null) return ROBOT_PALETTE[index % ROBOT_PALETTE.length];
    return this.robotPalette.color(robotId ?? "");
  }

  _setRobot(robot) {
    const id = robot.robot_id ?? "";
    if (this.fleet) robot = { ...robot, trail: this._trail(this.robots.get(id), robot) };
    this.robots.set(id, robot);
    if (this.robot == null || (this.robot.robot_id ?? "") === id) this.robot = robot;
  }

  subscribe(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  _changed(...parts) {
    for (const p of parts) this.version[p] = (this.version[p] ?? 0) + 1;
    for (const fn of this.listeners) fn(parts);
  }

  /** A fleet robot's trail, from the poses its heartbeats brought (the server keeps none). */
  _trail(before, robot) {
    const trail = before?.trail ?? [];
    const { x, y } = robot.pose;
    if (x == null || y == null) return trail;
    const last = trail[trail.length - 1];
    const step = last ? Math.hypot(last[0] - x, last[1] - y) : Infinity;
    if (step > MAX_STEP_M) trail.length = 0; // a jump (a restart, a relocalisation): start afresh
    if (step > 0.05) trail.push([x, y]);
    if (trail.length > MAX_TRAIL) trail.splice(0, trail.length - MAX_TRAIL);
    return trail;
  }

  /** The fleet-wide mode: stopped when the fleet was stopped or every live robot is. */
  mode() {
    if (!this.fleet) return this.robot?.mode ?? null;
    const live = [...this.robots.values()].filter((r) => r.alive);
    if (this.fleetMode === "estopped" || (live.length && live.every((r) => r.mode === "estopped"))) return "estopped";
    if (live.some((r) => r.mode === "fault")) return "fault";
    return live.length || this.robots.size ? "running" : null;
  }

  /** GET robot on a fleet: `{mode, estop, robots}`. */
  applyFleet(answer) {
    this.fleet = true;
    this.fleetMode = answer.estop ? "estopped" : "running";
    for (const robot of answer.robots) this._setRobot(robot);
    this._changed("robot");
  }

  /** The robot clock now, extrapolated from the last message (frozen after 5 s of silence). */
  now() {
    if (this.t == null) return null;
    const dtWall = Math.min(5, (performance.now() - this.wallAt) / 1000);
    return this.t + dtWall * this.rate;
  }

  _tick(t) {
    if (t == null) return; // a fleet's messages carry no robot time
    const wall = performance.now();
    if (this.t != null && !this.rateFromServer) {
      const dw = (wall - this.wallAt) / 1000;
      const dt = t - this.t;
      if (dw > 0.05 && dt >= 0) {
        const r = dt / dw;
        if (r > 0 && r < 1000) this.rate = 0.8 * this.rate + 0.2 * r;
      }
    }
    if (this.t == null || t >= this.t - 1e-9 || this.t - t > 1) {
      this.t = t;
      this.wallAt = wall;
    }
  }

  _setTime(time) {
    this.time = time;
    if (time.speed > 0) {
      this.rate = time.speed;
      this.rateFromServer = true;
    }
  }

  apply(msg) {
    switch (msg.type) {
      case "snapshot":
        this._snapshot(msg);
        break;
      case "auction":
        this._tick(msg.t);
        this._auctions(msg.auctions, msg.t);
        this._changed("auctions");
        break;
      case "robot": {
        this._tick(msg.t);
        const { type, ...robot } = msg;
        this._setRobot(robot);
        this._changed("robot");
        break;
      }
      case "task":
        this._tick(msg.t);
        this.tasks.set(msg.task.id, msg.task);
        this._changed("tasks");
        break;
      case "metrics":
        this._tick(msg.t);
        this.metrics = msg;
        this._changed("metrics");
        break;
      default:
        throw new Error(`the store has no use for a ${msg.type} message`);
    }
  }

  /**
   * A task from a REST answer (POST, DELETE). The stream may already have told us something
   * newer (a short trip can finish before the POST's answer arrives), so never step back.
   */
  mergeRestTask(task) {
    const have = this.tasks.get(task.id);
    if (have && statusRank(have.status) >= statusRank(task.status)) return;
    this.tasks.set(task.id, task);
    this._changed("tasks");
  }

  /** REST fallback / first paint: the same pieces a snapshot carries (null when unanswered). */
  applyRest({ time, robot, map, tasks, auctions }) {
    if (time) {
      this._setTime(time);
      if (this.t == null) this._tick(time.t);
    }
    if (robot && !this.robot) this._setRobot(robot);
    if (map && !this.map) this.map = map;
    if (tasks && this.tasks.size === 0) for (const task of tasks) this.tasks.set(task.id, task);
    if (auctions && Object.keys(this.auctions).length === 0) this.auctions = auctions;
    this._changed("robot", "map", "tasks", "auctions");
  }

  _snapshot(msg) {
    if (this.t != null && typeof msg.t === "number" && msg.t + 1 < this.t) {
      // The server restarted: its clock went back. Start the history afresh.
      this.history = {};
      this.historyStart = null;
      this.t = null;
    }
    this._setTime(msg.time);
    this._tick(msg.t);
    this.fleet = msg.fleet === true;
    this.robot = null;
    const before = this.robots;
    this.robots = new Map();
    for (const robot of this.fleet ? msg.robots : [msg.robot]) {
      this.robots.set(robot.robot_id ?? "", before.get(robot.robot_id ?? "") ?? robot); // keep trails
      this._setRobot(robot);
    }
    this.map = msg.map;
    this.metrics = msg.metrics ?? null; // a fleet has no one loop to measure
    const sorted = [...msg.tasks].sort((a, b) => a.requested_t - b.requested_t);
    this.tasks = new Map(sorted.map((task) => [task.id, task]));
    this._closeOpenSegments(msg.t);
    this.auctions = {};
    if (msg.auctions) this._auctions(msg.auctions, msg.t); // a fleet's auctions stay on its robots
    this._changed("robot", "map", "tasks", "auctions");
  }

  _closeOpenSegments(t) {
    if (t == null) return;
    for (const segs of Object.values(this.history)) {
      const last = segs[segs.length - 1];
      if (last && last.t1 == null) last.t1 = Math.max(last.t0, Math.min(t, this.t ?? t));
    }
  }

  _auctions(auctions, tMsg) {
    for (const [resource, a] of Object.entries(auctions)) {
      this.auctions[resource] = a;
      const t = a.t ?? tMsg; // null: no round on this resource yet
      if (this.historyStart == null) this.historyStart = t;
      const segs = (this.history[resource] ??= []);
      const last = segs[segs.length - 1];
      const open = last && last.t1 == null ? last : null;
      const winner = a.winner;
      if (open && open.behavior === winner) {
        open.tEnd = t;
        continue;
      }
      if (open) open.t1 = t;
      if (winner != null) {
        const bid = a.bids.find((b) => b.behavior === winner);
        segs.push({
          t0: t,
          t1: null,
          tEnd: t,
          behavior: winner,
          task: a.winner_task,
          label: a.winner_label ?? winner,
          kind: bid?.kind ?? null, // the bids of a round may be capped to the highest levels
        });
      }
      while (segs.length > MAX_SEGMENTS || (segs.length > 1 && segs[0].t1 != null && t - segs[0].t1 > MAX_HISTORY_T)) {
        segs.shift();
      }
    }
  }

  /** A fleet task's predicted completion in its robot's plan (the heartbeats bring it). */
  plannedEta(task) {
    if (task.robot == null) return null;
    return this.robots.get(task.robot)?.plan?.find((p) => p.task === task.id)?.eta ?? null;
  }

  /**
   * Winner changes from before the page opened (GET auctions?since=T), put in front of what the
   * stream brought: a stretch still running when the stream began joins its live bar.
   */
  seedHistory(rows) {
    const byResource = {};
    for (const r of rows) (byResource[r.resource] ??= []).push(r);
    for (const [resource, changes] of Object.entries(byResource)) {
      const live = this.history[resource] ?? [];
      const liveStart = live.length ? live[0].t0 : Infinity;
      const segs = [];
      for (const r of changes) {
        if (r.t >= liveStart) break;
        const prev = segs[segs.length - 1];
        if (prev && prev.t1 == null) prev.t1 = r.t;
        if (r.behavior == null) continue; // nothing held the resource from here
        // Without behavior_id (an older server) a winner is known by its task label and kind.
        const behavior = r.behavior_id ?? `${r.task}|${r.behavior}`;
        segs.push({ t0: r.t, t1: null, tEnd: r.t, behavior, task: r.task_id ?? null, label: r.task ?? behavior, kind: r.behavior });
      }
      const last = segs[segs.length - 1];
      if (last && last.t1 == null && live.length) {
        if (live[0].behavior === last.behavior) {
          live[0].t0 = last.t0;
          segs.pop();
        } else {
          last.t1 = liveStart;
        }
      }
      this.history[resource] = [...segs, ...live];
      if (changes.length) this.historyStart = Math.min(this.historyStart ?? Infinity, changes[0].t);
    }
    this._changed("auctions");
  }

  /** Max speed of the base in m/s, as the driver reports it (1.0 when it says nothing). */
  maxSpeed() {
    const v = this.robot?.driver.max_speed_mps;
    return v > 0 ? v : 1.0;
  }

  /**
   * The freshest estimate of a task's time to finish, in seconds from now: the server's
   * predicted completion (`eta`) when it sends one, else the task's live bids, else its own
   * estimate; null when the server cannot make one (an object whose place is unknown).
   */
  liveEstimate(task) {
    const now = this.now();
    const eta = task.eta ?? this.plannedEta(task);
    if (eta != null && now != null) return Math.max(0, eta - now);
    if (task.estimate.time_left_s == null) return null;
    let best = null;
    for (const a of Object.values(this.auctions)) {
      for (const b of a.bids) {
        if (b.task === task.id) {
          best = best == null ? b.time_left : Math.max(best, b.time_left);
        }
      }
    }
    if (best != null) return best;
    return task.estimate.time_left_s; // null: no estimate yet (an object not seen)
  }
}

function statusRank(status) {
  return { queued: 0, active: 1 }[status] ?? 2;
}
