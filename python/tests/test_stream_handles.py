"""Streamed evaluation and handle-space bindings from Python (run by tests/python_tests.sh)."""
import subprocess

import numpy as np
import pytest

import cagedeform as cd
from geometry import BOX_TRIANGLES, box, grid_mesh, inner_points, twisted

REF = cd.Context(backend="reference")
TOP = [4, 5, 6, 7]


def diagonal(v):
    return float(np.linalg.norm(v.max(0) - v.min(0)))


def frames_of(angles):
    return np.stack([twisted(box(), a) for a in angles])


def small_limit(backend):
    """A context whose memory limit makes 3000 points in the 8-vertex box several tiles."""
    return cd.Context(backend=backend, memory_limit=100000)


@pytest.mark.parametrize("backend", ["opencl", "reference"])
def test_streamed_equals_dense_bind_and_evaluate(backend):
    ctx = small_limit(backend)
    cage = cd.Cage(box(), BOX_TRIANGLES)
    points = inner_points(3000, seed=4)
    points[:8] = box()  # points on cage vertices: the careful path of the bind
    frames = frames_of([0.0, 0.2, 0.5, 0.9, 1.3])
    tile = cd.stream_tile_points(len(points), cage, context=ctx)
    assert tile < len(points)  # several tiles, a partial last one
    dense = cage.bind(points, context=ctx)
    tol = 1e-6 * diagonal(frames.reshape(-1, 3))
    many = cd.evaluate_streamed(cage, points, frames, context=ctx)
    assert many.shape == (5, 3000, 3) and many.dtype == np.float32
    np.testing.assert_allclose(many, dense.evaluate(frames, context=ctx), rtol=0, atol=tol)
    one = cd.evaluate_streamed(cage, points, frames[3], context=ctx)
    assert one.shape == (3000, 3) and one.dtype == np.float64
    np.testing.assert_allclose(one, dense.evaluate(frames[3], context=ctx), rtol=0, atol=tol)
    one_f = cd.evaluate_streamed(cage, points, frames[3], dtype=np.float32, context=ctx)
    assert one_f.dtype == np.float32
    np.testing.assert_allclose(one_f, one, rtol=0, atol=tol)
    # the pose moves the model, so equal results are not equal rest points
    assert np.abs(one - points).max() > 0.1
    out = np.zeros((5, 3000, 3), dtype=np.float32)
    assert cd.evaluate_streamed(cage, points, frames, out=out, context=ctx) is out
    np.testing.assert_array_equal(out, many)


def test_sink_gets_every_point_of_every_frame_once():
    ctx = small_limit("opencl")
    cage = cd.Cage(box(), BOX_TRIANGLES)
    points = inner_points(2500, seed=5)
    frames = frames_of(np.linspace(0, 1.2, 11))
    want = cage.bind(points).evaluate(frames)
    seen = np.zeros((11, 2500), dtype=np.int32)
    blocks = []

    def sink(block):
        assert isinstance(block, cd.StreamBlock)
        assert block.positions.shape == (block.frame_count, block.point_count, 3)
        seen[block.first_frame:block.first_frame + block.frame_count,
             block.first_point:block.first_point + block.point_count] += 1
        blocks.append(block)

    assert cd.evaluate_streamed(cage, points, frames, sink=sink, context=ctx) is None
    assert np.all(seen == 1)
    tile = cd.stream_tile_points(2500, 8, context=ctx)
    firsts = [b.first_point for b in blocks]
    assert firsts == sorted(firsts)  # tiles in order
    assert all(b.point_count == tile for b in blocks if b.first_point + b.point_count < 2500)
    # the blocks are the sink's own arrays: still valid (and right) after the call
    for b in blocks:
        np.testing.assert_allclose(b.positions, want[b.first_frame:b.first_frame + b.frame_count,
                                                     b.first_point:b.first_point + b.point_count], rtol=0, atol=1e-5)
    got = []
    cd.evaluate_streamed(cage, points, frames[2], dtype=np.float64, context=ctx,
                         sink=lambda b: got.append(b.positions))
    assert all(g.dtype == np.float64 for g in got)
    np.testing.assert_allclose(np.concatenate(got, axis=1)[0], cage.bind(points).evaluate(frames[2]), atol=1e-6)


class SinkFailure(Exception):
    pass


class SinkInterrupt(BaseException):
    """Not an Exception (as KeyboardInterrupt): must propagate too."""


