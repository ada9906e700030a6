// The task list (status, deadline countdown, estimate and slack, resources held, cancel) and
// the "who holds which resource" strip above it.

import { isOpen } from "./contract.js";
import { duration, esc, taskTitle, taskWhat } from "./format.js";
import { resourceOrder } from "./winners.js";

const STATUS_ORDER = { active: 0, queued: 1 };

export class TasksView {
  constructor({ list, empty, count, holders, filter }, store, { onCancel }) {
    this.list = list;
    this.empty = empty;
    this.count = count;
    this.holders = holders;
    this.store = store;
    this.filter = "open";
    this.rows = new Map();
    this.onCancel = onCancel;
    filter.addEventListener("change", (ev) => {
      this.filter = ev.target.value;
      this.render();
    });
    list.addEventListener("click", (ev) => {
      const btn = ev.target.closest("button[data-cancel]");
      if (btn) {
        btn.disabled = true;
        this.onCancel(btn.dataset.cancel, btn);
      }
    });
  }

  heldBy() {
    const held = new Map();
    for (const [resource, h] of Object.entries(this.store.robot?.resources ?? {})) {
      if (h) {
        if (!held.has(h.task)) held.set(h.task, []);
        held.get(h.task).push(resource);
      }
    }
    return held;
  }

  visible() {
    const all = [...this.store.tasks.values()];
    const open = all.filter(isOpen);
    let tasks;
    if (this.filter === "open") tasks = open;
    else if (this.filter === "done") tasks = all.filter((t) => !isOpen(t));
    else tasks = all;
    tasks.sort((a, b) => {
      const sa = STATUS_ORDER[a.status] ?? 2;
      const sb = STATUS_ORDER[b.status] ?? 2;
      if (sa !== sb) return sa - sb;
      if (sa === 2) return String(b.finished_at).localeCompare(String(a.finished_at));
      return (a.deadline_t ?? Infinity) - (b.deadline_t ?? Infinity) || String(a.requested_at).localeCompare(String(b.requested_at));
    });
    return { tasks: tasks.slice(0, 100), open: open.length, total: all.length };
  }

