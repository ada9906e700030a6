// The map's floor, the part that does not move: the occupancy grid as one image (a grid map,
// e.g. a ROS map file), or the walls as lines (a world of segments), and the metre grid.
//
// A grid map's PNG (`GET api/v1/map/image?max_px=N`: 8-bit grey at map_saver's levels, top
// row first, scaled down by the server so walls survive) is fetched and decoded once into an
// ImageBitmap, recoloured to the theme (free, occupied, unknown: the nearest of the three
// levels the map names) in strips so a 4,000 × 4,000 map never needs one giant buffer,
// and drawn each frame as the one visible crop of that bitmap, scaled: panning and zooming
// cost one drawImage however big the map is. Half-size copies (made once, on demand) serve the
// zoomed-out views, so a frame never resamples many more pixels than the screen has.

import { fetchBlob } from "./api.js";

const MAX_SIDE_PX = 4096; // larger images are scaled down once (phone texture limits)
const PHONE_SIDE_PX = 2048; // what a small screen asks the server for
const STRIP_ROWS = 256;
const FREE = [17, 26, 43]; // #111a2b, the floor
const OCCUPIED = [203, 213, 225]; // #cbd5e1, the walls' colour
const UNKNOWN = [9, 13, 22];

export class Floor {
  constructor(onReady) {
    this.onReady = onReady;
    this.url = null;
    this.bitmap = null;
    this.levels = []; // [full, half, quarter, ...] as they are made
    this.error = null;
  }

  /** Start loading the map's grid image when it is new (nothing to do for a segment world). */
  update(map) {
    const url = map?.grid ? imageUrl(map.grid.image) : null;
    if (url === this.url) return;
    this.url = url;
    for (const level of this.levels) level?.close();
    this.levels = [];
    this.bitmap = null;
    this.error = null;
    if (url) this.load(url, map.grid);
  }

  async load(url, grid) {
    try {
      const blob = await fetchBlob(url);
      const bitmap = await themed(blob, grid);
      if (url !== this.url) {
        bitmap.close();
        return;
      }
      this.bitmap = bitmap;
      this.levels = [bitmap];
    } catch (err) {
      this.error = `map image: ${err.message}`;
      console.error(`ABBRA ${this.error}`);
    }
    this.onReady();
  }

  get ready() {
    return this.bitmap != null;
  }

  draw(ctx, vp, map) {
    const { x0, y0, w, h } = vp.bounds;
    const [ax, ay] = vp.toPx(x0, y0 + h);
    const s = vp.s;
    ctx.fillStyle = map?.grid ? `rgb(${UNKNOWN})` : `rgb(${FREE})`;
    ctx.fillRect(ax, ay, w * s, h * s);
    if (this.bitmap) this.drawImage(ctx, vp, this.level(vp.bounds.w * vp.s * (window.devicePixelRatio || 1)));
    this.drawGrid(ctx, vp);
    if (!map?.grid) this.drawWalls(ctx, vp, map);
  }

  /** The smallest copy with at least `widthPx` pixels across (the full one while it is made). */
  level(widthPx) {
    let i = 0;
    while (this.bitmap.width / 2 ** (i + 1) >= widthPx && this.bitmap.width / 2 ** (i + 1) >= 64) i++;
    if (this.levels[i]) return this.levels[i];
    if (this.levels[i] === undefined) this.makeLevel(i);
    for (let j = i - 1; j >= 0; j--) if (this.levels[j]) return this.levels[j];
    return this.bitmap;
  }

  async makeLevel(i) {
    this.levels[i] = null; // being made
    const source = this.bitmap;
    const copy = await createImageBitmap(source, {
      resizeWidth: Math.max(1, Math.round(source.width / 2 ** i)),
      resizeHeight: Math.max(1, Math.round(source.height / 2 ** i)),
      resizeQuality: "medium",
    });
    if (source !== this.bitmap) {
      copy.close();
      return;
    }
    this.levels[i] = copy;
    this.onReady();
  }

  /** Only the visible crop of the bitmap, scaled to the view. */
  drawImage(ctx, vp, bmp) {
    const { x0, y0, w, h } = vp.bounds;
    const v = vp.visible();
    const kx = bmp.width / w; // bitmap pixels per metre
    const ky = bmp.height / h;
    const sx = Math.max(0, Math.floor((v.x0 - x0) * kx));
    const sx1 = Math.min(bmp.width, Math.ceil((v.x1 - x0) * kx));
    const sy = Math.max(0, Math.floor((y0 + h - v.y1) * ky));
    const sy1 = Math.min(bmp.height, Math.ceil((y0 + h - v.y0) * ky));
    if (sx1 <= sx || sy1 <= sy) return;
    const [dx, dy] = vp.toPx(x0 + sx / kx, y0 + h - sy / ky);
    const dw = ((sx1 - sx) / kx) * vp.s;
    const dh = ((sy1 - sy) / ky) * vp.s;
    ctx.imageSmoothingEnabled = dw / (sx1 - sx) < 2; // crisp cells once zoomed in
    ctx.drawImage(bmp, sx, sy, sx1 - sx, sy1 - sy, dx, dy, dw, dh);
    ctx.imageSmoothingEnabled = true;
  }

