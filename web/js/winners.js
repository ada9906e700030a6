// "Winning behaviors over time", live: for each resource a band with one row per behavior
// that won an auction in the window and a bar for each stretch it held the resource, joined
// by a thin step line at every hand-over (the paper's figures 2-22, drawn as it happens).
// The history starts before the page opened (GET auctions?since=T, seeded into the store);
// the slider or a drag on the chart moves the window back in time, "Back to live" returns.

import { roundRect } from "./mapview.js";

const RESOURCE_ORDER = ["drive", "camera", "gripper"];
const ROW_H = 20;
const BAND_HEAD = 22;
const BAND_GAP = 10;
const AXIS_H = 24;
const MAX_ROWS = 10;

export function resourceOrder(names) {
  return [...names].sort((a, b) => {
    const ia = RESOURCE_ORDER.indexOf(a);
    const ib = RESOURCE_ORDER.indexOf(b);
    return (ia < 0 ? 99 : ia) - (ib < 0 ? 99 : ib) || a.localeCompare(b);
  });
}

function niceStep(span, px) {
  const target = span / Math.max(2, px / 90);
  const pow = 10 ** Math.floor(Math.log10(target));
  for (const m of [1, 2, 5, 10]) if (m * pow >= target) return m * pow;
  return 10 * pow;
}

export class WinnersChart {
  constructor(canvas, store, { scrub, at, live } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.store = store;
    this.windowS = 60;
    this.endT = null; // robot time at the right edge; null: live (now)
    this.scrub = scrub;
    this.at = at;
    this.live = live;
    this.range = null; // {start, now} of the last drawing
    scrub?.addEventListener("input", () => {
      const t = Number(scrub.value);
      this.endT = this.range && t >= this.range.now - 0.25 ? null : t;
      this.draw();
    });
    live?.addEventListener("click", () => {
      this.endT = null;
      this.draw();
    });
    let drag = null;
    canvas.addEventListener("pointerdown", (ev) => {
      drag = { x: ev.clientX, end: this.endT ?? this.store.now() ?? 0 };
    });
    canvas.addEventListener("pointermove", (ev) => {
      if (!drag || !this.span || Math.abs(ev.clientX - drag.x) < 4) return;
      const t = drag.end - ((ev.clientX - drag.x) / this.span.px) * this.span.s;
      const now = this.store.now() ?? t;
      const start = this.store.historyStart ?? t;
      this.endT = t >= now ? null : Math.max(start + Math.min(this.span.s, now - start), t);
      this.draw();
    });
    for (const type of ["pointerup", "pointercancel", "pointerleave"]) canvas.addEventListener(type, () => (drag = null));
    this.cssW = 0;
    this.hits = []; // [{x0, x1, y0, y1, seg, resource}] of the last drawing, for the tooltip
    new ResizeObserver(() => {
      this.cssW = 0;
      this.draw();
    }).observe(canvas.parentElement);
    this.tip = document.createElement("div");
    this.tip.className = "chart-tip";
    this.tip.hidden = true;
    canvas.parentElement.appendChild(this.tip);
    canvas.addEventListener("mousemove", (ev) => this.hover(ev));
    canvas.addEventListener("mouseleave", () => {
      this.tip.hidden = true;
      this.mouse = null;
    });
  }

  hover(ev) {
    this.mouse = ev ? { clientX: ev.clientX, clientY: ev.clientY } : this.mouse;
    if (!this.mouse || (this.tip.hidden && !ev)) return;
    ev = this.mouse;
    const r = this.canvas.getBoundingClientRect();
    const x = ev.clientX - r.left;
    const y = ev.clientY - r.top;
    const hit = this.hits.find((h) => x >= h.x0 - 2 && x <= h.x1 + 2 && y >= h.y0 && y <= h.y1);
    if (!hit) {
      this.tip.hidden = true;
      return;
    }
    const s = hit.seg;
    const end = s.t1 ?? this.store.now();
    this.tip.textContent = `${s.label ?? s.behavior} · ${hit.resource} · ${s.t0.toFixed(1)}–${end.toFixed(1)} s (${(end - s.t0).toFixed(1)} s)`;
    this.tip.hidden = false;
    this.tip.style.left = `${Math.min(x + 12, r.width - this.tip.offsetWidth - 4)}px`;
    this.tip.style.top = `${y + 14}px`;
  }

