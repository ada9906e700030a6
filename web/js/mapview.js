// The live map on a canvas: walls, objects, goals with labels, the robot with its heading,
// trail, camera field of view and the drive winner's planned path. World metres, y up.

import { isOpen } from "./contract.js";
import { objectColor, taskPlace, taskTitle } from "./format.js";

const ROBOT_RADIUS_M = 0.3;
const FOV_RANGE_M = 3.5;

export class MapView {
  constructor(canvas, store, { onClick, onHover } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.store = store;
    this.onClick = onClick;
    this.onHover = onHover;
    this.pending = null; // {x, y} target being placed in the form
    this.selectedObject = null;
    this.view = null;
    this.cssW = 0;
    this.cssH = 0;
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    canvas.addEventListener("click", (ev) => {
      const p = this.eventToWorld(ev);
      if (p && this.onClick) this.onClick(p);
    });
    canvas.addEventListener("mousemove", (ev) => this.onHover?.(this.eventToWorld(ev)));
    canvas.addEventListener("mouseleave", () => this.onHover?.(null));
    this.resize();
  }

  worldSize() {
    const s = this.store.map?.size;
    return Array.isArray(s) && s[0] > 0 && s[1] > 0 ? s : [20, 15];
  }

  resize() {
    const wrap = this.canvas.parentElement;
    const [w, h] = this.worldSize();
    const cssW = wrap.clientWidth;
    // Leave room below the map for the winners chart on a desktop; phones scroll anyway.
    const share = window.innerWidth > 860 ? 0.5 : 0.62;
    const maxH = Math.max(240, window.innerHeight * share);
    const cssH = Math.min(maxH, Math.round((cssW * h) / w) + 16);
    if (cssW === this.cssW && cssH === this.cssH) return;
    this.cssW = cssW;
    this.cssH = cssH;
    const dpr = window.devicePixelRatio || 1;
    this.canvas.style.height = `${cssH}px`;
    this.canvas.width = Math.round(cssW * dpr);
    this.canvas.height = Math.round(cssH * dpr);
    this.dpr = dpr;
    this.draw();
  }

  layout() {
    const [w, h] = this.worldSize();
    const pad = 10;
    const s = Math.min((this.cssW - 2 * pad) / w, (this.cssH - 2 * pad) / h);
    const ox = (this.cssW - w * s) / 2;
    const oy = (this.cssH - h * s) / 2;
    this.view = { s, ox, oy, w, h };
    return this.view;
  }

  toPx(x, y) {
    const v = this.view;
    return [v.ox + x * v.s, v.oy + (v.h - y) * v.s];
  }

  eventToWorld(ev) {
    if (!this.view) return null;
    const r = this.canvas.getBoundingClientRect();
    const v = this.view;
    const x = (ev.clientX - r.left - v.ox) / v.s;
    const y = v.h - (ev.clientY - r.top - v.oy) / v.s;
    if (x < 0 || y < 0 || x > v.w || y > v.h) return null;
    return { x, y };
  }

  /** The known object nearest to a world point, within `radius` metres. */
  objectNear(p, radius = 0.6) {
    let best = null;
    let bestD = radius;
    for (const o of this.store.map?.objects ?? []) {
      const op = o.position;
      if (!op) continue;
      const d = Math.hypot(op[0] - p.x, op[1] - p.y);
      if (d < bestD) {
        best = o;
        bestD = d;
      }
    }
    return best;
  }

