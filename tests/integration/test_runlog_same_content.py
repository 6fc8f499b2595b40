"""The fast run-log writer records what the plain one did (``runlog_reference.py``): the same
entities, components, arrow types, values, timelines and blueprint, read back with rerun's own
reader, for hand-built runs of every kind and for the real designs in ``data/designs`` and the
paper's fig09. The comparison itself is shown to see a change of one value, one index and one
axis range, and to ignore what differs between any two writes (row ids, times, random ids)."""

from __future__ import annotations

import dataclasses
import pickle
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import splinesynth as ss
from splinesynth.io.runlog import catalog, common, curve
from splinesynth.io.runlog.common import property_batches, recording_properties
from splinesynth.io.runlog.curve import warm_up_imports, write_rrd
from tests.integration.runlog_reference import UUID, canonical, reference_rrd
from tests.integration.test_output_overhead import sheet_obstacles, sheet_result
from tests.integration.test_outputs_3d import make_curve_result
from tests.integration.test_runlog import make_result
from tests.integration.test_surface_outputs import make_surface_result

ROOT = Path(__file__).resolve().parents[2]
REFUSED = ("bad_key.dxf", "no_path.dxf")  # data/designs/broken: refused on purpose, nothing to log
DESIGNS = sorted(
    p for p in (ROOT / "data/designs").rglob("*") if p.suffix.lower() in (".dxf", ".stl") and p.name not in REFUSED
)


def with_variable_knots(result):
    """The run with knots that move in every outer loop and a result curve on other knots."""
    knots = result.curve.knots
    interior = slice(result.curve.order, len(knots) - result.curve.order)
    steps = len(result.trace)
    moving = np.repeat(knots[None], steps, axis=0)
    moving[:, interior] += np.linspace(0.3, 0.0, steps)[:, None] * np.diff(knots)[interior][None]
    trace = dataclasses.replace(result.trace, knots=moving, best_knots=moving[::-1].copy())
    return dataclasses.replace(result, curve=result.curve.with_knots(moving[0]), trace=trace)


def without_trace(result):
    """The run with no outer loop logged (an anneal that stopped at once)."""
    trace = result.trace
    empty = {
        f.name: getattr(trace, f.name)[:0]
        for f in dataclasses.fields(trace)
        if isinstance(getattr(trace, f.name), np.ndarray)
    }
    return dataclasses.replace(result, trace=dataclasses.replace(trace, **empty))


def with_nan_acceptance(result):
    """A run whose acceptance panel has no finite value: that panel gets no y range."""
    return dataclasses.replace(
        result, trace=dataclasses.replace(result.trace, acceptance=np.full(len(result.trace), np.nan))
    )


HAND_BUILT = {
    "planar": lambda: make_result(source="designs/bracket.dxf"),
    "planar, built in memory": lambda: make_result(steps=7),
    "space curve": lambda: make_result(steps=6, dim=3),
    "variable knots": lambda: with_variable_knots(make_result(steps=9)),
    "empty trace": lambda: without_trace(make_result(steps=3)),
    "no acceptance range": lambda: with_nan_acceptance(make_result(steps=8)),
    "solid obstacles": make_curve_result,
    "sheet of many pieces": lambda: sheet_result(sheet_obstacles(rows=4, columns=8)),
    "surface": make_surface_result,
}


@pytest.fixture(autouse=True)
def strict_mode():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def assert_same(result, tmp_path: Path, writes: int = 1) -> None:
    want = canonical(reference_rrd(result, tmp_path / "reference.rrd"))
    # the first write of a kind of run in a process has rerun make its blueprint, later ones replay it
    for k in range(writes):
        got = canonical(write_rrd(result, tmp_path / f"fast{k}.rrd"))
        for part in want:
            assert got[part] == want[part], f"write {k}: {part} differs"


@pytest.mark.parametrize("case", HAND_BUILT)
def test_hand_built_runs_record_what_the_plain_writer_did(case, tmp_path):
    assert_same(HAND_BUILT[case](), tmp_path, writes=2)


def new_process_catalog(path: Path | None, entries: dict | None = None) -> None:
    """The catalog as a new process finds it: the file ``path``, nothing made or loaded yet."""
    catalog.use(path, entries)
    for cached in (common.fixed, common.component, curve.fixed_columns):
        cached.cache_clear()


@pytest.fixture
def own_catalog(tmp_path):
    """A catalog file of the test's own, empty at first; the default one again afterwards."""
    new_process_catalog(tmp_path / "catalog.pickle")
    yield tmp_path / "catalog.pickle"
    new_process_catalog(None)


