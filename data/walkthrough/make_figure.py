"""Draw docs/walkthrough-bracket.png, the picture of the README's walk-through: the cable routed across
bracket.dxf inside its housing, as ``splinesynth synth ... -o cable.png`` draws it (zoomed to the
keep-in region, as the preview now does by itself), with the legend moved beside the housing so it
covers no part, and small enough for the repository: 110 dpi, 64 colours. It runs the same synthesis
in process (the same problem and seed give bit-identical control points) and renders it with the
same function (``splinesynth.io.preview``).

``.venv/bin/python data/walkthrough/make_figure.py [OUT.png]`` (about as long as one synth run).
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image

import splinesynth as ss
from splinesynth.io.preview import render

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DRAWING = HERE / "bracket.dxf"
MARGIN = 6.0  # mm of the housing's wall shown around its inner outline
DPI = 110


def main(argv: list[str]) -> int:
    """Synthesize the walk-through's route (keep-in OUTLINE, tolerance 2.5 mm, the default seed) and
    write the zoomed preview."""
    target = Path(argv[0]) if argv else ROOT / "docs" / "walkthrough-bracket.png"
    problem = ss.load_problem(DRAWING, import_options={"keep_in_layer": "OUTLINE"}, cost={"tolerance": "2.5mm"})
    result = ss.synthesize(problem)
    figure = render(result)
    ax = figure.axes[0]
    # the housing: the keep-in obstacle's hole is the inner wall
    (keep_in,) = [o for o in problem.obstacles if "keep-in" in o.source]
    (wall,) = keep_in.holes
    lo, hi = wall.min(axis=0), wall.max(axis=0)
    ax.set_aspect("equal", adjustable="box")  # fixed limits: the box adapts, not the data range
    ax.set_xlim(lo[0] - MARGIN, hi[0] + MARGIN)
    ax.set_ylim(lo[1] - MARGIN, hi[1] + MARGIN)
    legend = ax.get_legend()  # beside the housing, not over its upper-right boss
    legend.set_loc("upper left")
    legend.set_bbox_to_anchor((1.01, 1.0))
    figure.savefig(target, dpi=DPI, bbox_inches="tight")
    with Image.open(target) as picture:  # a 64-colour palette: a third of the bytes, the same look
        small = picture.convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    small.save(target, optimize=True)
    print(f"wrote {target}: clearance {result.clearance:.6g} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
