// Pan and zoom of the map: world metres (y up, any origin) to CSS pixels of the canvas.
//
// The view starts fitted to the map's bounds; the wheel and a pinch zoom about the pointer,
// a drag pans, double-click (or the fit button) goes back to the fitted view. A gesture that
// moved more than a few pixels is not a click, so placing a target and panning never mix.
// At the fitted zoom a one-finger drag scrolls the page (phones); once zoomed in, it pans.

const CLICK_SLOP_PX = 6;
const MIN_ZOOM = 1;
const MAX_ZOOM = 400;
const PAD_PX = 10;

export class Viewport {
  constructor(canvas, onChange) {
    this.canvas = canvas;
    this.onChange = onChange;
    this.bounds = { x0: 0, y0: 0, w: 20, h: 15 };
    this.cssW = 0;
    this.cssH = 0;
    this.zoom = 1;
    this.cx = 10; // the world point at the canvas centre
    this.cy = 7.5;
    this.pointers = new Map(); // pointerId -> {x, y}
    this.moved = 0; // pixels moved by the current gesture
    this.pinch = null;
    canvas.addEventListener("wheel", (ev) => this.onWheel(ev), { passive: false });
    canvas.addEventListener("pointerdown", (ev) => this.onDown(ev));
    canvas.addEventListener("pointermove", (ev) => this.onMove(ev));
    for (const type of ["pointerup", "pointercancel"]) canvas.addEventListener(type, (ev) => this.onUp(ev));
    canvas.addEventListener("dblclick", () => this.fit());
    this.touchAction();
  }

  /** The base scale: CSS pixels per metre when the whole map fits. */
  get fitScale() {
    const { w, h } = this.bounds;
    return Math.max(1e-6, Math.min((this.cssW - 2 * PAD_PX) / w, (this.cssH - 2 * PAD_PX) / h));
  }

  get s() {
    return this.fitScale * this.zoom;
  }

  /** New map bounds or canvas size: keep the view when only the size changed. */
  setBounds(bounds, cssW, cssH) {
    const same = ["x0", "y0", "w", "h"].every((k) => this.bounds[k] === bounds[k]);
    this.bounds = bounds;
    this.cssW = cssW;
    this.cssH = cssH;
    if (!same) this.fit(false);
    else this.clamp();
  }

  fit(notify = true) {
    this.zoom = 1;
    this.cx = this.bounds.x0 + this.bounds.w / 2;
    this.cy = this.bounds.y0 + this.bounds.h / 2;
    this.touchAction();
    if (notify) this.onChange();
  }

  toPx(x, y) {
    const s = this.s;
    return [this.cssW / 2 + (x - this.cx) * s, this.cssH / 2 - (y - this.cy) * s];
  }

  toWorld(px, py) {
    const s = this.s;
    return { x: this.cx + (px - this.cssW / 2) / s, y: this.cy - (py - this.cssH / 2) / s };
  }

  /** The world rectangle in view: {x0, y0, x1, y1}. */
  visible() {
    const a = this.toWorld(0, this.cssH);
    const b = this.toWorld(this.cssW, 0);
    return { x0: a.x, y0: a.y, x1: b.x, y1: b.y };
  }

  contains(p) {
    const { x0, y0, w, h } = this.bounds;
    return p.x >= x0 && p.y >= y0 && p.x <= x0 + w && p.y <= y0 + h;
  }

  zoomAt(px, py, factor) {
    const before = this.toWorld(px, py);
    this.zoom = Math.max(MIN_ZOOM, Math.min(MAX_ZOOM, this.zoom * factor));
    const after = this.toWorld(px, py);
    this.cx += before.x - after.x;
    this.cy += before.y - after.y;
    this.clamp();
    this.touchAction();
    this.onChange();
  }

  panBy(dxPx, dyPx) {
    this.cx -= dxPx / this.s;
    this.cy += dyPx / this.s;
    this.clamp();
    this.onChange();
  }

  /** Keep the view's centre on the map, so the map never drifts out of sight. */
  clamp() {
    const { x0, y0, w, h } = this.bounds;
    this.cx = Math.max(x0, Math.min(x0 + w, this.cx));
    this.cy = Math.max(y0, Math.min(y0 + h, this.cy));
  }

  touchAction() {
    this.canvas.style.touchAction = this.zoom > 1.001 ? "none" : "pan-y";
  }

  /** Whether the gesture that just ended was a click (it did not move). */
  wasClick() {
    return this.moved < CLICK_SLOP_PX;
  }

  local(ev) {
    const r = this.canvas.getBoundingClientRect();
    return { x: ev.clientX - r.left, y: ev.clientY - r.top };
  }

  onWheel(ev) {
    ev.preventDefault();
    const p = this.local(ev);
    this.zoomAt(p.x, p.y, Math.exp(-ev.deltaY * (ev.deltaMode === 1 ? 0.05 : 0.0015)));
  }

  onDown(ev) {
    if (this.pointers.size === 0) this.moved = 0;
    this.pointers.set(ev.pointerId, this.local(ev));
    if (this.pointers.size === 2) this.pinch = this.pinchState();
  }

  onMove(ev) {
    const last = this.pointers.get(ev.pointerId);
    if (!last) return;
    const p = this.local(ev);
    this.pointers.set(ev.pointerId, p);
    if (this.pointers.size === 2 && this.pinch) {
      const now = this.pinchState();
      this.moved += CLICK_SLOP_PX;
      this.zoomAt(now.x, now.y, now.d / Math.max(1, this.pinch.d));
      this.panBy(now.x - this.pinch.x, now.y - this.pinch.y);
      this.pinch = now;
      return;
    }
    const dx = p.x - last.x;
    const dy = p.y - last.y;
    this.moved += Math.hypot(dx, dy);
    if (this.zoom > 1.001 && this.moved >= CLICK_SLOP_PX) {
      this.canvas.setPointerCapture?.(ev.pointerId);
      this.panBy(dx, dy);
    }
  }

  onUp(ev) {
    this.pointers.delete(ev.pointerId);
    if (this.pointers.size < 2) this.pinch = null;
  }

  pinchState() {
    const [a, b] = [...this.pointers.values()];
    return { x: (a.x + b.x) / 2, y: (a.y + b.y) / 2, d: Math.hypot(a.x - b.x, a.y - b.y) };
  }
}
