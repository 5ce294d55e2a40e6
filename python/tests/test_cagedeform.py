"""pytest suite of the Python package (run by tests/python_tests.sh from make test)."""
import faulthandler
import os
import subprocess
import threading

import numpy as np
import pytest

import cagedeform as cd
from geometry import BOX_TRIANGLES, box, grid_mesh, inner_points, twisted

REF = cd.Context(backend="reference")


def run_cli(cli, *args):
    r = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


def test_deform_equals_cli_on_generated_geometry(cli, tmp_path):
    v, t = grid_mesh(10)
    cage = box()
    moved = twisted(cage)
    cd.write_obj(tmp_path / "model.obj", v, t)
    cd.write_obj(tmp_path / "cage.obj", cage, BOX_TRIANGLES)
    cd.write_obj(tmp_path / "deformed.obj", moved, BOX_TRIANGLES)
    run_cli(cli, "deform", tmp_path / "model.obj", tmp_path / "cage.obj", tmp_path / "deformed.obj",
            "-o", tmp_path / "out.obj")
    want = cd.Mesh(tmp_path / "out.obj").vertices
    # the same library, backend and precision (the defaults), and OBJ numbers that read back exactly: equal
    got = cd.deform(tmp_path / "model.obj", tmp_path / "cage.obj", tmp_path / "deformed.obj")
    assert got.dtype == np.float64 and got.shape == v.shape
    np.testing.assert_array_equal(got, want)
    assert np.abs(got - v).max() > 0.1  # the pose does move the model
    # arrays in place of files give the same
    np.testing.assert_array_equal(cd.deform(v, (cage, BOX_TRIANGLES), moved), want)


def test_deform_equals_cli_on_a_published_pair(cli, shared_data, tmp_path):
    pair = os.path.join(shared_data, "pairs", "cgal_armadillo_cube")
    model, cage, deformed = (os.path.join(pair, f) for f in ("model.obj", "cage_cgal_cube.obj",
                                                             "cage_cgal_cube_deformed.obj"))
    if not all(os.path.exists(p) for p in (model, cage, deformed)):
        pytest.skip("pair cgal_armadillo_cube is not in %s" % shared_data)
    run_cli(cli, "deform", model, cage, deformed, "-o", tmp_path / "out.obj")
    want = cd.Mesh(tmp_path / "out.obj").vertices
    got = cd.deform(model, cage, deformed)
    np.testing.assert_array_equal(got, want)
    # the reference backend agrees to float rounding of the weights
    ref = cd.deform(model, cage, deformed, context=REF)
    diag = np.linalg.norm(want.max(0) - want.min(0))
    assert np.abs(ref - want).max() < 1e-4 * diag


def test_one_frame_and_many_frames():
    cage = cd.Cage(box(), BOX_TRIANGLES)
    b = cage.bind(inner_points(200))
    frames = np.stack([twisted(box(), a) for a in (0.0, 0.3, 0.6)])
    many = b.evaluate(frames)
    assert many.shape == (3, 200, 3) and many.dtype == np.float32
    for f in range(3):
        one = b.evaluate(frames[f])
        assert one.dtype == np.float64
        np.testing.assert_allclose(many[f], one, atol=1e-5)
    np.testing.assert_allclose(b.evaluate(box()), inner_points(200), atol=1e-6)  # rest cage: rest points
    # float32 cages: cd_evaluate_ff / cd_evaluate_batch_ff, the same values as the doubles they widen to
    f32 = frames.astype(np.float32)
    np.testing.assert_array_equal(b.evaluate(f32), b.evaluate(f32.astype(np.float64)))
    assert b.evaluate(f32[1]).dtype == np.float32


def test_out_arrays_are_filled_in_place():
    b = cd.Cage(box(), BOX_TRIANGLES).bind(inner_points(50))
    out = np.zeros((50, 3))
    res = b.evaluate(twisted(box()), out=out)
    assert res is out and np.abs(out).max() > 0
    with pytest.raises(ValueError, match="out must have shape"):
        b.evaluate(twisted(box()), out=np.zeros((49, 3)))
    with pytest.raises(ValueError, match="C-contiguous"):
        b.evaluate(twisted(box()), out=np.zeros((50, 6))[:, ::2])