  render() {
    this.renderHolders();
    const { tasks, open } = this.visible();
    this.count.textContent = String(open);
    this.empty.hidden = tasks.length > 0;
    if (this.store.tasks.size > 0 && tasks.length === 0) {
      this.empty.textContent = this.filter === "open" ? "Nothing to do: every task has finished." : "No finished tasks yet.";
    } else {
      this.empty.textContent = "No tasks yet. Click the map or pick an object to add one.";
    }
    const held = this.heldBy();
    const keep = new Set();
    let prev = null;
    for (const task of tasks) {
      keep.add(task.id);
      let li = this.rows.get(task.id);
      if (!li) {
        li = document.createElement("li");
        li.className = "task";
        li.dataset.taskId = task.id;
        this.rows.set(task.id, li);
      }
      this.fill(li, task, held.get(task.id) || []);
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

  fill(li, task, resources) {
    const now = this.store.now();
    const open = isOpen(task);
    const eta = open ? this.store.liveEstimate(task) : null;
    let deadlineHtml = "";
    let slackHtml = "";
    if (typeof task.deadline_t === "number" && open && task.reading === "start" && task.started_t != null) {
      deadlineHtml = task.late
        ? `<span class="meta-item bad" title="It had to start by its deadline">started late</span>`
        : `<span class="meta-item good" title="It had to start by its deadline, and did">started in time</span>`;
    } else if (typeof task.deadline_t === "number" && now != null && open && task.reading === "start") {
      const left = task.deadline_t - now;
      deadlineHtml =
        left >= 0
          ? `<span class="meta-item" title="Time left to start, by the ${esc(task.constraint ?? "")} deadline"><i class="ic ic-clock"></i><b class="mono countdown">${duration(left)}</b> to start</span>`
          : `<span class="meta-item bad" title="The ${esc(task.constraint ?? "")} deadline to start has passed"><i class="ic ic-clock"></i>start overdue <b class="mono countdown">${duration(-left)}</b></span>`;
    } else if (typeof task.deadline_t === "number" && now != null && open) {
      const left = task.deadline_t - now;
      const slack = eta != null ? left - eta : task.slack_s;
      const cls = slack == null ? "" : slack < 0 ? "bad" : slack < Math.max(2, 0.2 * Math.abs(left)) ? "warn" : "good";
      deadlineHtml =
        left >= 0
          ? `<span class="meta-item" title="Time until the ${esc(task.constraint ?? "")} deadline"><i class="ic ic-clock"></i><b class="mono countdown">${duration(left)}</b> left</span>`
          : `<span class="meta-item bad" title="The ${esc(task.constraint ?? "")} deadline has passed"><i class="ic ic-clock"></i>overdue <b class="mono countdown">${duration(-left)}</b></span>`;
      if (slack != null) slackHtml = `<span class="meta-item slack ${cls}" title="Deadline minus estimated time to finish">slack <b class="mono">${slack >= 0 ? "+" : ""}${duration(slack)}</b></span>`;
    } else if (task.deadline_at && !open) {
      deadlineHtml = task.late ? `<span class="meta-item bad">finished late</span>` : "";
    }
    let etaHtml = "";
    if (open && eta == null) etaHtml = `<span class="meta-item no-estimate" title="The robot does not know where it is yet, so it cannot tell how long this will take"><i class="ic ic-eta"></i>no estimate yet</span>`;
    else if (eta != null) etaHtml = `<span class="meta-item" title="Estimated time to finish"><i class="ic ic-eta"></i>ETA <b class="mono">${duration(eta)}</b></span>`;
    let feasible = "";
    if (open && task.estimate.feasible === false) feasible = `<span class="chip chip-bad" title="The server's estimate does not fit before the deadline">infeasible</span>`;
    const constraint = task.deadline_t != null ? `<span class="chip chip-${task.constraint === "preferred" ? "soft" : "hard"}">${esc(task.constraint ?? "critical")}</span>` : "";
    const holds = resources.length
      ? `<span class="holds">${resourceOrder(resources).map((r) => `<span class="chip chip-res">${esc(r)}</span>`).join("")}</span>`
      : "";
    const assignee = task.robot != null ? `<span class="chip chip-robot" data-robot="${esc(task.robot)}" style="border-color:${this.store.robotColor(task.robot)}" title="The robot doing this task"><i class="dot" style="background:${this.store.robotColor(task.robot)}"></i>${esc(task.robot)}</span>` : "";
    const error = task.error != null ? `<div class="task-error">${esc(task.error)}</div>` : "";
    const html = `
      <i class="task-color" style="background:${this.store.color(task.id)}"></i>
      <div class="task-main">
        <div class="task-line">
          <span class="task-title">${esc(taskTitle(task))}</span>
          <span class="chip chip-kind">${esc(task.kind)}</span>
          <span class="task-what mono" title="${esc(taskWhat(task))}">${esc(taskWhat(task))}</span>
          <span class="status status-${esc(task.status)}">${esc(task.status)}</span>
        </div>
        <div class="task-meta">${assignee}${holds}${deadlineHtml}${etaHtml}${slackHtml}${constraint}${feasible}</div>
        ${error}
      </div>
      ${open ? `<button class="cancel" type="button" data-cancel="${esc(task.id)}" title="Cancel this task" aria-label="Cancel ${esc(taskTitle(task))}">✕</button>` : ""}`;
    if (li._html !== html) {
      li._html = html;
      li.innerHTML = html;
    }
    li.dataset.status = task.status;
  }

  renderHolders() {
    const resources = this.store.robot?.resources ?? {};
    const names = resourceOrder(Object.keys(resources).length ? Object.keys(resources) : Object.keys(this.store.auctions));
    const html = names
      .map((r) => {
        const h = resources[r];
        const task = h ? this.store.tasks.get(h.task) : null;
        const who = h ? taskTitle(task ?? { id: h.task, label: h.label }) : null;
        return `<span class="holder${who ? "" : " idle"}"><span class="holder-res">${esc(r)}</span><i class="dot" style="background:${who ? this.store.color(h?.task) : "#3b4558"}"></i><span class="holder-who">${who ? esc(who) : "idle"}</span></span>`;
      })
      .join("");
    if (this.holders._html !== html) {
      this.holders._html = html;
      this.holders.innerHTML = html;
    }
  }
}