@pytest.mark.parametrize("error", [SinkFailure("disk full"), SinkInterrupt()])
def test_an_exception_in_the_sink_stops_the_stream_and_is_raised(error):
    ctx = small_limit("opencl")
    cage = cd.Cage(box(), BOX_TRIANGLES)
    calls = []

    def sink(block):
        calls.append(block.first_point)
        if len(calls) == 2:
            raise error

    with pytest.raises(type(error)) as e:
        cd.evaluate_streamed(cage, inner_points(5000), frames_of([0.3]), sink=sink, context=ctx)
    assert e.value is error and len(calls) == 2  # the stream stopped at the failing block
    assert e.traceback[-1].name == "sink"  # raised where the sink raised it
    # the context is usable again
    np.testing.assert_allclose(cd.evaluate_streamed(cage, inner_points(10), box(), context=ctx), inner_points(10),
                               atol=1e-6)


def test_a_sink_returning_false_stops_with_the_library_message():
    ctx = small_limit("opencl")
    cage = cd.Cage(box(), BOX_TRIANGLES)
    with pytest.raises(cd.IOError, match="the output sink failed on points 0 to 1023, frames 0 to 0"):
        cd.evaluate_streamed(cage, inner_points(3000), frames_of([0.3]), sink=lambda b: False, context=ctx)


def test_the_sink_cannot_reuse_the_streaming_context():
    ctx = cd.Context()
    cage = cd.Cage(box(), BOX_TRIANGLES)
    other = cd.Context()
    inner = []

    def sink(block):
        inner.append(cage.bind(block.positions[0].astype(np.float64), context=other).point_count)
        cage.bind(inner_points(3), context=ctx)

    with pytest.raises(RuntimeError, match="in use by evaluate_streamed"):
        cd.evaluate_streamed(cage, inner_points(100), box(), sink=sink, context=ctx)
    assert inner == [100]  # another context inside the sink works
    with pytest.raises(RuntimeError, match="cannot be closed inside the sink"):
        cd.evaluate_streamed(cage, inner_points(100), box(), sink=lambda b: ctx.close(), context=ctx)
    assert cd.evaluate_streamed(cage, inner_points(5), box(), context=ctx).shape == (5, 3)  # still open


def test_streamed_arguments_are_checked():
    cage = cd.Cage(box(), BOX_TRIANGLES)
    bad = inner_points(20)
    bad[5, 1] = np.nan
    with pytest.raises(cd.InputError, match="point 5 has a non-finite coordinate"):
        cd.evaluate_streamed(cage, bad, box())
    with pytest.raises(ValueError, match="the bound cage has 8 vertices"):
        cd.evaluate_streamed(cage, inner_points(20), box()[:7])
    with pytest.raises(ValueError, match="points: expected shape"):
        cd.evaluate_streamed(cage, np.zeros((4, 2)), box())
    with pytest.raises(ValueError, match="sink: expected a callable"):
        cd.evaluate_streamed(cage, inner_points(20), box(), sink=3)
    with pytest.raises(ValueError, match="out must have shape"):
        cd.evaluate_streamed(cage, inner_points(20), box(), out=np.zeros((19, 3)))
    with pytest.raises(ValueError, match="cage: expected a cagedeform.Cage"):
        cd.evaluate_streamed(box(), inner_points(20), box())


def test_deform_streams_past_the_memory_limit():
    """cd.deform, as the command line's deform: streamed when the dense weights exceed the limit."""
    small = cd.Context(memory_limit=100000)
    points = inner_points(5000, seed=8)  # 5000 x 8 float weights: 160,000 bytes
    cage = (box(), BOX_TRIANGLES)
    with pytest.raises(MemoryError, match="memory limit"):
        cd.deform(points, cage, twisted(box()), streaming=False, context=small)
    frames = frames_of([0.4, 1.1])
    tol = 1e-6 * diagonal(frames.reshape(-1, 3))
    for moved in (frames[1], frames):
        want = cd.deform(points, cage, moved)  # the default context: dense
        got = cd.deform(points, cage, moved, context=small)
        assert got.shape == want.shape and got.dtype == want.dtype
        np.testing.assert_allclose(got, want, rtol=0, atol=tol)
        np.testing.assert_allclose(cd.deform(points, cage, moved, streaming=True), want, rtol=0, atol=tol)


def test_memory_limit_and_tile_points():
    assert cd.memory_limit(cd.Context(memory_limit=123456)) == 123456
    assert cd.memory_limit() > 0  # the available memory (Linux: MemAvailable)
    tight, roomy = cd.Context(memory_limit=100000), cd.Context(memory_limit=1 << 30)
    # a tight limit: small tiles; a roomy one: the whole (padded) model in one tile
    assert cd.stream_tile_points(100000, 8, context=tight) < cd.stream_tile_points(100000, 8, context=roomy)
    assert cd.stream_tile_points(1000, 8, context=roomy) >= 1000
    with pytest.raises(ValueError, match="at least 1"):
        cd.stream_tile_points(0, 8)


