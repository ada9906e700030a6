// Small formatting and colour helpers shared by the views.

export function esc(s) {
  return String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

export function num(v, digits = 1) {
  return typeof v === "number" && Number.isFinite(v) ? v.toFixed(digits) : "—";
}

/** Seconds as "42 s", "3 m 05 s", "1 h 02 m". */
export function duration(s) {
  if (typeof s !== "number" || !Number.isFinite(s)) return "—";
  const sign = s < 0 ? "−" : "";
  let a = Math.abs(s);
  if (a < 10) return `${sign}${a.toFixed(1)} s`;
  if (a < 60) return `${sign}${Math.round(a)} s`;
  a = Math.round(a);
  if (a < 3600) return `${sign}${Math.floor(a / 60)} m ${String(a % 60).padStart(2, "0")} s`;
  return `${sign}${Math.floor(a / 3600)} h ${String(Math.floor((a % 3600) / 60)).padStart(2, "0")} m`;
}

const TASK_PALETTE = [
  "#4f8cff", "#f5a524", "#2fd39a", "#ec6aa8", "#a78bfa", "#22c3e6",
  "#ff7a59", "#b7d94c", "#f0c24b", "#f472b6", "#7dd3fc", "#c084fc",
];
const NO_TASK = "#8793a8";
/** Robots of a fleet: bright, and unlike the task colours' order. */
export const ROBOT_PALETTE = ["#60a5fa", "#fbbf24", "#34d399", "#f472b6", "#a78bfa", "#22d3ee", "#fb7185", "#a3e635"];

/**
 * A colour per task, handed out in the order tasks are first seen so that the first dozen
 * are all different; the map pin, list stripe, winners bar and bid row agree. Behaviors of
 * no known task (standing goals such as obstacle avoidance) are grey.
 */
export class Palette {
  constructor(isKnown, colors = TASK_PALETTE) {
    this.isKnown = isKnown;
    this.colors = colors;
    this.assigned = new Map();
  }

  color(taskId) {
    if (taskId == null) return NO_TASK;
    let c = this.assigned.get(taskId);
    if (c) return c;
    if (!this.isKnown(taskId)) return NO_TASK;
    c = this.colors[this.assigned.size % this.colors.length];
    this.assigned.set(taskId, c);
    return c;
  }
}

const OBJECT_COLORS = {
  green: "#34d399", red: "#f87171", blue: "#60a5fa", yellow: "#facc15", orange: "#fb923c",
  purple: "#c084fc", pink: "#f9a8d4", white: "#f1f5f9", black: "#475569", cyan: "#22d3ee",
  magenta: "#e879f9", brown: "#b08968", grey: "#94a3b8", gray: "#94a3b8",
};

export function objectColor(name) {
  return OBJECT_COLORS[String(name || "").toLowerCase()] ?? (name || "#94a3b8");
}

export function taskTitle(task) {
  return task.label ?? task.id;
}

/** What a task is about, in a few words: "→ (3.0, 4.0)" or "green-cup". */
export function taskWhat(task) {
  if (task.target && typeof task.target.x === "number") return `(${num(task.target.x)}, ${num(task.target.y)})`;
  if (task.object) return task.object;
  return "";
}

/** Where a task sends the robot, as [x, y]: its target, else its object's known place, else null. */
export function taskPlace(task, map) {
  if (task.target) return [task.target.x, task.target.y];
  if (!task.object) return null;
  return map?.objects.find((o) => o.name === task.object)?.position ?? null;
}
