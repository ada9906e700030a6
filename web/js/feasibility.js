// Client-side deadline check for the task form, before anything is sent.
//
// The robot needs at least the straight-line distance divided by its top speed: a lower bound
// on the server's estimate (which follows the true path around walls). So "infeasible" here is
// certain, "tight" means the bound leaves little room, and the server's `estimate.feasible`
// after submit is the final word.

/** Where the task would send the robot, or null when unknown. */
export function taskPoint(kind, { x, y, object }, map) {
  if (kind === "goto" || kind === "drop") {
    return Number.isFinite(x) && Number.isFinite(y) ? { x, y } : null;
  }
  const p = map?.objects.find((o) => o.name === object)?.position;
  return p ? { x: p[0], y: p[1] } : null;
}

/**
 * Judge a deadline against the straight-line bound.
 * Returns {state: "none"|"unknown"|"ok"|"tight"|"infeasible", distance_m, needed_s, slack_s}.
 */
export function judgeDeadline({ pose, point, speedMps, deadlineS }) {
  const hasDeadline = Number.isFinite(deadlineS) && deadlineS > 0;
  if (!pose || !point) return { state: hasDeadline ? "unknown" : "none" };
  const distance_m = Math.hypot(point.x - pose.x, point.y - pose.y);
  const needed_s = distance_m / Math.max(1e-6, speedMps);
  if (!hasDeadline) return { state: "none", distance_m, needed_s };
  const slack_s = deadlineS - needed_s;
  let state = "ok";
  if (slack_s < 0) state = "infeasible";
  else if (slack_s < Math.max(2, 0.25 * deadlineS)) state = "tight";
  return { state, distance_m, needed_s, slack_s };
}