SOLVERS = [dict(), dict(laplacian="cotan"), dict(exact=True), dict(weight=3.0), dict(laplacian="cotan", exact=True)]


@pytest.mark.parametrize("options", SOLVERS, ids=lambda o: ",".join("%s=%s" % kv for kv in o.items()) or "default")
@pytest.mark.parametrize("context", [None, REF], ids=["opencl", "reference"])
def test_pose_equals_solver_and_evaluate(options, context):
    cage = cd.Cage(box(), BOX_TRIANGLES)
    points = inner_points(1500, seed=7)
    handles = [6, 0, 5]
    hb = cd.HandleBinding(cage, points, handles, context=context, **options)
    assert hb.point_count == 1500 and hb.handle_count == 3 and hb.cage_vertex_count == 8
    np.testing.assert_array_equal(hb.handles, handles)
    assert hb.solver == {"method": "laplacian", "laplacian": options.get("laplacian", "uniform"),
                         "weight": options.get("weight", 1.0), "exact": options.get("exact", False)}
    targets = twisted(box(), 0.8)[handles] + [0.1, -0.2, 0.3]
    want = cage.bind(points, context=context).evaluate(cd.Solver(cage, handles, **options).solve(targets),
                                                       context=context)
    tol = 1e-5 * cage.report["diagonal"]
    got = hb.pose(targets, context=context)
    assert got.shape == (1500, 3) and got.dtype == np.float64
    np.testing.assert_allclose(got, want, rtol=0, atol=tol)
    assert np.abs(want - points).max() > 0.1
    # the same targets in another order, as arrays and as a mapping
    order = [2, 0, 1]
    np.testing.assert_allclose(hb.pose(targets[order], handles=np.array(handles)[order], context=context), got,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(hb.pose({h: targets[i] for i, h in reversed(list(enumerate(handles)))},
                                       context=context), got, rtol=0, atol=1e-12)
    f32 = hb.pose(targets, dtype=np.float32, context=context)
    assert f32.dtype == np.float32
    np.testing.assert_allclose(f32, got, rtol=0, atol=tol)
    # the rest targets give the rest model
    np.testing.assert_allclose(hb.pose(hb.rest_targets, context=context), points, rtol=0, atol=tol)


def test_pose_equals_deform_handles_of_the_cli(cli, tmp_path):
    cage_v = box()
    cd.write_obj(tmp_path / "model.obj", *grid_mesh(8))
    cd.write_obj(tmp_path / "cage.obj", cage_v, BOX_TRIANGLES)
    targets = {7: [-1.2, 1.1, 2.5], 1: [1.0, -1.0, -2.0], 4: [-0.8, -1.3, 2.4]}
    (tmp_path / "h.txt").write_text("".join("%d %.17g %.17g %.17g\n" % (k, *v) for k, v in targets.items()))
    r = subprocess.run([cli, "deform", str(tmp_path / "model.obj"), str(tmp_path / "cage.obj"), "--handles",
                        str(tmp_path / "h.txt"), "--laplacian", "cotan", "-o", str(tmp_path / "out.obj")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    want = cd.Mesh(tmp_path / "out.obj").vertices
    cage = cd.Cage(cage_v, BOX_TRIANGLES)
    hb = cage.bind_handles(cd.Mesh(tmp_path / "model.obj").vertices, [4, 1, 7], laplacian="cotan")
    np.testing.assert_allclose(hb.pose(targets), want, rtol=0, atol=1e-5 * cage.report["diagonal"])


def test_another_handle_set_is_refused_with_the_library_message():
    cage = cd.Cage(box(), BOX_TRIANGLES)
    hb = cd.HandleBinding(cage, inner_points(50), TOP)
    t = box()[TOP]
    with pytest.raises(cd.InputError, match=r"target 3 is for cage vertex 2, which is not a handle of this binding "
                                            r"\(it was bound with the 4 handles 4 5 6 7, 0-based\)") as e:
        hb.pose(t, handles=[4, 5, 6, 2])
    assert e.value.status == 2
    with pytest.raises(cd.InputError, match="3 targets for a binding of 4 handles"):
        hb.pose(t[:3], handles=[4, 5, 6])
    with pytest.raises(cd.InputError, match="cage vertex 5 has a target already"):
        hb.pose(t, handles=[4, 5, 5, 7])
    with pytest.raises(ValueError, match="targets: expected 4 rows"):
        hb.pose(t[:3])
    bad = t.copy()
    bad[1, 2] = np.inf
    with pytest.raises(cd.InputError, match="target 1 .* is not finite"):
        hb.pose(bad)
    with pytest.raises(cd.ArgumentError, match="ARAP is not affine"):
        cd.HandleBinding(cage, inner_points(50), TOP, method="arap")
    with pytest.raises(cd.InputError, match="repeated"):
        cd.HandleBinding(cage, inner_points(50), [4, 4])


def test_save_load_round_trip_and_kinds(tmp_path):
    cage = cd.Cage(box(), BOX_TRIANGLES)
    hb = cd.HandleBinding(cage, inner_points(300), [6, 1], laplacian="cotan", weight=2.5)
    hb.triangles = [[0, 1, 2], [3, 4, 5]]
    hb.save(tmp_path / "h.cgb")
    assert cd.bind_file_kind(tmp_path / "h.cgb") == "handles"
    back = cd.HandleBinding.load(tmp_path / "h.cgb")
    assert isinstance(cd.load_bind_file(tmp_path / "h.cgb"), cd.HandleBinding)
    assert (back.point_count, back.handle_count, back.cage_vertex_count, back.cage_triangle_count) == (300, 2, 8, 12)
    np.testing.assert_array_equal(back.handles, [6, 1])
    assert back.solver == hb.solver and back.separable == hb.separable
    np.testing.assert_array_equal(back.triangles, [[0, 1, 2], [3, 4, 5]])
    np.testing.assert_array_equal(back.rest_points, hb.rest_points)
    np.testing.assert_array_equal(back.rest_cage, box())
    for a, b in zip(back.responses, hb.responses):
        np.testing.assert_array_equal(a, b)
    targets = box()[[6, 1]] * 1.3
    np.testing.assert_array_equal(back.pose(targets), hb.pose(targets))
    back.save(tmp_path / "again.cgb")
    assert (tmp_path / "again.cgb").read_bytes() == (tmp_path / "h.cgb").read_bytes()

    # each loader refuses the other kind, naming the right call
    cage.bind(inner_points(300)).save(tmp_path / "w.cgb")
    assert cd.bind_file_kind(tmp_path / "w.cgb") == "weights"
    assert isinstance(cd.load_bind_file(tmp_path / "w.cgb"), cd.Binding)
    with pytest.raises(cd.InputError, match="handle-space bind file .*cd_handle_binding_load"):
        cd.Binding.load(tmp_path / "h.cgb")
    with pytest.raises(cd.InputError, match="holds weights .*cd_binding_load"):
        cd.HandleBinding.load(tmp_path / "w.cgb")
    (tmp_path / "junk.cgb").write_bytes(b"\0" * 100)
    with pytest.raises(cd.InputError, match="junk.cgb"):
        cd.bind_file_kind(tmp_path / "junk.cgb")
    with pytest.raises(OSError, match="nowhere.cgb"):
        cd.bind_file_kind(tmp_path / "nowhere.cgb")
    # a damaged payload is refused by its checksum
    data = bytearray((tmp_path / "h.cgb").read_bytes())
    data[200] ^= 1
    (tmp_path / "bad.cgb").write_bytes(bytes(data))
    with pytest.raises(cd.InputError, match="corrupted"):
        cd.HandleBinding.load(tmp_path / "bad.cgb")


@pytest.mark.parametrize("backend", ["opencl", "reference"])
def test_bind_to_file_writes_the_dense_bind_file(backend, tmp_path):
    ctx = small_limit(backend)
    cage = cd.Cage(box(), BOX_TRIANGLES)
    pts = np.concatenate([inner_points(3001, seed=4), [[3.0, 0.1, 0.2]]])  # one point outside
    tris = np.array([[0, 1, 2], [2, 3, 3001]], dtype=np.int32)
    dense_ctx = cd.Context(backend=backend)
    b = cd.Binding(cage, pts, dense_ctx)
    b.triangles = tris
    b.save(tmp_path / "d.cgb", dense_ctx)
    rep = cd.bind_to_file(cage, pts, tmp_path / "s.cgb", triangles=tris, context=ctx)
    assert (tmp_path / "s.cgb").read_bytes() == (tmp_path / "d.cgb").read_bytes()
    assert rep["file_bytes"] == (tmp_path / "s.cgb").stat().st_size
    assert 0 < rep["tile_points"] < len(pts)
    assert rep["outside_count"] == 1
    assert np.array_equal(cd.Binding.load(tmp_path / "s.cgb").triangles, tris)


def test_bind_to_file_checks_its_arguments(tmp_path):
    cage = cd.Cage(box(), BOX_TRIANGLES)
    with pytest.raises(ValueError):
        cd.bind_to_file(cage, np.zeros((4, 3)), tmp_path / "x.cgb", triangles=np.zeros((2, 2)))
    with pytest.raises(cd.InputError):
        cd.bind_to_file(cage, inner_points(10, seed=1), tmp_path / "x.cgb", triangles=[[0, 1, 10]])
    assert not (tmp_path / "x.cgb").exists()
