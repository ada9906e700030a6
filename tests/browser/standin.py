"""A tiny stand-in for the ABBRA service, speaking the dashboard's contract (interfaces.md §4).

It lets the dashboard be developed and its browser tests exercised before (or without) the
real service: a point robot drives straight at the nearest open task's point at 1 m/s of
robot time, tasks complete on arrival, and the auction is "nearest wins". The shapes of the
REST bodies and stream messages match the real service; the behavior is deliberately dumb.
"""

from __future__ import annotations

import asyncio
import math
import uuid
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

WEB_DIR = Path(__file__).resolve().parents[2] / "web"
OBJECTS = {"green-cup": ("green", (17.5, 3.0)), "blue-box": ("blue", (11.0, 12.0))}
WALLS = [[8.0, 0.0, 8.0, 6.0], [8.0, 8.0, 8.0, 15.0], [12.0, 7.0, 20.0, 7.0]]


@dataclass
class StandinState:
    speed: float = 10.0
    t: float = 0.0
    x: float = 2.0
    y: float = 2.0
    heading: float = 0.0
    linear: float = 0.0
    mode: str = "running"
    tasks: dict[str, dict[str, Any]] = field(default_factory=dict)
    trail: list[list[float]] = field(default_factory=list)
    winner: str | None = None
    queues: set[asyncio.Queue[dict[str, Any]]] = field(default_factory=set)
    token: str | None = None

    def point(self, task: dict[str, Any]) -> tuple[float, float]:
        if task["target"] is not None:
            return task["target"]["x"], task["target"]["y"]
        return OBJECTS[task["object"]][1]

    def publish(self, msg: dict[str, Any]) -> None:
        for q in list(self.queues):
            if q.qsize() < 500:
                q.put_nowait(msg)

    def robot(self) -> dict[str, Any]:
        task = self.tasks.get(self.winner or "")
        path = [list(self.point(task))] if task else None
        holder = {"task": self.winner, "behavior": f"go:{self.winner}"} if task else None
        return {
            "t": round(self.t, 3),
            "pose": {"x": self.x, "y": self.y, "heading": self.heading},
            "velocity": {"linear": self.linear, "angular": 0.0},
            "mode": self.mode,
            "resources": {"drive": holder, "camera": holder, "gripper": None},
            "driver": {"name": "standin", "max_speed_mps": 1.0, "radius_m": 0.3},
            "trail": self.trail[-300:],
            "path": path,
            "camera": {"pan": 0.0, "fov": math.radians(60)},
            "holding": None,
        }

    def auctions(self) -> dict[str, Any]:
        bids = []
        open_tasks = [t for t in self.tasks.values() if t["status"] in ("queued", "active")]
        far = max([self.distance(t) for t in open_tasks] + [1e-9])
        for task in open_tasks:
            d = self.distance(task)
            bids.append(
                {
                    "behavior": f"go:{task['id']}",
                    "task": task["id"],
                    "label": task["label"],
                    "kind": task["kind"],
                    "metrics": [{"kind": "distance", "value": d, "better": "lower"}],
                    "contributions": {"distance": 1 - d / far},
                    "level": 1 - d / far,
                    "deadline": task["deadline_t"],
                    "time_left": d,
                }
            )
        winner = f"go:{self.winner}" if self.winner else None
        out = {}
        for resource in ("drive", "camera", "gripper"):
            res_bids = bids if resource != "gripper" else []
            w = winner if res_bids else None
            out[resource] = {
                "resource": resource,
                "t": round(self.t, 3),
                "winner": w,
                "winner_task": self.winner if w else None,
                "winner_label": self.tasks[self.winner]["label"] if w and self.winner else None,
                "bids": res_bids,
            }
        return out

    def distance(self, task: dict[str, Any]) -> float:
        px, py = self.point(task)
        return math.hypot(px - self.x, py - self.y)

    def map(self) -> dict[str, Any]:
        objects = [
            {"name": n, "color": c, "position": list(p), "known": True, "portable": True}
            for n, (c, p) in OBJECTS.items()
        ]
        return {"size": [20.0, 15.0], "walls": WALLS, "objects": objects}

    def time(self) -> dict[str, Any]:
        return {"t": round(self.t, 3), "speed": self.speed}

    def snapshot(self) -> dict[str, Any]:
        return {
            "type": "snapshot",
            "t": round(self.t, 3),
            "time": self.time(),
            "robot": self.robot(),
            "map": self.map(),
            "tasks": list(self.tasks.values()),
            "auctions": self.auctions(),
        }

    def finish(self, task: dict[str, Any], status: str) -> None:
        task["status"] = status
        task["completed_at"] = "2026-01-01T00:00:00Z"
        self.publish(
            {
                "type": "task",
                "t": self.t,
                "event": {"seq": 2, "kind": status, "t": self.t},
                "task": task,
            }
        )

    def step(self, dt_s: float) -> None:
        self.t += dt_s
        open_tasks = [t for t in self.tasks.values() if t["status"] in ("queued", "active")]
        if self.mode != "running" or not open_tasks:
            self.linear = 0.0
            self.winner = None if not open_tasks else self.winner
            return
        task = min(open_tasks, key=self.distance)
        self.winner = task["id"]
        task["status"] = "active"
        px, py = self.point(task)
        d = math.hypot(px - self.x, py - self.y)
        step = min(d, 1.0 * dt_s)
        if d > 1e-9:
            self.heading = math.atan2(py - self.y, px - self.x)
            self.x += step * (px - self.x) / d
            self.y += step * (py - self.y) / d
        self.linear = 1.0
        self.trail.append([round(self.x, 3), round(self.y, 3)])
        if d - step < 0.05:
            self.finish(task, "completed")


