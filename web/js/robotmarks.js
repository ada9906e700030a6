// The robots on the map: each one's trail, planned path and body (heading, camera view, what
// it holds); in a fleet each in its own colour, named, and greyed with "(lost)" when its
// heartbeat stopped. Drawn by MapView (`view`), in its viewport.

import { objectColor } from "./format.js";

const ROBOT_RADIUS_M = 0.3;
const FOV_RANGE_M = 3.5;

export function drawTrail(view, ctx, robot) {
  const trail = robot.trail;
  if (trail.length < 2) return;
  ctx.lineWidth = 2;
  ctx.lineJoin = "round";
  const n = trail.length;
  const chunks = 8;
  const rgb = view.store.robots.size > 1 ? hexRgb(view.store.robotColor(robot.robot_id)) : "125,211,252";
  for (let c = 0; c < chunks; c++) {
    const i0 = Math.floor((c * (n - 1)) / chunks);
    const i1 = Math.floor(((c + 1) * (n - 1)) / chunks);
    if (i1 <= i0) continue;
    ctx.strokeStyle = `rgba(${rgb},${0.08 + (0.5 * (c + 1)) / chunks})`;
    ctx.beginPath();
    ctx.moveTo(...view.toPx(trail[i0][0], trail[i0][1]));
    for (let i = i0 + 1; i <= i1; i++) ctx.lineTo(...view.toPx(trail[i][0], trail[i][1]));
    ctx.stroke();
  }
}

export function drawPath(view, ctx, robot, fleet) {
  const path = robot.path;
  if (!path || path.length < 1 || robot.pose.x == null) return;
  const holder = robot.resources.drive;
  const color = fleet ? view.store.robotColor(robot.robot_id) : view.store.color(holder?.task);
  ctx.save();
  ctx.strokeStyle = color;
  ctx.globalAlpha = 0.9;
  ctx.lineWidth = 2.5;
  ctx.setLineDash([7, 6]);
  ctx.beginPath();
  ctx.moveTo(...view.toPx(robot.pose.x, robot.pose.y));
  for (const p of path) ctx.lineTo(...view.toPx(p[0], p[1]));
  ctx.stroke();
  ctx.setLineDash([]);
  const end = path[path.length - 1];
  const [ex, ey] = view.toPx(end[0], end[1]);
  ctx.fillStyle = color;
  ctx.beginPath();
  ctx.arc(ex, ey, 3.5, 0, 2 * Math.PI);
  ctx.fill();
  ctx.restore();
}

export function drawRobot(view, ctx, v, robot, fleet) {
  const pose = robot.pose;
  if (pose.x == null || pose.y == null) return;
  const [px, py] = view.toPx(pose.x, pose.y);
  const radiusM = robot.driver.radius_m > 0 ? robot.driver.radius_m : ROBOT_RADIUS_M;
  const r = view.px(radiusM, 8, 60);
  const heading = pose.heading ?? 0;
  const lost = robot.alive === false;
  const stopped = robot.mode !== "running" || lost;
  const own = fleet ? view.store.robotColor(robot.robot_id) : "#4f8cff";
  const cam = robot.camera;
  if (cam.fov != null && !lost) {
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
  if (lost) ctx.globalAlpha = 0.45;
  ctx.shadowColor = stopped ? "#ef4444" : own;
  ctx.shadowBlur = 16;
  ctx.fillStyle = "#e8eefc";
  ctx.beginPath();
  ctx.arc(px, py, r, 0, 2 * Math.PI);
  ctx.fill();
  ctx.shadowBlur = 0;
  ctx.lineWidth = 3;
  ctx.strokeStyle = stopped ? "#ef4444" : own;
  if (lost) ctx.setLineDash([4, 3]);
  ctx.stroke();
  ctx.setLineDash([]);
  const hx = Math.cos(-heading);
  const hy = Math.sin(-heading);
  ctx.fillStyle = stopped ? "#ef4444" : fleet ? own : "#2563eb";
  ctx.beginPath();
  ctx.moveTo(px + hx * r * 0.95, py + hy * r * 0.95);
  ctx.lineTo(px - hx * r * 0.35 - hy * r * 0.5, py - hy * r * 0.35 + hx * r * 0.5);
  ctx.lineTo(px - hx * r * 0.35 + hy * r * 0.5, py - hy * r * 0.35 - hx * r * 0.5);
  ctx.closePath();
  ctx.fill();
  if (robot.holding) {
    const obj = view.store.map?.objects.find((o) => o.name === robot.holding);
    ctx.fillStyle = objectColor(obj?.color ?? "white");
    ctx.strokeStyle = "#0f172a";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.arc(px + hx * (r + 5), py + hy * (r + 5), view.px(0.12, 4), 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
  }
  ctx.restore();
  if (fleet) {
    ctx.font = "600 11px Inter, system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    view.textWithHalo(ctx, lost ? `${robot.robot_id} (lost)` : robot.robot_id, px, py + r + 4, lost ? "#fca5a5" : own);
  }
}

function hexRgb(hex) {
  const n = parseInt(hex.slice(1), 16);
  return `${(n >> 16) & 255},${(n >> 8) & 255},${n & 255}`;
}
