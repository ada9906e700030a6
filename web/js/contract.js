// The dashboard's contract with the server: every message and REST body it reads, parsed once.
//
// Two producers, each read exactly: a one-robot service (app/runtime/views.py and the task
// record) and a fleet service (app/fleet/api.py: its snapshot says `"fleet": true`; robots are
// the heartbeat view with `alive` and a planned `plan`). A parser checks each field it names
// and keeps the others untouched (servers may add fields freely); a missing field or a wrong
// type throws ContractError naming the path ("robot.pose.x: expected a number or null, got
// "3""), so a change on the server shows up at once instead of as a blank panel. A fleet's
// robot is then turned into the one-robot form (what a heartbeat does not carry is empty:
// no trail, no camera), so the views read one shape. Fields only some servers send (a grid
// map's `grid`, a task's `eta`) are optional and read as null when absent.

export class ContractError extends Error {
  constructor(path, expected, value) {
    super(`${path}: expected ${expected}, got ${show(value)}`);
    this.name = "ContractError";
    this.path = path;
    this.expected = expected;
  }
}

function show(value) {
  if (value === undefined) return "nothing";
  const text = JSON.stringify(value);
  return text.length > 60 ? `${text.slice(0, 57)}...` : text;
}

// ---- the building blocks: (value, path) => value, or throw ---------------------------------
const check = (expected, ok) => (v, path) => {
  if (!ok(v)) throw new ContractError(path, expected, v);
  return v;
};
const number = check("a number", (v) => typeof v === "number" && Number.isFinite(v));
const string = check("a string", (v) => typeof v === "string");
const boolean = check("true or false", (v) => typeof v === "boolean");
const oneOf = (...values) => check(`one of ${values.join(", ")}`, (v) => values.includes(v));

const nullable = (parse) => (v, path) => {
  if (v === null) return null;
  try {
    return parse(v, path);
  } catch (err) {
    if (err instanceof ContractError && err.path === path) throw new ContractError(path, `${err.expected} or null`, v);
    throw err;
  }
};

/** A field some servers leave out: null (or `fallback`) when absent, checked when present. */
const optional = (parse, fallback = null) => (v, path) => (v === undefined ? fallback : parse(v, path));

const list = (item) => (v, path) => {
  if (!Array.isArray(v)) throw new ContractError(path, "a list", v);
  return v.map((x, i) => item(x, `${path}[${i}]`));
};

const isObject = (v) => v !== null && typeof v === "object" && !Array.isArray(v);

const dict = (item) => (v, path) => {
  if (!isObject(v)) throw new ContractError(path, "an object", v);
  return Object.fromEntries(Object.entries(v).map(([k, x]) => [k, item(x, `${path}.${k}`)]));
};

const shape = (fields) => (v, path) => {
  if (!isObject(v)) throw new ContractError(path, "an object", v);
  const out = { ...v };
  for (const [key, parse] of Object.entries(fields)) out[key] = parse(v[key], `${path}.${key}`);
  return out;
};

const tuple = (n) => (v, path) => {
  if (!Array.isArray(v) || v.length !== n) throw new ContractError(path, `a list of ${n} numbers`, v);
  return v.map((x, i) => number(x, `${path}[${i}]`));
};
const point = tuple(2); // [x, y] in metres

// ---- the shapes ---------------------------------------------------------------------------
export const TASK_KINDS = ["goto", "visit", "find", "pick", "drop"];
export const OPEN = ["queued", "active"];
export const FINAL = ["completed", "missed", "cancelled", "failed"];

const estimate = shape({ time_left_s: nullable(number), feasible: nullable(boolean) });

const TASK_FIELDS = {
  id: string,
  kind: oneOf(...TASK_KINDS),
  label: nullable(string),
  status: oneOf(...OPEN, ...FINAL),
  requested_at: string,
  deadline_at: nullable(string),
  constraint: nullable(oneOf("critical", "preferred")),
  estimate,
  late: boolean,
  finished_at: nullable(string),
  target: nullable(shape({ x: number, y: number })),
  object: nullable(string),
  slack_s: nullable(number),
  error: nullable(string),
  requested_t: number,
  deadline_t: nullable(number),
  finished_t: nullable(number),
  reading: optional(nullable(oneOf("finish", "start"))), // how the deadline reads (null: none)
  started_t: optional(nullable(number)), // when one of its behaviors first won a resource
  robot: optional(nullable(string)), // fleet: the assignee
  eta: optional(nullable(number)), // robot time of the predicted completion
  attempt: optional(number),
  pinned: optional(boolean),
};
const task = shape(TASK_FIELDS);

