// What the page tells a person in passing: short notices (toasts) that coalesce by group,
// and the loud report of anything the server sent that the contract does not describe.

import { ContractError } from "./contract.js";

const TOAST_MS = 3800;

/** A short notice. Notices of one `group` (e.g. completions) coalesce into one while visible. */
export function toast(text, kind = "info", group = null) {
  const box = document.getElementById("toasts");
  if (group) {
    const el = [...box.children].find((c) => c.dataset.group === group && !c.classList.contains("out"));
    if (el) {
      el._items.push(text);
      const n = el._items.length;
      el.textContent = `${el._prefix}${el._items.slice(-2).join(", ")}${n > 2 ? ` and ${n - 2} more` : ""}${el._suffix}`;
      clearTimeout(el._timer);
      el._timer = setTimeout(() => dismiss(el), TOAST_MS);
      return;
    }
  }
  const el = document.createElement("div");
  el.className = `toast toast-${kind}`;
  if (group) {
    el.dataset.group = group;
    el._items = [text];
    [el._prefix, el._suffix] = group === "completed" ? ["✓ ", " completed"] : group === "missed" ? ["", " missed the deadline"] : ["", ""];
    el.textContent = `${el._prefix}${text}${el._suffix}`;
  } else {
    el.textContent = text;
  }
  box.appendChild(el);
  el._timer = setTimeout(() => dismiss(el), TOAST_MS);
  while (box.children.length > 3) box.firstChild.remove();
}

function dismiss(el) {
  el.classList.add("out");
  setTimeout(() => el.remove(), 450);
}

/** Every contract failure seen (for the browser tests and curious people). */
export const contractErrors = [];

/** Report a ContractError loudly (console and a red notice); anything else is rethrown. */
export function contractBroken(where, err) {
  if (!(err instanceof ContractError)) throw err;
  contractErrors.push(`${where}: ${err.message}`);
  console.error(`ABBRA contract: ${where}: ${err.message}`);
  if (contractErrors.length <= 3) toast(`The server sent ${where} this dashboard cannot read: ${err.message}`, "bad");
}
