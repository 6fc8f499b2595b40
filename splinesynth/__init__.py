"""splinesynth: B-spline curves synthesized around obstacles by simulated annealing
(Malhotra, Oliver and Tu, ASME J. Mech. Design 118(1), 1996)."""

from splinesynth._version import __version__
from splinesynth.errors import ExportError, InfeasibleError, InputError, SynthError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.geometry.surface import BSplineSurface
from splinesynth.io.readers import load_problem
from splinesynth.model.problem import Problem, make_problem
from splinesynth.model.result import COST_TERMS, Result, SurfaceResult, Trace
from splinesynth.model.surface_problem import SurfaceProblem, make_surface_problem

__all__ = [
    "BSplineCurve",
    "BSplineSurface",
    "COST_TERMS",
    "ExportError",
    "InfeasibleError",
    "InputError",
    "Obstacle",
    "Problem",
    "Result",
    "SurfaceProblem",
    "SurfaceResult",
    "SynthError",
    "Trace",
    "load_problem",
    "make_problem",
    "make_surface_problem",
    "read_curve",
    "read_obstacles",
    "read_surface",
    "synthesize",
    "write",
    "__version__",
]


def synthesize(problem: "Problem | SurfaceProblem", seed: int | None = None) -> "Result | SurfaceResult":
    """Run the annealer on a problem (seed: the problem's ``anneal.seed`` unless given): a
    Problem gives a Result (a curve), a SurfaceProblem a SurfaceResult (a patch)."""
    if isinstance(problem, SurfaceProblem):
        from splinesynth.pipeline.surface import run_surface

        return run_surface(problem, seed=seed)
    from splinesynth.pipeline.curve import run

    return run(problem, seed=seed)


def read_obstacles(path) -> list[Obstacle]:
    """The obstacles of a drawing (DXF: planar) or of a mesh file (.stl .obj .ply .off: solid,
    one per body), each with its convex pieces."""
    from splinesynth.io.readers import read_scene

    return list(read_scene(path).obstacles)


def read_surface(path) -> BSplineSurface:
    """The surface of a STEP-like JSON file written by ``write(result, "patch.json")``, exactly."""
    from splinesynth.io.step_json import read_surface as _read_surface

    return _read_surface(path)


def read_curve(path) -> BSplineCurve:
    """The curve of a STEP-like JSON file written by ``write(result, "curve.json")``, exactly."""
    from splinesynth.io.step_json import read_curve as _read_curve

    return _read_curve(path)


def write(result: Result | SurfaceResult, path) -> "object":
    """Write a result in the format its extension names (.dxf, ...), atomically."""
    from splinesynth.io.writers import write as _write

    return _write(result, path)
