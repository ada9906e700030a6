"""Write the bundled example map, ``app/maps/apartment.yaml`` + ``apartment.pgm``.

A 12 x 9 m apartment at 0.05 m per pixel, saved the way ROS 2 ``map_saver`` saves a SLAM map
(trinary, P5 PGM: free 254, occupied 0, unknown 205 outside the walls), with its origin at
[-6.0, -4.5] so that the map frame's (0, 0) is the middle of the flat (on a wall, in fact:
the robot's default start is the free cell nearest it). Run: ``python scripts/make_example_map.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RES = 0.05
ORIGIN = (-6.0, -4.5)
W, H = 240, 180  # pixels: 12 x 9 m
OUT = Path(__file__).resolve().parent.parent / "app" / "maps"


def px(x: float, y: float) -> tuple[int, int]:
    """(col, row from the bottom) of a map-frame point."""
    return round((x - ORIGIN[0]) / RES), round((y - ORIGIN[1]) / RES)


def box(cells: np.ndarray, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
    c0, r0 = px(x0, y0)
    c1, r1 = px(x1, y1)
    cells[r0:r1, c0:c1] = value


def main() -> None:
    cells = np.full((H, W), 205, dtype=np.uint8)  # unknown outside
    box(cells, -5.5, -4.0, 5.5, 4.0, 0)  # walls of the flat...
    box(cells, -5.35, -3.85, 5.35, 3.85, 254)  # ...and the floor inside them
    box(cells, -0.08, -3.85, 0.08, 3.85, 0)  # the wall between left and right
    box(cells, -0.08, -1.0, 0.08, -0.1, 254)  # its door
    box(cells, -5.35, 0.92, 0.0, 1.08, 0)  # bedroom / living room (left half)
    box(cells, -3.0, 0.92, -2.1, 1.08, 254)  # bedroom door
    box(cells, 1.5, 0.42, 5.35, 0.58, 0)  # kitchen / study (right half)
    box(cells, 3.5, 0.42, 4.4, 0.58, 254)  # kitchen door
    box(cells, -4.1, -2.9, -2.9, -2.1, 0)  # a table
    box(cells, 2.5, 2.6, 4.5, 3.4, 0)  # a sofa
    box(cells, 4.75, -3.85, 5.35, -0.8, 0)  # the kitchen counter
    box(cells, -5.35, 2.4, -4.55, 3.85, 0)  # a wardrobe
    image = cells[::-1, :]  # the image's first row is the top of the map
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "apartment.pgm").write_bytes(f"P5\n{W} {H}\n255\n".encode() + image.tobytes())
    (OUT / "apartment.yaml").write_text(
        "image: apartment.pgm\n"
        "mode: trinary\n"
        f"resolution: {RES}\n"
        f"origin: [{ORIGIN[0]}, {ORIGIN[1]}, 0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"  # 0.25 (ROS 2 map_saver default) reads 205 as free
    )


if __name__ == "__main__":
    main()
