"""splinesynth: B-spline curves synthesized around obstacles by simulated annealing
(Malhotra, Oliver and Tu, ASME J. Mech. Design 118(1), 1996)."""

from .errors import ExportError, InfeasibleError, InputError, SynthError
from .geometry.bspline import BSplineCurve
from .geometry.obstacles import Obstacle
from .geometry.surface import BSplineSurface
from .problem import Problem, load_problem, make_problem
from .result import COST_TERMS, Result, SurfaceResult, Trace
from .surface_problem import SurfaceProblem, make_surface_problem

__version__ = "0.1.0"

__all__ = [
    "BSplineCurve", "BSplineSurface", "COST_TERMS", "ExportError", "InfeasibleError", "InputError",
    "Obstacle", "Problem", "Result", "SurfaceProblem", "SurfaceResult", "SynthError", "Trace", "load_problem",
    "make_problem", "make_surface_problem", "read_curve", "read_obstacles", "read_surface", "synthesize", "write",
    "__version__",
]


def synthesize(problem: "Problem | SurfaceProblem", seed: int | None = None) -> "Result | SurfaceResult":
    """Run the annealer on a problem (seed: the problem's ``anneal.seed`` unless given): a
    Problem gives a Result (a curve), a SurfaceProblem a SurfaceResult (a patch)."""
    if isinstance(problem, SurfaceProblem):
        from .pipeline.surface_synth import run_surface
        return run_surface(problem, seed=seed)
    from .pipeline.synth import run
    return run(problem, seed=seed)


def read_obstacles(path) -> list[Obstacle]:
    """The obstacles of a drawing (DXF: planar) or of a mesh file (.stl .obj .ply .off: solid,
    one per body), each with its convex pieces."""
    from pathlib import Path
    from .io.stl import SUFFIXES
    if Path(path).suffix.lower() in SUFFIXES:
        from .io.stl import read_solids
        return list(read_solids(path).obstacles)
    from .io.dxf import read_drawing
    return list(read_drawing(path).obstacles)


def read_surface(path) -> BSplineSurface:
    """The surface of a STEP-like JSON file written by ``write(result, "patch.json")``, exactly."""
    from .io.step_json import read_surface as _read_surface
    return _read_surface(path)


def read_curve(path) -> BSplineCurve:
    """The curve of a STEP-like JSON file written by ``write(result, "curve.json")``, exactly."""
    from .io.step_json import read_curve as _read_curve
    return _read_curve(path)


def write(result: Result, path) -> "object":
    """Write a result in the format its extension names (.dxf, ...), atomically."""
    from .io.writers import write as _write
    return _write(result, path)