const holder = nullable(shape({ task: string, behavior: string, label: nullable(string) }));

const robot = shape({
  t: nullable(number),
  robot_id: optional(nullable(string)), // a fleet's robots carry their id
  alive: optional(boolean, true), // a fleet's robot whose heartbeat stopped: false
  pose: shape({ x: nullable(number), y: nullable(number), heading: nullable(number) }),
  velocity: shape({ linear: nullable(number), angular: nullable(number) }),
  mode: oneOf("running", "estopped", "fault"),
  estop: boolean,
  fault: nullable(string),
  resources: dict(holder),
  driver: shape({
    name: string,
    radius_m: optional(number),
    max_speed_mps: optional(number),
  }),
  trail: list(point),
  path: nullable(list(point)),
  camera: shape({ pan: nullable(number), fov: nullable(number) }),
  holding: nullable(string),
  ranges: nullable(shape({ angles: list(nullable(number)), ranges: list(nullable(number)), max: number })),
  blobs: list(shape({ color: string, object: nullable(string), size: nullable(number), bearing: nullable(number) })),
});

const object = shape({
  name: string,
  color: string,
  position: nullable(point),
  known: boolean,
  portable: boolean,
  held: boolean,
  true_position: nullable(point),
});

const map = shape({
  size: point,
  walls: list(tuple(4)),
  objects: list(object),
  origin: optional(point, [0, 0]), // the lower-left corner in the map's own frame
  resolution: optional(nullable(number)),
  // A grid map's picture (null or absent for a world of walls): the PNG's path and grey levels.
  grid: optional(nullable(shape({ image: string, width: number, height: number, free: number, occupied: number, unknown: number }))),
});

const metric = shape({ kind: string, value: number, better: oneOf("lower", "higher") });

const bid = shape({
  behavior: string,
  task: string,
  kind: string,
  metrics: list(metric),
  contributions: dict(number),
  level: nullable(number),
  deadline: nullable(number),
  time_left: number,
  label: nullable(string),
});

const auction = shape({
  resource: string,
  t: nullable(number),
  winner: nullable(string),
  winner_task: nullable(string),
  winner_label: nullable(string),
  bids: list(bid),
  bid_count: optional(number, 0),
});
const auctions = dict(auction);

const time = shape({
  t: number,
  now: string,
  speed: number,
  rate_hz: optional(number), // a fleet has no one control rate
  period_s: optional(number),
  cycles: optional(number),
});

const metrics = shape({
  t: number,
  cycle_ms_p50: number,
  cycle_ms_p99: number,
  jitter_ms_p99: number,
  overruns: number,
  cycles: number,
});

const event = shape({ seq: number, kind: string, t: number, detail: nullable(string) });

// GET auctions?since=T: winner changes, oldest first (task = label, behavior = kind; null: idle).
const winnerChange = shape({
  t: number,
  resource: string,
  task: nullable(string),
  behavior: nullable(string),
  behavior_id: optional(nullable(string)),
  task_id: optional(nullable(string)),
});

const MESSAGES = {
  snapshot: shape({ t: number, time, robot, map, tasks: list(task), auctions, metrics }),
  auction: shape({ t: number, auctions }),
  robot: robot,
  task: shape({ t: number, event, task }),
  metrics,
};

// ---- a fleet service's shapes ---------------------------------------------------------------
const planned = shape({
  task: string,
  status: string,
  attempt: number,
  eta: nullable(number), // robot seconds on the fleet's clock
  eta_at: nullable(string),
  feasible: nullable(boolean),
});