def test_wrong_shapes_and_dtypes_are_value_errors():
    with pytest.raises(ValueError, match=r"vertices: expected shape \(n, 3\)"):
        cd.Cage(box()[:, :2], BOX_TRIANGLES)
    with pytest.raises(ValueError, match="vertices: expected a float array"):
        cd.Cage(box().astype(np.int64), BOX_TRIANGLES)
    with pytest.raises(ValueError, match="triangles: expected an integer array"):
        cd.Cage(box(), BOX_TRIANGLES.astype(np.float64))
    b = cd.Cage(box(), BOX_TRIANGLES).bind(inner_points(20))
    with pytest.raises(ValueError, match="the bound cage has 8 vertices"):
        b.evaluate(box()[:7])
    with pytest.raises(ValueError, match="expected a float array"):
        b.evaluate(box().astype(np.complex128))
    with pytest.raises(ValueError, match="expected shape"):
        b.evaluate(np.zeros((2, 2, 8, 3)))
    with pytest.raises(ValueError, match="points: expected shape"):
        cd.Cage(box(), BOX_TRIANGLES).bind(np.zeros((10, 4)))
    # int64 triangles (as trimesh gives) and non-contiguous points are converted
    cd.Cage(np.asfortranarray(box()), BOX_TRIANGLES.astype(np.int64))