  /** Metre lines, spaced so they stay at least ~20 px apart, labelled every fifth. */
  drawGrid(ctx, vp) {
    const { x0, y0, w, h } = vp.bounds;
    const v = vp.visible();
    const step = niceStep(20 / vp.s);
    const [top, bottom] = [vp.toPx(0, Math.min(y0 + h, v.y1))[1], vp.toPx(0, Math.max(y0, v.y0))[1]];
    const [left, right] = [vp.toPx(Math.max(x0, v.x0), 0)[0], vp.toPx(Math.min(x0 + w, v.x1), 0)[0]];
    ctx.lineWidth = 1;
    ctx.font = "10px ui-monospace, SFMono-Regular, Menlo, monospace";
    ctx.textBaseline = "bottom";
    ctx.textAlign = "left";
    const lines = (from, to, vertical) => {
      for (let k = Math.ceil(from / step); k * step < to; k++) {
        const value = k * step;
        const major = k % 5 === 0;
        ctx.strokeStyle = major ? "rgba(148,163,184,0.13)" : "rgba(148,163,184,0.05)";
        ctx.beginPath();
        if (vertical) {
          const px = Math.round(vp.toPx(value, 0)[0]) + 0.5;
          ctx.moveTo(px, top);
          ctx.lineTo(px, bottom);
        } else {
          const py = Math.round(vp.toPx(0, value)[1]) + 0.5;
          ctx.moveTo(left, py);
          ctx.lineTo(right, py);
        }
        ctx.stroke();
        if (!major) continue;
        ctx.fillStyle = "rgba(148,163,184,0.45)";
        const text = `${+value.toFixed(2)}`;
        if (vertical) ctx.fillText(text, vp.toPx(value, 0)[0] + 3, bottom - 2);
        else ctx.fillText(text, left + 3, vp.toPx(0, value)[1] - 2);
      }
    };
    lines(Math.max(x0, v.x0), Math.min(x0 + w, v.x1), true);
    lines(Math.max(y0, v.y0), Math.min(y0 + h, v.y1), false);
  }

  drawWalls(ctx, vp, map) {
    const { x0, y0, w, h } = vp.bounds;
    ctx.lineCap = "round";
    ctx.strokeStyle = `rgb(${OCCUPIED})`;
    ctx.lineWidth = Math.max(3, 0.12 * vp.s);
    const [bx, by] = vp.toPx(x0, y0 + h);
    ctx.strokeRect(bx, by, w * vp.s, h * vp.s);
    ctx.beginPath();
    for (const [ax, ay, cx, cy] of map?.walls ?? []) {
      ctx.moveTo(...vp.toPx(ax, ay));
      ctx.lineTo(...vp.toPx(cx, cy));
    }
    ctx.stroke();
  }
}

function niceStep(minStep) {
  const pow = 10 ** Math.floor(Math.log10(minStep));
  for (const m of [1, 2, 5, 10]) if (m * pow >= minStep) return m * pow;
  return 10 * pow;
}

/** The grid image in the theme's colours: light cells free, dark occupied, the rest unknown. */
async function themed(blob, grid) {
  const source = await createImageBitmap(blob);
  const k = Math.min(1, MAX_SIDE_PX / Math.max(source.width, source.height));
  const width = Math.max(1, Math.round(source.width * k));
  const height = Math.max(1, Math.round(source.height * k));
  const canvas = makeCanvas(width, height);
  const ctx = canvas.getContext("2d", { willReadFrequently: true });
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(source, 0, 0, width, height);
  source.close();
  for (let y = 0; y < height; y += STRIP_ROWS) {
    const rows = Math.min(STRIP_ROWS, height - y);
    const strip = ctx.getImageData(0, y, width, rows);
    recolour(strip.data, grid);
    ctx.putImageData(strip, 0, y);
  }
  return createImageBitmap(canvas);
}

function recolour(px, { free, occupied, unknown }) {
  const levels = [
    [free, FREE],
    [occupied, OCCUPIED],
    [unknown, UNKNOWN],
  ];
  const theme = new Array(256);
  for (let v = 0; v < 256; v++) {
    theme[v] = levels.reduce((best, l) => (Math.abs(l[0] - v) < Math.abs(best[0] - v) ? l : best))[1];
  }
  for (let i = 0; i < px.length; i += 4) {
    const c = px[i + 3] < 128 ? UNKNOWN : theme[px[i]]; // grey: r = g = b
    px[i] = c[0];
    px[i + 1] = c[1];
    px[i + 2] = c[2];
    px[i + 3] = 255;
  }
}

/** The server's image path, relative to the page (the dashboard may sit behind a prefix). */
function imageUrl(path) {
  const url = new URL(path.replace(/^\//, ""), document.baseURI);
  url.searchParams.set("max_px", String(window.innerWidth < 860 ? PHONE_SIDE_PX : MAX_SIDE_PX));
  return url.href;
}

function makeCanvas(width, height) {
  if (typeof OffscreenCanvas !== "undefined") return new OffscreenCanvas(width, height);
  const c = document.createElement("canvas");
  c.width = width;
  c.height = height;
  return c;
}