  /** Rows per resource: behaviors with a segment in [t0, t1], in order of first win. */
  bands(t0, t1) {
    const resources = new Set([...Object.keys(this.store.auctions), ...Object.keys(this.store.history)]);
    const out = [];
    for (const resource of resourceOrder(resources)) {
      let segs = (this.store.history[resource] || []).filter((s) => (s.t1 ?? t1) >= t0 && s.t0 <= t1);
      // Many winners in the window: keep the rows of the most recent MAX_ROWS behaviors.
      const recent = [];
      for (let i = segs.length - 1; i >= 0 && recent.length < MAX_ROWS; i--) {
        if (!recent.includes(segs[i].behavior)) recent.push(segs[i].behavior);
      }
      const hidden = new Set(segs.map((s) => s.behavior).filter((b) => !recent.includes(b))).size;
      if (hidden) segs = segs.filter((s) => recent.includes(s.behavior));
      const rows = [];
      const index = new Map();
      for (const s of segs) {
        if (!index.has(s.behavior)) {
          index.set(s.behavior, rows.length);
          rows.push({ behavior: s.behavior, label: s.label, task: s.task, kind: s.kind });
        }
      }
      out.push({ resource, rows, index, segs, hidden });
    }
    return out;
  }

  /** The slider follows the history's span; it shows the window's right edge. */
  syncScrub(start, now) {
    if (!this.scrub) return;
    this.scrub.min = String(start);
    this.scrub.max = String(Math.max(now, start + 1e-3));
    if (document.activeElement !== this.scrub || this.endT == null) this.scrub.value = String(this.endT ?? now);
    this.live.hidden = this.endT == null;
    // Nothing to move through yet, or a fleet (it streams no auctions).
    this.scrub.parentElement.hidden = this.store.fleet || this.store.historyStart == null || now - start < 1;
    this.at.textContent = this.endT == null ? "live" : `at ${this.endT.toFixed(1)} s`;
  }

  draw() {
    const wrap = this.canvas.parentElement;
    const cssW = wrap.clientWidth;
    if (!cssW) return;
    const now = this.store.now() ?? 0;
    const start = this.store.historyStart ?? now;
    if (this.endT != null && this.endT >= now) this.endT = null;
    const end = this.endT ?? now;
    const t1 = Math.max(end, start + 1);
    const t0 = this.windowS > 0 ? Math.max(start, t1 - this.windowS) : start;
    this.range = { start, now };
    this.syncScrub(start, now);
    const bands = this.bands(t0, t1);
    this.drawn = Object.fromEntries(bands.map((b) => [b.resource, b.rows.map((r) => r.label ?? r.behavior)]));
    let cssH = AXIS_H + 8;
    for (const b of bands) cssH += BAND_HEAD + Math.max(1, b.rows.length) * ROW_H + BAND_GAP;
    cssH = Math.max(cssH, 140);
    const dpr = window.devicePixelRatio || 1;
    if (cssW !== this.cssW || cssH !== this.cssH) {
      this.cssW = cssW;
      this.cssH = cssH;
      this.canvas.style.height = `${cssH}px`;
      this.canvas.width = Math.round(cssW * dpr);
      this.canvas.height = Math.round(cssH * dpr);
    }
    const ctx = this.ctx;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, cssW, cssH);
    const gutter = cssW < 520 ? 96 : 150;
    const x0 = gutter;
    const x1 = cssW - 12;
    const tx = (t) => x0 + ((t - t0) / Math.max(1e-6, t1 - t0)) * (x1 - x0);
    this.span = { px: x1 - x0, s: t1 - t0 };
    ctx.font = "11px Inter, system-ui, sans-serif";

    if (bands.length === 0) {
      ctx.fillStyle = "#8793a8";
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.fillText(this.store.fleet ? "In a fleet each robot holds its own auctions (not streamed)." : "Waiting for the first auction…", cssW / 2, cssH / 2);
      return;
    }

    // Time grid.
    const step = niceStep(t1 - t0, x1 - x0);
    const plotBottom = cssH - AXIS_H;
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (let t = Math.ceil(t0 / step) * step; t <= t1 + 1e-9; t += step) {
      const x = tx(t);
      ctx.strokeStyle = "rgba(148,163,184,0.08)";
      ctx.beginPath();
      ctx.moveTo(Math.round(x) + 0.5, 4);
      ctx.lineTo(Math.round(x) + 0.5, plotBottom);
      ctx.stroke();
      ctx.fillStyle = "#8793a8";
      ctx.fillText(`${Math.round(t * 10) / 10}`, x, plotBottom + 6);
    }
    ctx.textAlign = "left";
    ctx.fillStyle = "#5b6678";
    ctx.fillText("robot time (s)", 8, plotBottom + 6);

