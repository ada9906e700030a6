// The current bids on one resource: activation level (eq. 5) as a bar, each metric's
// contribution (eq. 6) and the temporal term (eq. 7), with the raw metric values.

import { duration, esc, num } from "./format.js";
import { resourceOrder } from "./winners.js";

const MAX_BIDS = 12;

export class BidsView {
  constructor(tabs, body, store) {
    this.tabs = tabs;
    this.body = body;
    this.store = store;
    this.resource = null;
    this.tabsKey = "";
    tabs.addEventListener("change", (ev) => {
      if (ev.target.name === "resource") {
        this.resource = ev.target.value;
        this.render();
      }
    });
  }

  render() {
    const resources = resourceOrder(Object.keys(this.store.auctions));
    const key = resources.join(",");
    if (!resources.includes(this.resource)) this.resource = resources[0] ?? null;
    if (key !== this.tabsKey) {
      this.tabsKey = key;
      this.tabs.innerHTML = resources
        .map(
          (r) =>
            `<label><input type="radio" name="resource" value="${esc(r)}" ${r === this.resource ? "checked" : ""}><span>${esc(r)}</span></label>`,
        )
        .join("");
    }
    for (const input of this.tabs.querySelectorAll("input")) input.checked = input.value === this.resource;
    const a = this.resource ? this.store.auctions[this.resource] : null;
    if (!a) {
      this.body.innerHTML = `<p class="empty">${this.store.fleet ? "Each robot of the fleet holds its own auctions." : "No auction yet."}</p>`;
      return;
    }
    const bids = [...a.bids].sort((x, y) => (y.level ?? 0) - (x.level ?? 0)); // level: null if not finite
    if (bids.length === 0) {
      this.body.innerHTML = `<p class="empty">No bids on <b>${esc(this.resource)}</b>: it is idle.</p>`;
      return;
    }
    const maxLevel = Math.max(1, ...bids.map((b) => b.level ?? 0));
    const now = this.store.now();
    const total = Math.max(bids.length, a.bid_count);
    const shown = bids.slice(0, MAX_BIDS);
    const more = total - shown.length;
    this.body.innerHTML = shown
      .map((b) => {
        const winner = b.behavior === a.winner;
        const color = this.store.color(b.task);
        const level = b.level ?? 0;
        const contribs = Object.entries(b.contributions)
          .map(([k, c]) => {
            const pct = Math.max(0, Math.min(100, (c / Math.max(1, c)) * 100));
            return `<span class="contrib${k === "time" ? " contrib-time" : ""}" title="${esc(k)} contribution ${num(c, 3)}"><i style="width:${pct}%"></i><b>${esc(k)}</b> ${num(c, 2)}</span>`;
          })
          .join("");
        const metrics = b.metrics
          .map((m) => `${esc(m.kind)} ${num(m.value, 2)}${m.better === "higher" ? " ↑" : " ↓"}`)
          .join(" · ");
        let deadline = "";
        if (b.deadline != null && now != null) {
          deadline = ` · deadline in ${duration(b.deadline - now)}, needs ${duration(b.time_left)}`;
        }
        return `<div class="bid${winner ? " bid-winner" : ""}" data-behavior="${esc(b.behavior)}">
          <div class="bid-name"><i class="dot" style="background:${color}"></i><span class="bid-label">${esc(b.label ?? b.behavior)}</span>${winner ? '<span class="chip chip-win">winner</span>' : ""}<span class="bid-kind">${esc(b.kind)}</span></div>
          <div class="bid-level"><div class="bar"><i style="width:${(100 * Math.max(0, level)) / maxLevel}%;background:${color}"></i></div><span class="mono">${num(level, 3)}</span></div>
          <div class="bid-contribs">${contribs}</div>
          <div class="bid-metrics mono">${metrics}${deadline}</div>
        </div>`;
      })
      .join("") + (more > 0 ? `<p class="empty">… and ${more} lower bids</p>` : "");
  }
}
