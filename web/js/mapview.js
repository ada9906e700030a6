// The live map on a canvas: the floor (grid image or walls, floor.js), then what moves: every
// robot with its heading, trail, camera view and planned path (one colour per robot in a
// fleet), the objects, the goals of open tasks with their labels. World metres, y up, in the
// map's own frame; pan and zoom by viewport.js.

import { isOpen } from "./contract.js";
import { Floor } from "./floor.js";
import { objectColor, taskPlace, taskTitle } from "./format.js";
import { drawPath, drawRobot, drawTrail } from "./robotmarks.js";
import { Viewport } from "./viewport.js";

export class MapView {
  constructor(canvas, store, { onClick, onHover } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.store = store;
    this.onClick = onClick;
    this.onHover = onHover;
    this.pending = null; // {x, y} target being placed in the form
    this.selectedObject = null;
    this.cssW = 0;
    this.cssH = 0;
    this.frameQueued = false;
    this.vp = new Viewport(canvas, () => this.queueDraw());
    this.floor = new Floor(() => this.queueDraw());
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    canvas.addEventListener("click", (ev) => {
      if (!this.vp.wasClick()) return; // the end of a pan or pinch
      const p = this.eventToWorld(ev);
      if (p && this.onClick) this.onClick(p);
    });
    canvas.addEventListener("mousemove", (ev) => this.onHover?.(this.eventToWorld(ev)));
    canvas.addEventListener("mouseleave", () => this.onHover?.(null));
    this.resize();
  }

  /** The map's extent in its own frame: {x0, y0, w, h}. */
  bounds() {
    const map = this.store.map;
    if (!map) return { x0: 0, y0: 0, w: 20, h: 15 };
    return { x0: map.origin[0], y0: map.origin[1], w: map.size[0], h: map.size[1] };
  }

  resize() {
    const wrap = this.canvas.parentElement;
    const { w, h } = this.bounds();
    const cssW = wrap.clientWidth;
    // Leave room below the map for the winners chart on a desktop; phones scroll anyway.
    const share = window.innerWidth > 860 ? 0.5 : 0.62;
    const maxH = Math.max(240, window.innerHeight * share);
    const cssH = Math.min(maxH, Math.round((cssW * h) / w) + 16);
    this.floor.update(this.store.map);
    this.vp.setBounds(this.bounds(), cssW, cssH);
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

  toPx(x, y) {
    return this.vp.toPx(x, y);
  }

  eventToWorld(ev) {
    const r = this.canvas.getBoundingClientRect();
    const p = this.vp.toWorld(ev.clientX - r.left, ev.clientY - r.top);
    return this.vp.contains(p) ? p : null;
  }

  /** The known object nearest to a world point, within `radius` metres. */
  objectNear(p, radius = 0.6) {
    let best = null;
    let bestD = radius;
    for (const o of this.store.map?.objects ?? []) {
      if (!o.position) continue;
      const d = Math.hypot(o.position[0] - p.x, o.position[1] - p.y);
      if (d < bestD) {
        best = o;
        bestD = d;
      }
    }
    return best;
  }

  queueDraw() {
    if (this.frameQueued) return;
    this.frameQueued = true;
    requestAnimationFrame(() => {
      this.frameQueued = false;
      this.draw();
    });
  }

  draw() {
    if (!this.cssW) return;
    const ctx = this.ctx;
    const v = this.vp;
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, this.cssW, this.cssH);
    const map = this.store.map;
    this.floor.draw(ctx, v, map);
    const fleet = this.store.robots.size > 1;
    const { x0, y0, w, h } = v.bounds;
    const [cx, cy] = this.toPx(x0, y0 + h);
    ctx.save();
    ctx.beginPath();
    ctx.rect(cx, cy, w * v.s, h * v.s); // what moves stays on the map; labels may overhang
    ctx.clip();
    for (const robot of this.store.robots.values()) {
      drawTrail(this, ctx, robot);
      drawPath(this, ctx, robot, fleet);
    }
    this.drawObjects(ctx, v, map, this.store.robot);
    for (const robot of this.store.robots.values()) drawRobot(this, ctx, v, robot, fleet);
    ctx.restore();
    this.drawGoals(ctx, v, map, fleet);
    this.drawPending(ctx, v);
  }

  /** A size in pixels for `m` metres, kept readable at every zoom. */
  px(m, min, max = 3 * min) {
    return Math.max(min, Math.min(max, m * this.vp.s));
  }



  drawGoals(ctx, v, map, fleet) {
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
      if (fleet && task.robot != null) this.drawAssignee(ctx, p, task.robot);
    }
  }

  /** In a fleet, a ring in the assignee's colour around the goal. */
  drawAssignee(ctx, p, robotId) {
    const [px, py] = this.toPx(p[0], p[1]);
    ctx.save();
    ctx.strokeStyle = this.store.robotColor(robotId);
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(px, py, 6, 0, 2 * Math.PI);
    ctx.stroke();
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
      const r = this.px(0.18, 6);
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

  drawGhost(ctx, v, o) {
    const tp = o.true_position;
    if (!tp) return;
    const [px, py] = this.toPx(tp[0], tp[1]);
    const r = this.px(0.18, 6);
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

  drawPin(ctx, v, p, task, stack, isObject) {
    const color = this.store.color(task.id);
    const [px, py] = this.toPx(p[0], p[1]);
    ctx.save();
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    ctx.lineWidth = 2;
    const active = task.status === "active";
    if (isObject) {
      const r = this.px(0.32, 11) + stack * 5;
      ctx.beginPath();
      ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.stroke();
    } else {
      ctx.globalAlpha = active ? 0.28 : 0.16;
      ctx.beginPath();
      ctx.arc(px, py, this.px(0.35, 9), 0, 2 * Math.PI);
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
