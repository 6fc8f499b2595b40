"""Write data/walkthrough/bracket.dxf: the drawing of the README's walk-through ("routing a cable across
a bracket"), drawn the way a mechanical drawing is, so the walk-through shows what a user meets.

A mounting plate inside a housing, millimetres ($INSUNITS = 4), 180 x 110 mm:

- OUTLINE: the housing's inner wall, a rounded rectangle (LWPOLYLINE with bulges). The walk-through
  routes with ``--keep-in-layer OUTLINE``: the cable stays inside the wall.
- PARTS: four corner bosses (CIRCLEs), an L-shaped bracket and a U-shaped channel (nonconvex closed
  LWPOLYLINEs), a capacitor block drawn as a rectangle with a solid HATCH on the same boundary (a
  fill is material, never a hole), and a T-shaped rib drawn as loose LINEs whose stem ends on the
  flange's edge (T-junctions).
- HOLES: the bracket's two screw holes (CIRCLEs inside a part: holes in it, by even-odd nesting across
  layers) and two standoff screws standing free on the plate (obstacles).
- DIMENSIONS, TEXT: linear and radial dimensions, a title, labels and a note (TEXT, MTEXT): annotation,
  which the importer ignores.
- PATH: the cable's rough route from connector J1 to J2, three LINEs drawn out of order and one of
  them reversed: the importer joins them into one chain.

Re-runnable and byte-identical (ezdxf's fixed metadata: no timestamps or GUIDs):
``.venv/bin/python data/walkthrough/make_bracket.py`` rewrites bracket.dxf beside this script.
"""

from __future__ import annotations

import sys
from collections import OrderedDict
from pathlib import Path

import ezdxf
from ezdxf.enums import TextEntityAlignment

HERE = Path(__file__).resolve().parent
WIDTH, HEIGHT, CORNER = 180.0, 110.0, 8.0  # the housing's inner wall, mm
J1, J2, J3 = (16.0, 58.0), (164.0, 46.0), (164.0, 78.0)  # connectors: the cable runs J1 -> J2 (J3: the variant)
BULGE_90 = 0.41421356237309503  # tan(90 deg / 4): a quarter-circle corner

LAYERS = {  # name: (ACI colour, linetype)
    "OUTLINE": (7, "CONTINUOUS"),
    "PARTS": (4, "CONTINUOUS"),
    "HOLES": (1, "CONTINUOUS"),
    "DIMENSIONS": (3, "CONTINUOUS"),
    "TEXT": (2, "CONTINUOUS"),
    "PATH": (6, "DASHED"),
}


def rounded_rectangle(w: float, h: float, r: float) -> list[tuple[float, float, float, float, float]]:
    """LWPOLYLINE vertices (x, y, start width, end width, bulge) of a w x h rectangle at the origin whose
    corners are quarter circles of radius r (counter-clockwise, so the bulges are positive)."""
    b = BULGE_90
    return [
        (r, 0, 0, 0, 0),
        (w - r, 0, 0, 0, b),
        (w, r, 0, 0, 0),
        (w, h - r, 0, 0, b),
        (w - r, h, 0, 0, 0),
        (r, h, 0, 0, b),
        (0, h - r, 0, 0, 0),
        (0, r, 0, 0, b),
    ]


