// Reading the server over REST: the first paint before the stream's snapshot, a fresh map
// when objects move, and the winners chart's history. Each body goes through the contract;
// an unanswered request is left to the stream.

import { api } from "./api.js";
import { parseAuctions, parseMap, parseRobotAnswer, parseTasks, parseTime, parseWinnerHistory } from "./contract.js";
import { contractBroken } from "./notices.js";

/** A fresh map (objects picked, dropped or first seen). */
export async function refreshMap(store) {
  let body;
  try {
    body = await api(store.map?.grid ? "api/v1/map?walls=false" : "api/v1/map");
  } catch {
    return; // the next snapshot brings it
  }
  try {
    store.map = parseMap(body, store.fleet);
    store._changed("map");
  } catch (err) {
    contractBroken("a map", err);
  }
}

/** The same pieces a snapshot carries, for the first paint. */
export async function loadRest(store) {
  const get = async (path, parse) => {
    let body;
    try {
      body = await api(path);
    } catch {
      return null; // not answered: the stream's snapshot brings it
    }
    try {
      return parse(body);
    } catch (err) {
      contractBroken(path, err);
      return null;
    }
  };
  const robot = await get("api/v1/robot", parseRobotAnswer);
  const fleet = Array.isArray(robot?.robots);
  const [time, map, tasks, auctions] = await Promise.all([
    get("api/v1/time", parseTime),
    get("api/v1/map", (v) => parseMap(v, fleet)),
    get("api/v1/tasks", (v) => parseTasks(v, fleet)),
    fleet ? null : get("api/v1/auctions/latest", parseAuctions),
  ]);
  if (fleet) store.applyFleet(robot);
  store.applyRest({ time, robot: fleet ? null : robot, map, tasks, auctions });
}

/** The winners chart's history from before the page opened (the last hour). */
export async function loadWinners(store, t) {
  if (!(await serves("/api/v1/auctions"))) return; // an older server: the chart starts now
  let body;
  try {
    body = await api(`api/v1/auctions?since=${Math.max(0, t - 3600)}`);
  } catch {
    return; // a server without the history: the chart starts now
  }
  try {
    store.seedHistory(parseWinnerHistory(body));
  } catch (err) {
    contractBroken("the winners history", err);
  }
}

/** A fleet's messages carry no robot time: its clock is read now and then. */
export async function refreshTime(store) {
  let body;
  try {
    body = await api("api/v1/time");
  } catch {
    return;
  }
  try {
    const time = parseTime(body);
    store._setTime(time);
    store._tick(time.t);
  } catch (err) {
    contractBroken("the time", err);
  }
}

let paths = null;

/** Whether the server's own OpenAPI description lists `path` (read once). */
async function serves(path) {
  paths ??= api("openapi.json").then(
    (spec) => new Set(Object.keys(spec?.paths ?? {})),
    () => new Set(),
  );
  return (await paths).has(path);
}
