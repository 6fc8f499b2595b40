"""Draw docs/walkthrough-bracket.png, the picture of the README's walk-through: the cable routed across
bracket.dxf inside its housing, as ``splinesynth synth ... -o cable.png`` draws it (zoomed to the
keep-in region, the legend where it hides least), stored with a 64-colour palette (a third of the
bytes, the same look). It runs the same synthesis as the walk-through's command and draws with the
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


def main(argv: list[str]) -> int:
    """Synthesize the walk-through's route (keep-in OUTLINE, tolerance 2.5 mm, the default seed) and
    write its preview."""
    target = Path(argv[0]) if argv else ROOT / "docs" / "walkthrough-bracket.png"
    problem = ss.load_problem(DRAWING, import_options={"keep_in_layer": "OUTLINE"}, cost={"tolerance": "2.5mm"})
    result = ss.synthesize(problem)
    picture = Image.fromarray(render(result))
    picture.quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(target, optimize=True)
    print(f"wrote {target}: clearance {result.clearance:.6g} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