def create_standin(speed: float = 10.0, token: str | None = None) -> FastAPI:
    state = StandinState(speed=speed, token=token)

    async def loop() -> None:
        while True:
            await asyncio.sleep(0.05)
            state.step(0.05 * state.speed)
            state.publish({"type": "auction", "t": state.t, "auctions": state.auctions()})
            state.publish({"type": "robot", **state.robot()})

    @asynccontextmanager
    async def lifespan(app: FastAPI):  # type: ignore[no-untyped-def]
        task = asyncio.create_task(loop())
        yield
        task.cancel()

    app = FastAPI(lifespan=lifespan)

    def check(request: Request) -> None:
        if state.token and request.headers.get("authorization") != f"Bearer {state.token}":
            raise HTTPException(401, "missing or wrong token")

    @app.get("/api/v1/robot")
    async def robot() -> dict[str, Any]:
        return state.robot()

    @app.get("/api/v1/map")
    async def get_map() -> dict[str, Any]:
        return state.map()

    @app.get("/api/v1/time")
    async def get_time() -> dict[str, Any]:
        return state.time()

    @app.get("/api/v1/tasks")
    async def list_tasks() -> list[dict[str, Any]]:
        return list(state.tasks.values())

    @app.get("/api/v1/tasks/{tid}")
    async def get_task(tid: str) -> Any:
        task = state.tasks.get(tid)
        if task is None:
            return JSONResponse({"detail": f"task {tid!r} not found"}, status_code=404)
        return task

    @app.get("/api/v1/auctions/latest")
    async def auctions() -> dict[str, Any]:
        return state.auctions()

    @app.get("/healthz")
    async def healthz() -> dict[str, str]:
        return {"status": "ok"}

    @app.post("/api/v1/tasks", status_code=201)
    async def add_task(request: Request) -> Any:
        check(request)
        body = await request.json()
        kind = body.get("kind")
        if kind not in ("goto", "visit", "find", "pick", "drop"):
            return JSONResponse({"detail": f"kind: unknown kind {kind!r}"}, status_code=422)
        tid = uuid.uuid4().hex[:8]
        deadline = body.get("deadline_s")
        task: dict[str, Any] = {
            "id": tid,
            "kind": kind,
            "label": body.get("label") or f"{kind}-{tid[:4]}",
            "status": "queued",
            "requested_at": "2026-01-01T00:00:00Z",
            "requested_t": state.t,
            "deadline_at": None if deadline is None else "2026-01-01T00:01:00Z",
            "deadline_t": None if deadline is None else state.t + float(deadline),
            "constraint": body.get("constraint", "critical") if deadline is not None else None,
            "target": body.get("target"),
            "object": body.get("object"),
            "late": False,
            "completed_at": None,
            "slack_s": None,
            "error": None,
        }
        d = state.distance(task)
        task["estimate"] = {
            "time_left_s": d,
            "feasible": deadline is None or d <= float(deadline),
        }
        state.tasks[tid] = task
        state.publish(
            {"type": "task", "t": state.t, "event": {"seq": 1, "kind": "queued"}, "task": task}
        )
        return task

    @app.delete("/api/v1/tasks/{tid}")
    async def cancel(tid: str, request: Request) -> Any:
        check(request)
        task = state.tasks.get(tid)
        if task is None:
            return JSONResponse({"detail": f"task {tid!r} not found"}, status_code=404)
        if task["status"] in ("queued", "active"):
            state.finish(task, "cancelled")
        return task

    @app.post("/api/v1/robot/estop")
    async def estop(request: Request) -> dict[str, Any]:
        check(request)
        state.mode = "estopped"
        state.linear = 0.0
        state.publish({"type": "robot", **state.robot()})
        return state.robot()

    @app.post("/api/v1/robot/release")
    async def release(request: Request) -> dict[str, Any]:
        check(request)
        state.mode = "running"
        return state.robot()

    @app.websocket("/api/v1/stream")
    async def stream(ws: WebSocket) -> None:
        if state.token and ws.query_params.get("token") != state.token:
            await ws.close(code=4401)
            return
        await ws.accept()
        q: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        state.queues.add(q)
        try:
            await ws.send_json(state.snapshot())
            while True:
                await ws.send_json(await q.get())
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            state.queues.discard(q)

    app.mount("/", StaticFiles(directory=WEB_DIR, html=True), name="web")
    return app


if __name__ == "__main__":
    import sys

    import uvicorn

    uvicorn.run(
        create_standin(), host="127.0.0.1", port=int(sys.argv[1]) if len(sys.argv) > 1 else 8765
    )