def test_blueprints_made_at_the_warm_up_get_each_runs_ranges(tmp_path, own_catalog):
    """The writer process makes (or loads) the blueprints while the search runs, from made-up y ranges."""
    warm_up_imports()
    kept = catalog.loads(own_catalog.read_bytes())
    assert sorted(k[1] for k in kept if k[0] == "blueprint") == ["curve2d", "curve3d", "surface"]
    for case in ("planar", "space curve", "surface"):
        (tmp_path / case).mkdir()
        assert_same(HAND_BUILT[case](), tmp_path / case)


@pytest.mark.parametrize("case", ["planar", "solid obstacles", "surface"])
def test_what_rerun_made_once_is_kept_and_written_the_same_from_the_file(case, tmp_path, own_catalog):
    """A first write has rerun make the catalog's entries and keeps them; a new process loads
    them from the file and writes the same content."""
    assert_same(HAND_BUILT[case](), tmp_path)
    made = catalog.loads(own_catalog.read_bytes())
    assert {k[0] for k in made} == {"blueprint", "component", "fixed"}
    new_process_catalog(own_catalog)
    assert_same(HAND_BUILT[case](), tmp_path)
    assert catalog.loads(own_catalog.read_bytes()).keys() == made.keys()  # nothing new was made


def test_the_catalog_is_named_by_its_makers_and_kept_beside_the_writer(own_catalog):
    """The cache file is named by rerun's and pyarrow's versions and this folder's source, and
    kept in its __pycache__, else in the user's cache folder."""
    new_process_catalog(None)
    first, second = catalog.cache_files()
    assert first.name == second.name and first.name.startswith(f"rerun-catalog-{rr.__version__}-pyarrow")
    assert first.parent == Path(common.__file__).parent / "__pycache__"
    assert second.parent.name == "splinesynth"


def test_where_the_package_is_not_writable_the_catalog_goes_to_the_users_cache(tmp_path, monkeypatch):
    package = tmp_path / "package"
    package.mkdir()
    (package / "__pycache__").write_text("a file where the folder would be: it cannot be made")
    monkeypatch.setattr(catalog, "HERE", package)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    new_process_catalog(None, {})
    try:
        assert_same(HAND_BUILT["planar"](), tmp_path)
        (kept,) = (tmp_path / "cache" / "splinesynth").glob("rerun-catalog-*.pickle")
        written = kept.stat().st_mtime_ns
        new_process_catalog(None)
        assert_same(HAND_BUILT["planar"](), tmp_path)  # loaded from there: nothing new made, nothing saved
        assert kept.stat().st_mtime_ns == written and catalog._entries
    finally:
        new_process_catalog(None)


