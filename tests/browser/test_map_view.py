"""The map's pan and zoom, and a 4,000 × 4,000 grid map drawn as one image on a phone.

The grid test builds the map picture in the page (a PNG the size of a big ROS map), hands it
to the dashboard as a grid map, and checks that cells land where the map frame says, that the
walls are not drawn as segments, and how long decoding and a pan/zoom frame take (printed,
not asserted: figures go in RESULTS.md).
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from PIL import Image, ImageDraw
from playwright.sync_api import Route, expect

from tests.browser.harness import Server, Watched, choose, click_world, wait_live

pytestmark = pytest.mark.browser


def test_the_wheel_zooms_about_the_pointer_and_a_drag_pans_without_placing_a_target(
    desktop: Watched, server: Server
) -> None:
    page = desktop.page
    wait_live(page)
    choose(page, "kind-group", "goto")
    box = page.locator("#map").bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] * 0.3, box["y"] + box["height"] * 0.6
    before = page.evaluate(f"() => window.abbra.mapView.vp.toWorld({x - box['x']}, {y - box['y']})")
    page.mouse.move(x, y)
    page.mouse.wheel(0, -600)
    page.wait_for_function("() => window.abbra.mapView.vp.zoom > 2")
    after = page.evaluate(f"() => window.abbra.mapView.vp.toWorld({x - box['x']}, {y - box['y']})")
    assert after == pytest.approx(before, abs=1e-6)  # the point under the pointer stays

    centre = page.evaluate("() => [window.abbra.mapView.vp.cx, window.abbra.mapView.vp.cy]")
    page.mouse.down()
    page.mouse.move(x + 80, y + 40, steps=8)
    page.mouse.up()
    moved = page.evaluate("() => [window.abbra.mapView.vp.cx, window.abbra.mapView.vp.cy]")
    assert moved[0] < centre[0] and moved[1] > centre[1]  # dragged right and down: view moves
    expect(page.locator("#target-x")).to_have_value("")  # a drag is not a click

    click_world(page, 3.0, 4.0)  # clicks still land on the right world point when zoomed
    expect(page.locator("#target-x")).to_have_value("3.0")
    expect(page.locator("#target-y")).to_have_value("4.0")
    page.click("#zoom-fit")
    assert page.evaluate("() => window.abbra.mapView.vp.zoom") == 1
    desktop.assert_no_errors()


BIG_GRID = """async () => {
  const W = 4000, H = 4000, RES = 0.05, ORIGIN = [-10, -10];
  const url = "grid-test.png";  // answered by the test (page.route) with grid_png()
  const { store, mapView } = window.abbra;
  const t0 = performance.now();
  const grid = { image: url, width: W, height: H, free: 254, occupied: 0, unknown: 205 };
  store.map = { ...store.map, origin: ORIGIN, size: [W * RES, H * RES], resolution: RES,
                walls: [], grid };
  mapView.resize();
  while (!mapView.floor.ready) await new Promise((r) => setTimeout(r, 20));
  const loadMs = performance.now() - t0;
  mapView.draw();  // asks for the copy this zoom needs
  while (mapView.floor.levels.includes(null)) await new Promise((r) => setTimeout(r, 20));
  const frames = [];
  const vp = mapView.vp;
  for (let i = 0; i < 60; i++) {
    await new Promise((r) => requestAnimationFrame(r));
    const f0 = performance.now();
    if (i < 30) vp.zoomAt(mapView.cssW / 2, mapView.cssH / 2, 1.12);
    else vp.panBy(7, -5);
    mapView.draw();
    frames.push(performance.now() - f0);
  }
  vp.fit(false);
  vp.zoomAt(mapView.cssW / 2, mapView.cssH / 2, 6);
  mapView.draw();
  const sample = (x, y) => {
    const [px, py] = mapView.toPx(x, y);
    const d = mapView.dpr;
    return [...mapView.ctx.getImageData(Math.round(px * d), Math.round(py * d), 1, 1).data];
  };
  const cx = vp.cx, cy = vp.cy;
  // The wall column nearest the view's centre, and the free cell half-way to the next one.
  const col = Math.round(((cx - ORIGIN[0]) / RES) / 100) * 100;
  const wallX = ORIGIN[0] + (col + 5) * RES, freeX = ORIGIN[0] + (col + 50) * RES;
  frames.sort((a, b) => a - b);
  return { loadMs, p50: frames[30], p95: frames[57], max: frames[59],
           wall: sample(wallX, cy), free: sample(freeX, cy), bitmap: [mapView.floor.bitmap.width,
           mapView.floor.bitmap.height], walls: store.map.walls.length };
}"""


def grid_png() -> bytes:
    """A 4,000 x 4,000 map at map_saver's levels: 200 rows unknown at the top, 39 walls."""
    image = Image.new("L", (4000, 4000), 254)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, 3999, 199), fill=205)
    for i in range(1, 40):
        draw.rectangle((100 * i, 200, 100 * i + 9, 3599), fill=0)
    out = io.BytesIO()
    image.save(out, format="PNG")
    return out.getvalue()


def _near(rgb: list[int], want: tuple[int, int, int], tol: int = 14) -> bool:
    return all(abs(a - b) <= tol for a, b in zip(rgb[:3], want, strict=True))


def test_a_4000_by_4000_grid_map_is_one_image_cells_in_place_smooth_on_a_phone(
    phone: Watched, server: Server, artifacts: Path
) -> None:
    page = phone.page
    png = grid_png()
    asked: list[str] = []

    def answer(route: Route) -> None:
        asked.append(route.request.url)
        route.fulfill(status=200, content_type="image/png", body=png)

    page.route("**/grid-test.png*", answer)
    wait_live(page)
    out = page.evaluate(BIG_GRID)
    assert len(asked) == 1 and asked[0].endswith("grid-test.png?max_px=2048")  # once, phone size
    print(
        f"\n4000x4000 grid map on a phone viewport: decode+theme {out['loadMs']:.0f} ms once; "
        f"pan/zoom frame p50 {out['p50']:.2f} ms, p95 {out['p95']:.2f} ms, max {out['max']:.2f} ms"
    )
    assert out["bitmap"] == [4000, 4000]  # the server would have scaled it; this one did not
    assert out["walls"] == 0
    assert _near(out["wall"], (203, 213, 225)), out["wall"]  # an occupied cell, in place
    assert _near(out["free"], (17, 26, 43)), out["free"]  # a free cell between two walls
    page.locator("#map").screenshot(path=str(artifacts / "dashboard-phone-grid-map-zoomed.png"))
    page.click("#zoom-fit")
    page.locator("#map").screenshot(path=str(artifacts / "dashboard-phone-grid-map.png"))
    phone.assert_no_errors()