def draw(doc: ezdxf.document.Drawing) -> None:
    """Everything of the drawing, layer by layer (see the module docstring)."""
    msp = doc.modelspace()
    for name, (color, linetype) in LAYERS.items():
        doc.layers.add(name, color=color, linetype=linetype)

    # the housing's inner wall
    msp.add_lwpolyline(
        rounded_rectangle(WIDTH, HEIGHT, CORNER), format="xyseb", close=True, dxfattribs={"layer": "OUTLINE"}
    )

    # corner bosses (drawn without their bores: a bore inside a boss cannot matter to a route, and a ring
    # costs ~30 convex pieces, which the route search pays for on every run)
    for cx, cy in ((14, 14), (166, 14), (14, 96), (166, 96)):
        msp.add_circle((cx, cy), 7.0, dxfattribs={"layer": "PARTS"})

    # an L-shaped bracket (nonconvex) with two screw holes
    l_bracket = [(40, 22), (92, 22), (92, 34), (53, 34), (53, 80), (40, 80)]
    msp.add_lwpolyline(l_bracket, close=True, dxfattribs={"layer": "PARTS"})
    msp.add_circle((80, 28), 2.6, dxfattribs={"layer": "HOLES"})
    msp.add_circle((46.5, 70), 2.6, dxfattribs={"layer": "HOLES"})

    # a U-shaped channel (nonconvex), open upwards
    channel = [(108, 50), (146, 50), (146, 92), (136, 92), (136, 60), (118, 60), (118, 92), (108, 92)]
    msp.add_lwpolyline(channel, close=True, dxfattribs={"layer": "PARTS"})

    # a capacitor block: its outline and a solid hatch on the same boundary (one filled part)
    block = [(66, 62), (94, 62), (94, 84), (66, 84)]
    msp.add_lwpolyline(block, close=True, dxfattribs={"layer": "PARTS"})
    hatch = msp.add_hatch(color=8, dxfattribs={"layer": "PARTS"})
    hatch.paths.add_polyline_path(block, is_closed=True)

    # a T-shaped rib of loose LINEs: the stem's two lines end on the flange's upper edge (T-junctions)
    flange = [(112, 12), (150, 12), (150, 20), (112, 20)]
    for a, b in zip(flange, flange[1:] + flange[:1], strict=True):
        msp.add_line(a, b, dxfattribs={"layer": "PARTS"})
    msp.add_line((127, 20), (127, 34), dxfattribs={"layer": "PARTS"})
    msp.add_line((135, 20), (135, 34), dxfattribs={"layer": "PARTS"})
    msp.add_line((127, 34), (135, 34), dxfattribs={"layer": "PARTS"})

    # two standoff screws on the plate
    msp.add_circle((100, 44), 3.0, dxfattribs={"layer": "HOLES"})
    msp.add_circle((30, 40), 3.0, dxfattribs={"layer": "HOLES"})

    # the cable's rough route, J1 -> J2: three LINEs, drawn out of order, the middle one reversed
    via_1, via_2 = (60, 44), (104, 38)
    msp.add_line(J1, via_1, dxfattribs={"layer": "PATH"})
    msp.add_line(via_2, J2, dxfattribs={"layer": "PATH"})
    msp.add_line(via_2, via_1, dxfattribs={"layer": "PATH"})

    # annotation (ignored by the importer)
    dim = {"layer": "DIMENSIONS"}
    msp.add_linear_dim(base=(0, -12), p1=(0, 0), p2=(WIDTH, 0), dimstyle="EZDXF", dxfattribs=dim).render()
    msp.add_linear_dim(base=(-12, 0), p1=(0, 0), p2=(0, HEIGHT), angle=90, dimstyle="EZDXF", dxfattribs=dim).render()
    msp.add_linear_dim(base=(40, 88), p1=(40, 80), p2=(53, 80), dimstyle="EZDXF", dxfattribs=dim).render()
    msp.add_radius_dim(center=(166, 96), radius=7.0, angle=200, dimstyle="EZDXF", dxfattribs=dim).render()
    text = {"layer": "TEXT", "height": 3.5}
    msp.add_text("MOUNTING PLATE MP-17", dxfattribs={**text, "height": 5}).set_placement(
        (WIDTH / 2, HEIGHT + 8), align=TextEntityAlignment.BOTTOM_CENTER
    )
    msp.add_text("J1", dxfattribs=text).set_placement((J1[0] - 4, J1[1] + 3), align=TextEntityAlignment.BOTTOM_LEFT)
    msp.add_text("J2", dxfattribs=text).set_placement((J2[0] - 4, J2[1] + 3), align=TextEntityAlignment.BOTTOM_LEFT)
    msp.add_text("J3", dxfattribs=text).set_placement((J3[0] - 4, J3[1] + 3), align=TextEntityAlignment.BOTTOM_LEFT)
    msp.add_text("C1", dxfattribs=text).set_placement((80, 73), align=TextEntityAlignment.MIDDLE_CENTER)
    msp.add_mtext(
        "ALL DIMENSIONS IN MM\\PBOSSES M6, 4x", dxfattribs={"layer": "TEXT", "char_height": 2.5}
    ).set_location((WIDTH + 6, 20))


def main(argv: list[str]) -> int:
    """Write bracket.dxf (or the file given) and say where."""
    target = Path(argv[0]) if argv else HERE / "bracket.dxf"
    ezdxf.options.write_fixed_meta_data_for_testing = True  # no timestamps or GUIDs: reproducible files
    doc = ezdxf.new("R2010", units=ezdxf.units.MM, setup=True)
    draw(doc)
    # ezdxf adds a CLASS per entity type in use from a set, so their order follows the string hash
    # (PYTHONHASHSEED): add them now and sort them, and the export keeps that order
    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = OrderedDict(sorted(doc.classes.classes.items()))
    doc.saveas(target)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