def test_errors_carry_the_library_message(tmp_path):
    with pytest.raises(cd.InputError, match="edge") as e:
        cd.Cage(box(), BOX_TRIANGLES[:-1])  # open: an edge with one triangle
    assert e.value.status == 2 and isinstance(e.value, ValueError)
    with pytest.raises(OSError, match="nowhere.cgb"):
        cd.Binding.load(tmp_path / "nowhere.cgb")
    with pytest.raises(cd.InputError, match="line 2"):
        (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 x 0\n")
        cd.Mesh(tmp_path / "bad.obj")
    s = cd.Solver(cd.Cage(box(), BOX_TRIANGLES), [0, 6])
    with pytest.raises(ValueError, match="expected 2 rows"):
        s.solve(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="backend"):
        cd.Context(backend="gpu")


def test_binding_save_load_serialize(tmp_path):
    b = cd.Cage(box(), BOX_TRIANGLES, context=REF).bind(inner_points(30), context=REF)
    b.triangles = [[0, 1, 2], [2, 3, 4]]
    b.save(tmp_path / "m.cgb")
    for other in (cd.Binding.load(tmp_path / "m.cgb"), cd.Binding.deserialize(b.serialize())):
        assert other.point_count == 30 and other.cage_vertex_count == 8
        np.testing.assert_array_equal(other.triangles, [[0, 1, 2], [2, 3, 4]])
        np.testing.assert_array_equal(other.evaluate(twisted(box()), context=REF),
                                      b.evaluate(twisted(box()), context=REF))
    assert (tmp_path / "m.cgb").read_bytes() == b.serialize()
    w = b.weights(3)
    assert w.shape == (8,) and abs(w.sum() - 1) < 1e-6


def test_solver_mesh_normals_autocage(tmp_path):
    cage = cd.Cage(box(), BOX_TRIANGLES)
    top = [4, 5, 6, 7]
    s = cd.Solver(cage, top, exact=True)
    targets = box()[top] + [0, 0, 0.5]
    out = s.solve(targets)
    np.testing.assert_allclose(out[top], targets, atol=1e-9)
    assert s.handle_count == 4 and s.factorization_count >= 1
    v, t = grid_mesh(6)
    n = cd.vertex_normals(v, t)
    assert np.all(np.einsum("ij,ij->i", n, v) > 0)  # outward
    cd.write_obj(tmp_path / "g.obj", v, t)
    m = cd.Mesh(tmp_path / "g.obj")
    np.testing.assert_allclose(m.normals(), n, atol=1e-12)
    m.save(tmp_path / "g2.obj", positions=v * 2)
    np.testing.assert_array_equal(cd.Mesh(tmp_path / "g2.obj").vertices, v * 2)
    cv, ct, rep = cd.autocage(v, t, max_triangles=60, context=REF)
    assert len(ct) <= 60 and rep["outside_count"] == 0 and rep["triangle_count"] == len(ct)
    assert np.all(cd.Cage(cv, ct).winding(v) > 0.5)
    assert cd.autocage_measure(v, t, cv, ct)["outside_count"] == 0


def test_two_threads_evaluate_in_parallel():
    """Each thread with its own context on one shared binding: the results
    equal the serial ones."""
    b = cd.Cage(box(), BOX_TRIANGLES).bind(inner_points(20000))
    poses = [twisted(box(), 0.2), twisted(box(), 0.7)]
    serial = [b.evaluate(p) for p in poses]
    results = [None, None]

    def work(i):
        ctx = cd.Context()
        for _ in range(5):
            results[i] = b.evaluate(poses[i], context=ctx)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in range(2):
        np.testing.assert_array_equal(results[i], serial[i])


def test_library_calls_release_the_gil(tmp_path):
    """Deterministic, no timing: a thread's cd_write_obj blocks inside the
    library opening a FIFO for writing (an output written in place) until this
    thread opens the other end, which this thread can only do while the other
    holds no GIL.  (Inputs are regular files, so a reader cannot be made to
    wait.)"""
    # should the GIL be held, nothing in Python could end the wait: a watchdog without the GIL ends the run
    faulthandler.dump_traceback_later(300, exit=True)
    fifo = tmp_path / "mesh.fifo"
    os.mkfifo(fifo)
    v, t = box(), BOX_TRIANGLES
    entered, outcome = threading.Event(), {}

    def writer():
        entered.set()
        try:
            cd.write_obj(fifo, v, t)
            outcome["written"] = True
        except cd.Error as e:
            outcome["error"] = e

    th = threading.Thread(target=writer, daemon=True)
    th.start()
    assert entered.wait(60)
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # never waits; the writer's open then returns
    data = b""
    while True:
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:  # the writer is connected, nothing to read yet
            chunk = None
        if chunk:
            data += chunk
        elif not th.is_alive():
            break
        else:
            threading.Event().wait(0.001)
    os.close(fd)
    th.join(60)
    faulthandler.cancel_dump_traceback_later()
    assert outcome == {"written": True}, outcome
    assert sum(line.startswith("v ") for line in data.decode().splitlines()) == len(v), data[:200]


def test_struct_layouts_match_the_header():
    """The ctypes structs are read by the library field by field: the last
    field of each set from Python must take effect."""
    small = cd.Context(backend="reference", memory_limit=1000)  # memory_limit is the last option
    with pytest.raises(MemoryError, match="memory limit"):
        cd.Cage(box(), BOX_TRIANGLES, context=small).bind(inner_points(5000), context=small)
    inward = cd.Cage(box(), BOX_TRIANGLES[:, [0, 2, 1]])
    assert inward.report["flipped"] and abs(inward.report["volume"] - 16) < 1e-9
    cage = cd.Cage(box(), BOX_TRIANGLES)
    with pytest.raises(cd.ArgumentError, match="tolerance"):  # arap_tolerance is the last solver option
        cd.Solver(cage, [0], method="arap", arap_tolerance=-1)
    with pytest.raises(cd.ArgumentError, match="closing"):  # closing is the last autocage option
        cd.autocage(*grid_mesh(4), closing=5.0)


def test_trim_frees_the_kept_weights_and_binding_goes_on():
    """A context keeps a destroyed binding's weights for its next bind; trim frees them (and is harmless twice)."""
    ctx = cd.Context()
    cage = cd.Cage(box(), BOX_TRIANGLES, context=ctx)
    points = inner_points(200000)  # 8 vertices x 4 bytes a point: 6.4 MB of weights, kept when destroyed
    first = cage.bind(points, context=ctx).evaluate(twisted(box(), 0.4), context=ctx)
    ctx.trim()
    ctx.trim()
    again = cage.bind(points, context=ctx)  # into the kept block of the one destroyed above, or fresh
    del again
    ctx.trim()
    np.testing.assert_array_equal(cage.bind(points, context=ctx).evaluate(twisted(box(), 0.4), context=ctx), first)
    cd.trim()
    ctx.close()
