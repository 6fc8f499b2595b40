"""The planar arrangement of a drawing: everything drawn on the obstacle layers noded into one
planar graph (``nodes``), its faces by half-edges (``faces``), and the material they show by the
region rule and the fill rule, conservative for curves (``regions``). The exact curve pieces a
drawing is read into (lines, elliptic arcs, Bézier pieces of splines) are ``segments``; pushing
flattened rings away from the material is ``flatten``.

    from splinesynth.geometry.arrangement import Drawn, material_regions
    material = material_regions([Drawn(segments, "curve", "LINE #1A on layer BODY", "BODY"), ...],
                                gap=1e-6, chord=1e-3)
    material.regions   # outline (m, 2) CCW, holes CW, the items and sources that draw them
    material.dangling  # geometry that bounds nothing: source, length, a location
    material.warnings  # self-crossings (entity and point), open fill boundaries, ...
"""

from splinesynth.geometry.arrangement.regions import Dangling, Drawn, Material, MaterialRegion, material_regions

__all__ = ["Dangling", "Drawn", "Material", "MaterialRegion", "material_regions"]
