// The dashboard's contract with the server: every message and REST body it reads, parsed once.
//
// The shapes are those of app/runtime/views.py and the task record (DESIGN.md): one producer,
// so one reading. A parser checks each field it names and keeps the others untouched (the
// server may add fields freely); a missing field or a wrong type throws ContractError naming
// the path ("robot.pose.x: expected a number or null, got "3""), so a change on the server
// shows up at once instead of as a blank panel. Fields that exist only on some servers (a
// fleet's `robot_id`, a grid map's `origin`) are optional and read as null when absent.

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

const task = shape({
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
  robot: optional(nullable(string)), // fleet: the assignee
  eta: optional(nullable(number)), // robot time of the predicted completion
});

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
  rate_hz: number,
  period_s: number,
  cycles: number,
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

const winnerChange = shape({ t: number, resource: string, task: nullable(string), behavior: nullable(string) });

const MESSAGES = {
  snapshot: shape({ t: number, time, robot, robots: optional(list(robot)), map, tasks: list(task), auctions, metrics }),
  auction: shape({ t: number, auctions }),
  robot: robot,
  task: shape({ t: number, event, task }),
  metrics,
};

// ---- the entry points -----------------------------------------------------------------------
/** A stream message: {type, ...} with `type` one the server sends. */
export function parseMessage(msg) {
  if (!isObject(msg)) throw new ContractError("message", "an object", msg);
  const parse = MESSAGES[msg.type];
  if (!parse) throw new ContractError("message.type", `one of ${Object.keys(MESSAGES).join(", ")}`, msg.type);
  return parse(msg, msg.type);
}

export const parseTask = (v) => task(v, "task");
export const parseTasks = (v) => list(task)(v, "tasks");
export const parseRobot = (v) => robot(v, "robot");
export const parseMap = (v) => map(v, "map");
export const parseAuctions = (v) => auctions(v, "auctions");
export const parseTime = (v) => time(v, "time");
export const parseWinnerHistory = (v) => list(winnerChange)(v, "auctions");

export function isOpen(t) {
  return t.status === "queued" || t.status === "active";
}
