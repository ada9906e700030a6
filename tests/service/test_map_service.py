"""The service on a ROS map file: ``--map``, ``--start-pose``, the map frame over HTTP,
goals on free, occupied and unknown cells, and honest estimates for unknown places."""

from __future__ import annotations

import io
import math
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
from PIL import Image

from app.api.app import create_app
from app.client.format import task_line
from app.robot.setup import make_robot
from app.runtime.factory import build_loop
from tests.service.conftest import ManualMonotonic, Service, make_settings


@asynccontextmanager
async def map_service(tmp_path: Path, **overrides: Any) -> AsyncIterator[Service]:
    """The real factory path (``abbra serve --map apartment`` and friends), no thread."""
    values: dict[str, Any] = {"map": "apartment"}
    values.update(overrides)
    settings = make_settings(tmp_path, **values)
    mono = ManualMonotonic()
    setup = make_robot(settings)
    loop = build_loop(settings, setup=setup, monotonic=mono)
    app = create_app(settings, loop=loop, run_loop=False)
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://abbra.test") as client:
            yield Service(loop, client, setup.driver, setup.clock, mono, settings, app)  # type: ignore[arg-type]


async def test_the_map_reads_back_in_its_own_frame_with_its_picture(tmp_path: Path) -> None:
    async with map_service(tmp_path) as svc:
        body = (await svc.client.get("/api/v1/map")).json()
        assert body["origin"] == [-6.0, -4.5] and body["resolution"] == 0.05
        assert body["size"] == pytest.approx([12.0, 9.0])
        assert body["grid"]["image"] == "api/v1/map/image.png"  # relative to the page
        assert (body["grid"]["width"], body["grid"]["height"]) == (240, 180)
        assert body["walls"]  # the outlines of the occupied cells ...
        lean = (await svc.client.get("/api/v1/map", params={"walls": "false"})).json()
        assert lean["walls"] == [] and lean["grid"] == body["grid"]  # ... or not
        image = await svc.client.get("/" + body["grid"]["image"])
        assert image.status_code == 200 and image.headers["content-type"] == "image/png"
        png = Image.open(io.BytesIO(image.content))
        assert png.size == (240, 180) and png.mode == "L"
        again = await svc.client.get(
            "/api/v1/map/image", headers={"If-None-Match": image.headers["etag"]}
        )
        assert again.status_code == 304
        small = await svc.client.get("/api/v1/map/image", params={"max_px": 100})  # alias
        assert max(Image.open(io.BytesIO(small.content)).size) <= 100


async def test_a_world_of_walls_has_a_frame_but_no_picture(tmp_path: Path) -> None:
    async with map_service(tmp_path, map=None) as svc:
        body = (await svc.client.get("/api/v1/map")).json()
        assert body["origin"] == [0.0, 0.0] and body["grid"] is None
        missing = await svc.client.get("/api/v1/map/image")
        assert missing.status_code == 404 and missing.json()["field"] == "map"


async def test_the_robot_starts_on_the_free_cell_nearest_the_frame_origin(tmp_path: Path) -> None:
    async with map_service(tmp_path) as svc:
        await svc.cycles(1)
        pose = (await svc.client.get("/api/v1/robot")).json()["pose"]
        # (0, 0) is on the flat's middle wall (x -0.08..0.08): the start is just beside it
        assert 0.45 < math.hypot(pose["x"], pose["y"]) < 0.7 and abs(pose["y"]) < 0.1


async def test_start_pose_is_where_the_robot_starts(tmp_path: Path) -> None:
    async with map_service(tmp_path, start_pose="-4.5,-1.0,0.5") as svc:
        await svc.cycles(1)
        pose = (await svc.client.get("/api/v1/robot")).json()["pose"]
        assert (pose["x"], pose["y"], pose["heading"]) == pytest.approx((-4.5, -1.0, 0.5))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"start_pose": "0,0,0"}, r"--start-pose: \(0, 0\) is in an occupied cell of the map"),
        ({"start_pose": "-5.8,0,0"}, r"--start-pose: \(-5.8, 0\) is in an unknown cell"),
        ({"start_pose": "1,2"}, r"--start-pose: expected X,Y,HEADING"),
        ({"map": "no-such-map"}, r"--map: no such file 'no-such-map' \(bundled maps: apartment"),
        ({"scenario": "paper-1.1"}, r"--map: give --map or --scenario"),
    ],
)
def test_bad_map_options_name_the_option(
    tmp_path: Path, overrides: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        make_robot(make_settings(tmp_path, **{"map": "apartment", **overrides}))


async def test_goals_on_free_cells_are_taken_and_reached_others_get_422_naming_the_cell(
    tmp_path: Path,
) -> None:
    async with map_service(tmp_path) as svc:
        await svc.cycles(1)
        ok = await svc.post({"kind": "goto", "target": {"x": -3.0, "y": -3.5}, "deadline_s": 120})
        assert ok.status_code == 201, ok.text
        est = ok.json()["estimate"]
        assert est["time_left_s"] > 3.0 and est["feasible"] is True
        for target, words in [
            ((3.5, 3.0), "is in an occupied cell of the map (cell x=190, y=150"),  # the sofa
            ((5.8, 0.0), "is in an unknown cell of the map (cell x=236, y=90"),  # outside
            ((20.0, 0.0), "is outside the world (x -6..6, y -4.5..4.5 m)"),
        ]:
            bad = await svc.post({"kind": "goto", "target": {"x": target[0], "y": target[1]}})
            assert bad.status_code == 422, bad.text
            assert bad.json()["field"] == "target" and words in bad.json()["detail"]
        task_id = ok.json()["id"]
        await svc.run_until(lambda: svc.task(task_id).status == "completed", max_cycles=2000)


async def test_a_search_has_no_estimate_until_the_object_is_seen(tmp_path: Path) -> None:
    async with map_service(
        tmp_path, map=None, scenario="ros-apartment", scenario_tasks=False, driver="sim"
    ) as svc:
        await svc.cycles(1)
        posted = await svc.post({"kind": "find", "object": "red-ball", "deadline_s": 300})
        assert posted.status_code == 201, posted.text
        task = posted.json()
        assert task["estimate"] == {"time_left_s": None, "feasible": None}
        assert "est unknown" in task_line(task)
        await svc.cycles(3)
        live = (await svc.client.get(f"/api/v1/tasks/{task['id']}")).json()
        assert live["estimate"] == {"time_left_s": None, "feasible": None}
        library: Any = svc.loop.library
        await svc.run_until(lambda: "red-ball" in library.sightings(), max_cycles=3000)
        await svc.cycles(1)
        seen = (await svc.client.get(f"/api/v1/tasks/{task['id']}")).json()
        assert seen["status"] == "active"  # seen from afar: it still has to get there
        assert seen["estimate"]["time_left_s"] is not None
        assert seen["estimate"]["feasible"] is True
        assert "est ~" in task_line(seen)


def test_a_ros2_robot_plans_on_the_map_file_until_its_own_map_arrives(tmp_path: Path) -> None:
    setup = make_robot(make_settings(tmp_path, map="apartment", driver="ros2"))
    assert setup.world.occupancy is not None and setup.world.origin_m == (-6.0, -4.5)
    assert setup.map_known  # the map file plans; a map on the `map` topic replaces it


def test_a_parsed_start_pose_reads_as_its_text(tmp_path: Path) -> None:
    # abbra agent parses --start-pose into a tuple before the settings see it
    assert make_settings(tmp_path, start_pose=(1.0, 2.0, 0.5)).start_pose == "1.0,2.0,0.5"