    this.hits = [];
    let y = 4;
    for (const band of bands) {
      ctx.textAlign = "left";
      ctx.textBaseline = "middle";
      ctx.fillStyle = "#cbd5e1";
      ctx.font = "600 11px Inter, system-ui, sans-serif";
      ctx.fillText(band.resource.toUpperCase(), 8, y + BAND_HEAD / 2);
      if (band.hidden) {
        ctx.textAlign = "right";
        ctx.fillStyle = "#5b6678";
        ctx.font = "11px Inter, system-ui, sans-serif";
        ctx.fillText(`+${band.hidden} earlier winners`, x1, y + BAND_HEAD / 2);
        ctx.textAlign = "left";
        ctx.font = "600 11px Inter, system-ui, sans-serif";
      }
      ctx.strokeStyle = "rgba(148,163,184,0.18)";
      ctx.beginPath();
      ctx.moveTo(8 + ctx.measureText(band.resource.toUpperCase()).width + 8, Math.round(y + BAND_HEAD / 2) + 0.5);
      ctx.lineTo(x1, Math.round(y + BAND_HEAD / 2) + 0.5);
      ctx.stroke();
      const top = y + BAND_HEAD;
      ctx.font = "11px Inter, system-ui, sans-serif";
      if (band.rows.length === 0) {
        ctx.fillStyle = "#5b6678";
        ctx.fillText("idle — no winner", x0, top + ROW_H / 2);
      }
      band.rows.forEach((row, i) => {
        const cy = top + i * ROW_H + ROW_H / 2;
        ctx.fillStyle = i % 2 ? "rgba(148,163,184,0.025)" : "rgba(148,163,184,0.05)";
        ctx.fillRect(x0, top + i * ROW_H, x1 - x0, ROW_H);
        ctx.fillStyle = this.store.color(row.task);
        ctx.beginPath();
        ctx.arc(14, cy, 4, 0, 2 * Math.PI);
        ctx.fill();
        ctx.fillStyle = "#cbd5e1";
        ctx.textAlign = "left";
        ctx.fillText(fit(ctx, row.label ?? row.behavior, gutter - 34), 24, cy);
      });
      // Step line through the hand-overs, then the bars on top.
      ctx.strokeStyle = "rgba(226,232,240,0.35)";
      ctx.lineWidth = 1;
      ctx.beginPath();
      let prev = null;
      for (const s of band.segs) {
        const cy = top + band.index.get(s.behavior) * ROW_H + ROW_H / 2;
        const a = tx(Math.max(t0, s.t0));
        if (prev && prev.t != null && Math.abs(prev.t - s.t0) < 1e-6 && s.t0 >= t0) {
          ctx.moveTo(a, prev.cy);
          ctx.lineTo(a, cy);
        }
        prev = { t: s.t1, cy };
      }
      ctx.stroke();
      for (const s of band.segs) {
        const i = band.index.get(s.behavior);
        const a = tx(Math.max(t0, s.t0));
        const b = Math.max(a + 2, tx(Math.min(t1, s.t1 ?? now)));
        ctx.fillStyle = this.store.color(s.task);
        roundRect(ctx, a, top + i * ROW_H + 4, b - a, ROW_H - 8, 3);
        ctx.fill();
        this.hits.push({ x0: a, x1: b, y0: top + i * ROW_H, y1: top + (i + 1) * ROW_H, seg: s, resource: band.resource });
      }
      y = top + Math.max(1, band.rows.length) * ROW_H + BAND_GAP;
    }
    this.hover(null); // bars move as time passes: keep the tooltip true
    // "Now" marker (off the right edge while looking back).
    const xn = tx(Math.min(now, t1));
    ctx.strokeStyle = "rgba(79,140,255,0.7)";
    ctx.setLineDash([3, 3]);
    ctx.beginPath();
    ctx.moveTo(Math.round(xn) + 0.5, 4);
    ctx.lineTo(Math.round(xn) + 0.5, plotBottom);
    ctx.stroke();
    ctx.setLineDash([]);
  }
}

function fit(ctx, text, width) {
  text = String(text);
  if (ctx.measureText(text).width <= width) return text;
  while (text.length > 1 && ctx.measureText(`${text}…`).width > width) text = text.slice(0, -1);
  return `${text}…`;
}
