"""The dashboard's contract module (web/js/contract.js) against what a live server really sends.

The page imports the module itself and parses every REST body it reads and every stream
message type, so a field the server renames or drops fails here, naming its path.
"""

from __future__ import annotations

import pytest

from tests.browser.harness import Server, Watched, wait_live

pytestmark = pytest.mark.browser

READ_EVERYTHING = """async () => {
  const C = await import("./js/contract.js");
  const errors = [];
  const read = async (path, parse) => {
    try { parse(await (await fetch(path)).json()); }
    catch (e) { errors.push(`${path}: ${e.message}`); }
  };
  await read("api/v1/robot", C.parseRobot);
  await read("api/v1/map", C.parseMap);
  await read("api/v1/time", C.parseTime);
  await read("api/v1/tasks", C.parseTasks);
  await read("api/v1/auctions/latest", C.parseAuctions);
  await read("api/v1/auctions?since=0", C.parseWinnerHistory);
  const seen = new Set();
  await new Promise((resolve, reject) => {
    const ws = new WebSocket(new URL("api/v1/stream", location.href).href.replace("http", "ws"));
    const fail = () => { ws.close(); reject(new Error(`only saw ${[...seen]}`)); };
    const timer = setTimeout(fail, 15000);
    ws.onopen = () => fetch("api/v1/tasks", {
      method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ kind: "goto", target: { x: 2.5, y: 3.0 }, label: "contract" }),
    }).then((r) => r.json()).then((t) => C.parseTask(t))
      .catch((e) => errors.push(`POST: ${e.message}`));
    ws.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      seen.add(msg.type);
      try { C.parseMessage(msg); } catch (e) { errors.push(`${msg.type}: ${e.message}`); }
      if (["snapshot", "robot", "auction", "task", "metrics"].every((t) => seen.has(t))) {
        clearTimeout(timer); ws.close(); resolve();
      }
    };
  });
  return errors;
}"""


def test_every_body_and_message_a_live_server_sends_reads_under_the_contract(
    desktop: Watched, server: Server
) -> None:
    page = desktop.page
    wait_live(page)
    assert page.evaluate(READ_EVERYTHING) == []
    assert page.evaluate("() => window.abbra.contractErrors") == []
    desktop.assert_no_errors()


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ("m.pose = { ...m.pose, x: '3' }", 'robot.pose.x: expected a number or null, got "3"'),
        ("delete m.mode", "robot.mode: expected one of running, estopped, fault, got nothing"),
        ("m.type = 'robots'", "message.type: expected one of snapshot, auction, robot, task"),
        ("m.resources = { drive: { task: 7 } }", "robot.resources.drive.task: expected a string"),
    ],
)
def test_a_message_off_the_contract_fails_loudly_naming_the_field(
    desktop: Watched, server: Server, change: str, error: str
) -> None:
    page = desktop.page
    wait_live(page)
    message = page.evaluate(
        f"""async () => {{
          const C = await import("./js/contract.js");
          const m = {{ type: "robot", ...(await (await fetch("api/v1/robot")).json()) }};
          C.parseMessage(m);  // as sent: fine
          {change};
          try {{ C.parseMessage(m); return "parsed"; }}
          catch (e) {{ return `${{e.name}} ${{e.message}}`; }}
        }}"""
    )
    assert message.startswith(f"ContractError {error}")