const fleetRobotShape = shape({
  id: string,
  alive: boolean,
  last_seen: nullable(string),
  colour: number, // a stable index in join order
  pose: shape({ x: nullable(number), y: nullable(number), heading: nullable(number) }),
  velocity: shape({ linear: nullable(number), angular: nullable(number) }),
  mode: oneOf("running", "estopped", "fault", "lost"),
  estop: boolean,
  fault: nullable(string),
  driver: dict((v) => v),
  resources: list(string),
  tasks: list(string),
  plan: list(planned),
  path: nullable(list(point)),
});

/** A fleet robot in the one-robot form the views read. */
const fleetRobot = (v, path) => {
  const r = fleetRobotShape(v, path);
  const driver = { ...r.driver, name: typeof r.driver.name === "string" ? r.driver.name : "agent" };
  return {
    ...r,
    robot_id: r.id,
    t: null,
    driver,
    resource_names: r.resources,
    resources: {}, // who holds what stays on the robot
    trail: [], // the store draws one from the poses it sees
    camera: { pan: null, fov: null },
    holding: null,
    ranges: null,
    blobs: [],
  };
};

const fleetObject = shape({ name: string, color: string, position: nullable(point) });

/** A fleet's map: its objects in the one-robot form (what the fleet does not know is empty). */
const fleetMap = (v, path) => {
  const m = shape({ size: point, walls: list(tuple(4)), objects: list(fleetObject) })(v, path);
  const known = (o) => ({ known: o.position != null, portable: true, held: false, true_position: null, ...o });
  return map({ ...m, objects: m.objects.map(known) }, path);
};

const fleetTime = shape({ t: optional(number), now: string, speed: number });

/** A fleet's task: the one-robot task, where `slack_s` and `finished_t` may be missing. */
const fleetTask = shape({ ...TASK_FIELDS, slack_s: optional(nullable(number)), finished_t: optional(nullable(number)) });

const FLEET_MESSAGES = {
  snapshot: shape({ fleet: oneOf(true), robots: list(fleetRobot), tasks: list(fleetTask), map: fleetMap, time: fleetTime }),
  robot: fleetRobot,
  task: shape({ t: optional(number), event: shape({ kind: string }), task: fleetTask }),
};

// ---- the entry points -----------------------------------------------------------------------
/**
 * A stream message: {type, ...} with a `type` the server sends. `fleet` says which server this
 * is (known from its snapshot, which says so itself).
 */
export function parseMessage(msg, fleet = false) {
  if (!isObject(msg)) throw new ContractError("message", "an object", msg);
  const kinds = fleet || (msg.type === "snapshot" && msg.fleet !== undefined) ? FLEET_MESSAGES : MESSAGES;
  const parse = kinds[msg.type];
  if (!parse) throw new ContractError("message.type", `one of ${Object.keys(kinds).join(", ")}`, msg.type);
  const out = parse(msg, msg.type);
  return kinds === FLEET_MESSAGES && msg.type === "snapshot" ? { ...out, t: out.time.t ?? null } : out;
}

export const parseTask = (v, fleet = false) => (fleet ? fleetTask : task)(v, "task");
export const parseTasks = (v, fleet = false) => list(fleet ? fleetTask : task)(v, "tasks");
export const parseRobot = (v) => robot(v, "robot");
export const parseFleetRobot = (v) => fleetRobot(v, "robot");
export const parseFleetRobots = (v) => list(fleetRobot)(v, "robots");
/** The answer of POST robot/estop|release on a fleet: the mode and the ids it reached. */
export const parseFleetStop = (v) => shape({ mode: oneOf("running", "estopped"), estop: boolean, robots: list(string) })(v, "robot");

/** GET robot: one robot's view, or on a fleet `{mode, estop, robots}`. */
export function parseRobotAnswer(v) {
  if (isObject(v) && Array.isArray(v.robots)) {
    return shape({ mode: oneOf("running", "estopped", "fault"), estop: boolean, robots: list(fleetRobot) })(v, "robot");
  }
  return robot(v, "robot");
}
export const parseMap = (v, fleet = false) => (fleet ? fleetMap : map)(v, "map");
export const parseAuctions = (v) => auctions(v, "auctions");
export const parseTime = (v) => time(v, "time");
export const parseWinnerHistory = (v) => list(winnerChange)(v, "auctions");

export function isOpen(t) {
  return t.status === "queued" || t.status === "active";
}
