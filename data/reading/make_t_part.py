"""Write data/reading/t-part.dxf and its settings, the drawing of the README's *Reading drawings*.

A T-shaped part drawn as a draftsman draws it, not as closed outlines: the flange is four LINEs,
the stem two LINEs that end in the middle of the flange's lower edge (T-junctions) and an ARC;
two CIRCLEs on layer HOLES, a centre line on layer CENTER (it bounds nothing), and the path as a
chain of three LINEs on layer PATH. Millimetres. Re-runnable and deterministic (ezdxf's fixed
metadata). The README's pictures of it::

    .venv/bin/python data/reading/make_t_part.py
    .venv/bin/splinesynth inspect data/reading/t-part.dxf --png docs/reading-t-part.png
    .venv/bin/splinesynth synth data/reading/t-part.dxf -o out/t-part.dxf -o docs/reading-t-part-route.png --no-rrd
"""

from __future__ import annotations

from pathlib import Path

import ezdxf

HERE = Path(__file__).resolve().parent
SETTINGS = "[cost]\ntolerance = 2.0\n[anneal]\nseed = 12345678\n"


def write(target: Path) -> None:
    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4  # mm
    msp = doc.modelspace()
    body = {"layer": "BODY"}
    for a, b in [((0, 30), (60, 30)), ((60, 30), (60, 40)), ((60, 40), (0, 40)), ((0, 40), (0, 30))]:
        msp.add_line(a, b, dxfattribs=body)  # the flange
    msp.add_line((24, 30), (24, 8), dxfattribs=body)  # the stem's sides end on the flange's lower edge
    msp.add_line((36, 8), (36, 30), dxfattribs=body)
    msp.add_arc((30, 8), 6, 180, 360, dxfattribs=body)  # its round end
    for x in (10, 50):
        msp.add_circle((x, 35), 2.5, dxfattribs={"layer": "HOLES"})
    msp.add_line((30, 2), (30, 26), dxfattribs={"layer": "CENTER"})
    path = [(5, 18), (20, 18), (48, 20), (58, 22)]
    for a, b in zip(path, path[1:]):
        msp.add_line(a, b, dxfattribs={"layer": "PATH"})
    doc.saveas(target)
    target.with_suffix(".toml").write_text(SETTINGS)


if __name__ == "__main__":
    write(HERE / "t-part.dxf")