  draw() {
    if (!this.cssW) return;
    const ctx = this.ctx;
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, this.cssW, this.cssH);
    const v = this.layout();
    this.drawFloor(ctx, v);
    ctx.save();
    const [cx0, cy0] = this.toPx(0, v.h);
    ctx.beginPath();
    ctx.rect(cx0, cy0, v.w * v.s, v.h * v.s);
    ctx.clip();
    const map = this.store.map;
    const robot = this.store.robot;
    this.drawWalls(ctx, v, map);
    this.drawTrail(ctx, v, robot);
    this.drawPath(ctx, v, robot);
    this.drawObjects(ctx, v, map, robot);
    this.drawRobot(ctx, v, robot);
    ctx.restore();
    this.drawGoals(ctx, v, map);
    this.drawPending(ctx, v);
  }

  drawFloor(ctx, v) {
    const [x0, y0] = this.toPx(0, v.h);
    ctx.fillStyle = "#111a2b";
    ctx.fillRect(x0, y0, v.w * v.s, v.h * v.s);
    ctx.lineWidth = 1;
    for (let x = 1; x < v.w; x++) {
      ctx.strokeStyle = x % 5 === 0 ? "rgba(148,163,184,0.13)" : "rgba(148,163,184,0.05)";
      const [px] = this.toPx(x, 0);
      ctx.beginPath();
      ctx.moveTo(Math.round(px) + 0.5, y0);
      ctx.lineTo(Math.round(px) + 0.5, y0 + v.h * v.s);
      ctx.stroke();
    }
    for (let y = 1; y < v.h; y++) {
      ctx.strokeStyle = y % 5 === 0 ? "rgba(148,163,184,0.13)" : "rgba(148,163,184,0.05)";
      const [, py] = this.toPx(0, y);
      ctx.beginPath();
      ctx.moveTo(x0, Math.round(py) + 0.5);
      ctx.lineTo(x0 + v.w * v.s, Math.round(py) + 0.5);
      ctx.stroke();
    }
    ctx.fillStyle = "rgba(148,163,184,0.45)";
    ctx.font = "10px ui-monospace, SFMono-Regular, Menlo, monospace";
    ctx.textBaseline = "bottom";
    ctx.textAlign = "left";
    for (let x = 5; x < v.w; x += 5) {
      const [px, py] = this.toPx(x, 0);
      ctx.fillText(`${x}`, px + 3, py - 2);
    }
    for (let y = 5; y < v.h; y += 5) {
      const [px, py] = this.toPx(0, y);
      ctx.fillText(`${y}`, px + 3, py - 2);
    }
  }

  drawWalls(ctx, v, map) {
    ctx.lineCap = "round";
    ctx.strokeStyle = "#cbd5e1";
    ctx.lineWidth = Math.max(3, 0.12 * v.s);
    const [bx, by] = this.toPx(0, v.h);
    ctx.strokeRect(bx, by, v.w * v.s, v.h * v.s);
    ctx.beginPath();
    for (const w of map?.walls ?? []) {
      const [a, b] = this.toPx(w[0], w[1]);
      const [c, d] = this.toPx(w[2], w[3]);
      ctx.moveTo(a, b);
      ctx.lineTo(c, d);
    }
    ctx.stroke();
  }

  drawTrail(ctx, v, robot) {
    const trail = robot?.trail;
    if (!trail || trail.length < 2) return;
    ctx.lineWidth = 2;
    ctx.lineJoin = "round";
    const n = trail.length;
    const chunks = 8;
    for (let c = 0; c < chunks; c++) {
      const i0 = Math.floor((c * (n - 1)) / chunks);
      const i1 = Math.floor(((c + 1) * (n - 1)) / chunks);
      if (i1 <= i0) continue;
      ctx.strokeStyle = `rgba(125,211,252,${0.08 + (0.5 * (c + 1)) / chunks})`;
      ctx.beginPath();
      let first = true;
      for (let i = i0; i <= i1; i++) {
        const p = trail[i];
        const [px, py] = this.toPx(p[0], p[1]);
        if (first) ctx.moveTo(px, py);
        else ctx.lineTo(px, py);
        first = false;
      }
      ctx.stroke();
    }
  }

  drawPath(ctx, v, robot) {
    const path = robot?.path;
    if (!path || path.length < 1 || robot.pose.x == null) return;
    const holder = robot.resources.drive;
    const color = this.store.color(holder?.task);
    ctx.save();
    ctx.strokeStyle = color;
    ctx.globalAlpha = 0.9;
    ctx.lineWidth = 2.5;
    ctx.setLineDash([7, 6]);
    ctx.beginPath();
    const [rx, ry] = this.toPx(robot.pose.x, robot.pose.y);
    ctx.moveTo(rx, ry);
    for (const p of path) {
      const [px, py] = this.toPx(p[0], p[1]);
      ctx.lineTo(px, py);
    }
    ctx.stroke();
    ctx.setLineDash([]);
    const end = path[path.length - 1];
    const [ex, ey] = this.toPx(end[0], end[1]);
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.arc(ex, ey, 3.5, 0, 2 * Math.PI);
    ctx.fill();
    ctx.restore();
  }

  drawObjects(ctx, v, map, robot) {
    ctx.font = "600 11px Inter, system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (const o of map?.objects ?? []) {
      const op = o.position;
      if (o.name === robot?.holding) continue;
      const tp = o.true_position;
      // Simulation only: where the object really is, when the robot does not know or is wrong.
      if (tp && (!op || Math.hypot(tp[0] - op[0], tp[1] - op[1]) > 0.3)) this.drawGhost(ctx, v, o);
      if (!op) continue;
      const [px, py] = this.toPx(op[0], op[1]);
      const r = Math.max(6, 0.18 * v.s);
      const selected = this.selectedObject === o.name;
      ctx.fillStyle = objectColor(o.color);
      ctx.shadowColor = objectColor(o.color);
      ctx.shadowBlur = 10;
      ctx.beginPath();
      ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.fill();
      ctx.shadowBlur = 0;
      ctx.lineWidth = selected ? 2.5 : 1.5;
      ctx.strokeStyle = selected ? "#ffffff" : "rgba(15,23,42,0.9)";
      ctx.stroke();
      if (selected) {
        ctx.setLineDash([3, 3]);
        ctx.beginPath();
        ctx.arc(px, py, r + 6, 0, 2 * Math.PI);
        ctx.stroke();
        ctx.setLineDash([]);
      }
      this.textWithHalo(ctx, o.name, px, py + r + 4, "rgba(226,232,240,0.85)");
    }
  }

  /** Where the simulator put an object the robot has not seen yet (ground truth, sim only). */
  drawGhost(ctx, v, o) {
    const tp = o.true_position;
    if (!tp) return;
    const [px, py] = this.toPx(tp[0], tp[1]);
    const r = Math.max(6, 0.18 * v.s);
    ctx.save();
    ctx.globalAlpha = 0.5;
    ctx.strokeStyle = objectColor(o.color);
    ctx.lineWidth = 1.5;
    ctx.setLineDash([3, 3]);
    ctx.beginPath();
    ctx.arc(px, py, r, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.setLineDash([]);
    this.textWithHalo(ctx, `${o.name}?`, px, py + r + 4, "rgba(148,163,184,0.9)");
    ctx.restore();
  }

  drawGoals(ctx, v, map) {
    const byPlace = new Map();
    this.labelRects = [];
    for (const task of this.store.tasks.values()) {
      if (!isOpen(task)) continue;
      const p = taskPlace(task, map);
      if (!p) continue;
      const key = `${p[0].toFixed(2)},${p[1].toFixed(2)}`;
      const stack = byPlace.get(key) ?? 0;
      byPlace.set(key, stack + 1);
      this.drawPin(ctx, v, p, task, stack, !task.target);
    }
  }

  drawPin(ctx, v, p, task, stack, isObject) {
    const color = this.store.color(task.id);
    const [px, py] = this.toPx(p[0], p[1]);
    ctx.save();
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    ctx.lineWidth = 2;
    const active = task.status === "active";
    if (isObject) {
      const r = Math.max(11, 0.32 * v.s) + stack * 5;
      ctx.beginPath();
      ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.stroke();
    } else {
      ctx.globalAlpha = active ? 0.28 : 0.16;
      ctx.beginPath();
      ctx.arc(px, py, Math.max(9, 0.35 * v.s), 0, 2 * Math.PI);
      ctx.fill();
      ctx.globalAlpha = 1;
      ctx.beginPath();
      ctx.moveTo(px, py);
      ctx.lineTo(px, py - 22);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(px, py - 22);
      ctx.lineTo(px + 11, py - 18);
      ctx.lineTo(px, py - 14);
      ctx.closePath();
      ctx.fill();
      ctx.beginPath();
      ctx.arc(px, py, 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
    let text = taskTitle(task);
    if (text.length > 18) text = `${text.slice(0, 17)}…`;
    ctx.font = "600 11px Inter, system-ui, sans-serif";
    const tw = ctx.measureText(text).width;
    let lx = px + 14;
    let ly = (isObject ? py - 10 : py - 30) - stack * 18;
    if (lx + tw + 8 > this.cssW) lx = px - 14 - tw;
    // Step the label up past any label already drawn where it would go.
    const overlaps = (r) => this.labelRects.some((q) => r.x < q.x + q.w && q.x < r.x + r.w && r.y < q.y + q.h && q.y < r.y + r.h);
    for (let i = 0; i < 6 && overlaps({ x: lx - 5, y: ly - 8, w: tw + 10, h: 16 }); i++) ly -= 18;
    this.labelRects.push({ x: lx - 5, y: ly - 8, w: tw + 10, h: 16 });
    ctx.globalAlpha = 0.95;
    ctx.fillStyle = "rgba(13,18,28,0.88)";
    roundRect(ctx, lx - 5, ly - 8, tw + 10, 16, 5);
    ctx.fill();
    ctx.strokeStyle = color;
    ctx.lineWidth = 1;
    ctx.stroke();
    ctx.fillStyle = "#e2e8f0";
    ctx.textAlign = "left";
    ctx.textBaseline = "middle";
    ctx.fillText(text, lx, ly + 0.5);
    ctx.restore();
  }

  drawPending(ctx, v) {
    if (!this.pending) return;
    const [px, py] = this.toPx(this.pending.x, this.pending.y);
    ctx.save();
    ctx.strokeStyle = "#ffffff";
    ctx.lineWidth = 1.5;
    ctx.setLineDash([4, 3]);
    ctx.beginPath();
    ctx.arc(px, py, 10, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(px - 15, py);
    ctx.lineTo(px - 5, py);
    ctx.moveTo(px + 5, py);
    ctx.lineTo(px + 15, py);
    ctx.moveTo(px, py - 15);
    ctx.lineTo(px, py - 5);
    ctx.moveTo(px, py + 5);
    ctx.lineTo(px, py + 15);
    ctx.stroke();
    ctx.restore();
  }

  drawRobot(ctx, v, robot) {
    const pose = robot?.pose;
    if (!pose || pose.x == null || pose.y == null) return;
    const [px, py] = this.toPx(pose.x, pose.y);
    const radiusM = robot.driver.radius_m > 0 ? robot.driver.radius_m : ROBOT_RADIUS_M;
    const r = Math.max(8, radiusM * v.s);
    const heading = pose.heading ?? 0;
    const stopped = robot.mode !== "running";
    const cam = robot.camera;
    if (cam && Number.isFinite(cam.fov)) {
      const dir = heading + (cam.pan ?? 0);
      const range = FOV_RANGE_M * v.s;
      // Canvas angles run clockwise (y down): negate.
      const a0 = -(dir + cam.fov / 2);
      const a1 = -(dir - cam.fov / 2);
      const grad = ctx.createRadialGradient(px, py, r, px, py, range);
      grad.addColorStop(0, "rgba(250,204,21,0.28)");
      grad.addColorStop(1, "rgba(250,204,21,0.02)");
      ctx.fillStyle = grad;
      ctx.beginPath();
      ctx.moveTo(px, py);
      ctx.arc(px, py, range, a0, a1);
      ctx.closePath();
      ctx.fill();
      ctx.strokeStyle = "rgba(250,204,21,0.35)";
      ctx.lineWidth = 1;
      ctx.stroke();
    }
    ctx.save();
    ctx.shadowColor = stopped ? "#ef4444" : "#4f8cff";
    ctx.shadowBlur = 16;
    ctx.fillStyle = "#e8eefc";
    ctx.beginPath();
    ctx.arc(px, py, r, 0, 2 * Math.PI);
    ctx.fill();
    ctx.shadowBlur = 0;
    ctx.lineWidth = 3;
    ctx.strokeStyle = stopped ? "#ef4444" : "#4f8cff";
    ctx.stroke();
    const hx = Math.cos(-heading);
    const hy = Math.sin(-heading);
    ctx.fillStyle = stopped ? "#ef4444" : "#2563eb";
    ctx.beginPath();
    ctx.moveTo(px + hx * r * 0.95, py + hy * r * 0.95);
    ctx.lineTo(px - hx * r * 0.35 - hy * r * 0.5, py - hy * r * 0.35 + hx * r * 0.5);
    ctx.lineTo(px - hx * r * 0.35 + hy * r * 0.5, py - hy * r * 0.35 - hx * r * 0.5);
    ctx.closePath();
    ctx.fill();
    if (robot.holding) {
      const obj = this.store.map?.objects.find((o) => o.name === robot.holding);
      ctx.fillStyle = objectColor(obj?.color ?? "white");
      ctx.strokeStyle = "#0f172a";
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(px + hx * (r + 5), py + hy * (r + 5), Math.max(4, 0.12 * v.s), 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }
    ctx.restore();
  }

  textWithHalo(ctx, text, x, y, color) {
    ctx.lineWidth = 3;
    ctx.strokeStyle = "rgba(13,18,28,0.9)";
    ctx.strokeText(text, x, y);
    ctx.fillStyle = color;
    ctx.fillText(text, x, y);
  }
}

export function roundRect(ctx, x, y, w, h, r) {
  ctx.beginPath();
  ctx.moveTo(x + r, y);
  ctx.arcTo(x + w, y, x + w, y + h, r);
  ctx.arcTo(x + w, y + h, x, y + h, r);
  ctx.arcTo(x, y + h, x, y, r);
  ctx.arcTo(x, y, x + w, y, r);
  ctx.closePath();
}