class _Touches:
    """Unpickled by a plain pickle.loads, it would create ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_catalog_file_that_is_not_plain_values_is_ignored_not_run(tmp_path, own_catalog):
    marker = tmp_path / "ran"
    own_catalog.write_bytes(pickle.dumps({("component", "Points2D", "positions"): _Touches(marker)}))
    new_process_catalog(own_catalog)
    assert_same(HAND_BUILT["planar"](), tmp_path)  # made again by rerun
    assert not marker.exists()
    assert ("component", "Points2D", "positions") in catalog.loads(own_catalog.read_bytes())  # and kept


@pytest.mark.subprocess
def test_a_process_with_the_catalog_kept_writes_without_importing_rerun(tmp_path):
    """The point of the catalog: once kept, a process writes run logs of every kind with rerun's
    bindings alone (``import rerun`` costs ~0.45 s of CPU)."""
    results = {case: HAND_BUILT[case]() for case in ("planar", "solid obstacles", "surface")}
    stub = results["surface"].problem  # a test's class: as a plain namespace, the other process need not import tests
    results["surface"] = dataclasses.replace(results["surface"], problem=SimpleNamespace(**vars(stub)))
    for result in results.values():
        write_rrd(result, tmp_path / "kept.rrd")  # the default catalog file gets what these need
    (tmp_path / "results.pickle").write_bytes(pickle.dumps(results))
    code = (
        "import pickle, sys\n"
        "from splinesynth.io.runlog.curve import warm_up_imports, write_rrd\n"
        "warm_up_imports()\n"
        f"results = pickle.loads(open({str(tmp_path / 'results.pickle')!r}, 'rb').read())\n"
        "for i, result in enumerate(results.values()):\n"
        f"    write_rrd(result, {str(tmp_path)!r} + f'/{{i}}.rrd')\n"
        "print('rerun' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert run.stdout.strip() == "False"
    for i, result in enumerate(results.values()):
        assert canonical(tmp_path / f"{i}.rrd") == canonical(reference_rrd(result, tmp_path / "reference.rrd"))


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")  # data/designs/broken warns of what is wrong with it
@pytest.mark.parametrize("design", [*DESIGNS, ROOT / "data/paper/fig09.dxf"], ids=lambda p: str(p.relative_to(ROOT)))
def test_real_designs_record_what_the_plain_writer_did(design, tmp_path):
    assert_same(ss.synthesize(ss.load_problem(design)), tmp_path)


def test_the_comparison_sees_one_value_one_index_and_one_axis_range(tmp_path):
    result = make_result(steps=8)
    base = canonical(reference_rrd(result, tmp_path / "a.rrd"))
    assert canonical(reference_rrd(result, tmp_path / "b.rrd")) == base  # new row ids, times and blueprint ids
    trace = result.trace
    temperature = trace.temperature.copy()
    temperature[3] *= 1 + 1e-12
    hotter = dataclasses.replace(result, trace=dataclasses.replace(trace, temperature=temperature))
    evaluations = trace.evaluations.copy()
    evaluations[-1] += 1
    later = dataclasses.replace(result, trace=dataclasses.replace(trace, evaluations=evaluations))
    for changed, part in ((hotter, "recording"), (later, "recording"), (with_nan_acceptance(result), "blueprint")):
        assert canonical(reference_rrd(changed, tmp_path / "c.rrd"))[part] != base[part]


def test_every_file_gets_new_view_ids_that_its_layout_names(tmp_path):
    result = make_result(steps=5)
    files = [write_rrd(result, tmp_path / f"{k}.rrd") for k in range(2)]
    ids = []
    for path in files:
        reader = RrdReader(path)
        (store,) = reader.blueprints()
        ids.append({m.group() for c in reader.stream(store=store).to_chunks() if (m := UUID.search(c.entity_path))})
        assert "#unreached" not in repr(canonical(path)["blueprint"])  # the viewport leads to every container and view
    assert ids[0] and ids[1] and not ids[0] & ids[1]


@pytest.mark.parametrize("case", ["planar", "surface"])
def test_properties_are_the_arrays_any_values_makes(case):
    for values in filter(None, recording_properties(HAND_BUILT[case]()).values()):  # an empty one is not sent
        kept = {k: v for k, v in values.items() if v is not None}
        want = {
            b.component_descriptor().component: b.as_arrow_array() for b in rr.AnyValues(**kept).as_component_batches()
        }
        got = dict(property_batches(values))
        assert [d[0] for d in got] == list(want)
        for descriptor, array in got.items():
            assert descriptor == (descriptor[0], None, None)  # no archetype, no component type
            assert array.type == want[descriptor[0]].type and array.equals(want[descriptor[0]])


def test_a_new_catalog_removes_the_older_ones_beside_the_writer_only(tmp_path, monkeypatch):
    """Writing the catalog into the package's __pycache__ removes the catalogs of earlier sources
    there for the same rerun and pyarrow (one left per change to the writer), not those of other
    versions (another environment on the same source tree); in the user's cache folder, which
    several installs may share, the others stay."""
    package, user = tmp_path / "runlog", tmp_path / "cache"
    (package / "__pycache__").mkdir(parents=True)
    monkeypatch.setattr(catalog, "HERE", package)
    monkeypatch.setenv("XDG_CACHE_HOME", str(user))
    versions = f"rerun-catalog-{rr.__version__}-pyarrow{pa.__version__}"
    old = package / "__pycache__" / f"{versions}-0123456789abcdef.pickle"
    other_versions = package / "__pycache__" / "rerun-catalog-0.1.0-pyarrow1.0-0123456789abcdef.pickle"
    other = package / "__pycache__" / "catalog.cpython-311.pyc"
    for path in (old, other_versions, other):
        path.write_bytes(b"x")
    try:
        new_process_catalog(None)
        catalog.entry(("test", 1), lambda: [1, 2, 3])
        catalog.save()
        here = catalog.cache_files()[0]
        assert here.name.startswith(versions) and here != old
        assert catalog.loads(here.read_bytes()) == {("test", 1): [1, 2, 3]}
        assert not old.exists() and other_versions.exists() and other.exists()

        (user / "splinesynth").mkdir(parents=True)
        kept = user / "splinesynth" / old.name
        kept.write_bytes(b"x")
        for path in (package / "__pycache__").iterdir():
            path.unlink()
        (package / "__pycache__").rmdir()
        (package / "__pycache__").write_bytes(b"")  # not a folder: the user's cache folder takes it
        new_process_catalog(None)
        catalog.entry(("test", 2), lambda: "two")
        catalog.save()
        assert catalog.loads((user / "splinesynth" / here.name).read_bytes()) == {("test", 2): "two"}
        assert kept.exists()
    finally:
        new_process_catalog(None)
