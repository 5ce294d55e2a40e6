"""The objects of the C API: Context, Cage, Binding, Solver, Mesh, and the
functions on arrays (autocage, write_obj, vertex_normals, list_devices)."""
import ctypes
import os
import threading
from ctypes import byref, c_char, c_double, c_float, c_int, c_int32, c_int64, c_size_t, c_void_p

import numpy as np

from . import _arrays as A
from . import _lib as L

STATUS = {0: "ok", 1: "invalid argument", 2: "bad input", 3: "i/o error", 4: "out of memory",
          5: "OpenCL device error", 6: "solver error", 7: "cancelled", 8: "internal error"}


class Error(Exception):
    """A failed library call: .status (the cd_status number), .status_name
    and the library's message (str(e))."""

    def __init__(self, status, message):
        self.status = status
        self.status_name = STATUS.get(status, "unknown status")
        super().__init__(message or self.status_name)


class ArgumentError(Error, ValueError):
    """CD_ERR_ARGUMENT: an invalid argument (also a ValueError)."""


class InputError(Error, ValueError):
    """CD_ERR_INPUT: bad input data (a broken file, cage or handle set)."""


class IOError_(Error, OSError):
    """CD_ERR_IO: a file could not be read or written (also an OSError)."""


class MemoryError_(Error, MemoryError):
    """CD_ERR_MEMORY."""


_CLASSES = {1: ArgumentError, 2: InputError, 3: IOError_, 4: MemoryError_}


def _raise(status, message):
    raise _CLASSES.get(status, Error)(status, message)


def _release(obj, destroy):
    """Frees obj's handle once (also at interpreter shutdown, when modules may be gone)."""
    handle = getattr(obj, "_h", None)
    obj._h = None
    if handle:
        try:
            getattr(L, destroy)(handle)
        except (AttributeError, TypeError):
            pass


def _path(p):
    return os.fsencode(os.fspath(p))


BACKENDS = {"opencl": 0, "reference": 1}
PRECISIONS = {"single": 0, "double": 1}


class Context:
    """Backend, precision, device and memory limit, plus the last error.

    One context per thread: each thread that calls the library at the same
    time needs its own (the objects themselves may be shared for reading).
    Functions that take context=None use a context of the calling thread
    made with the defaults (OpenCL, single precision)."""

    def __init__(self, backend="opencl", precision="single", device=-1, memory_limit=0, log=None):
        if backend not in BACKENDS:
            raise ValueError("backend must be one of %s, not %r" % (sorted(BACKENDS), backend))
        if precision not in PRECISIONS:
            raise ValueError("precision must be one of %s, not %r" % (sorted(PRECISIONS), precision))
        o = L.ContextOptions()
        L.cd_context_options_init(byref(o))
        o.backend, o.precision, o.device_index = BACKENDS[backend], PRECISIONS[precision], int(device)
        o.memory_limit = int(memory_limit)
        self._busy = None  # set while a call that calls back into Python (evaluate_streamed) runs on it
        self._log_cb = None
        if log is not None:
            def trampoline(user, level, message):
                log("warning" if level == 1 else "info", message.decode("utf-8", "replace"))
            self._log_cb = L.LOG_FN(trampoline)  # kept alive with the context
            o.log = self._log_cb
        err = ctypes.create_string_buffer(L.ERROR_SIZE)
        handle = c_void_p()
        st = L.cd_context_create(byref(o), byref(handle), err, len(err))
        if st != 0:
            _raise(st, err.value.decode("utf-8", "replace"))
        self._h = handle
        self.backend, self.precision = backend, precision

    def _check(self, status):
        if status != 0:
            _raise(status, L.cd_last_error(self._h).decode("utf-8", "replace"))

    @property
    def device_name(self):
        need = c_size_t()
        self._check(L.cd_device_name(self._h, None, 0, byref(need)))
        buf = ctypes.create_string_buffer(need.value)
        self._check(L.cd_device_name(self._h, buf, need.value, None))
        return buf.value.decode("utf-8", "replace")

    def trim(self):
        """Frees the weights' memory the context keeps for its next bind (the last binding destroyed)."""
        if getattr(self, "_h", None):
            L.cd_context_trim(self._h)

    def close(self):
        if getattr(self, "_busy", None):
            raise RuntimeError("cagedeform: this context is in use by %s: it cannot be closed inside the sink"
                               % self._busy)
        _release(self, "cd_context_destroy")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return "<cagedeform.Context: %s, %s precision>" % (self.backend, self.precision)

    def __del__(self):
        self.close()


_local = threading.local()


def _ctx(context):
    if context is None:
        if getattr(_local, "context", None) is None:
            _local.context = Context()
        context = _local.context
    if getattr(context, "_busy", None):
        # the library is inside a call on this context (its sink called us): a second call would share its state
        raise RuntimeError("cagedeform: this context is in use by %s, whose sink is running: make calls inside the "
                           "sink with another Context (context=cd.Context())" % context._busy)
    return context


def trim(context=None):
    """Frees the weights' memory a context keeps for its next bind (context=None: the calling thread's)."""
    _ctx(context).trim()


def list_devices():
    """The OpenCL devices, one "INDEX: PLATFORM / DEVICE (...)" string each."""
    ctx = _ctx(None)
    need, count = c_size_t(), c_int()
    ctx._check(L.cd_list_devices(ctx._h, None, 0, byref(need), byref(count)))
    buf = ctypes.create_string_buffer(need.value)
    ctx._check(L.cd_list_devices(ctx._h, buf, need.value, None, None))
    return [line for line in buf.value.decode("utf-8", "replace").splitlines() if line]


class Cage:
    """A closed, edge-manifold, consistently oriented triangle mesh (copied
    and validated).  .report: flipped, diagonal, min_edge, volume."""

    def __init__(self, vertices, triangles, context=None):
        ctx = _ctx(context)
        v = A.points("vertices", vertices, dtypes=(np.float64,))
        t = A.triangles("triangles", triangles)
        rep = L.CageReport()
        rep.struct_size = ctypes.sizeof(rep)
        h = c_void_p()
        ctx._check(L.cd_cage_create(ctx._h, A.ptr(v, c_double), len(v), A.ptr(t, c_int32), len(t), byref(h),
                                    byref(rep)))
        self._h = h
        self.report = {"flipped": bool(rep.flipped), "diagonal": rep.diagonal, "min_edge": rep.min_edge,
                       "volume": rep.volume}

    @property
    def vertex_count(self):
        return L.cd_cage_vertex_count(self._h)

    @property
    def triangle_count(self):
        return L.cd_cage_triangle_count(self._h)

    @property
    def vertices(self):
        return A.copy_out(L.cd_cage_vertices(self._h), (self.vertex_count, 3), np.float64)

    @property
    def triangles(self):
        """As oriented by the cage (outward)."""
        return A.copy_out(L.cd_cage_triangles(self._h), (self.triangle_count, 3), np.int32)

    def winding(self, points, context=None):
        """Generalized winding number at each point (1 inside, 0 outside)."""
        ctx = _ctx(context)
        p = A.points("points", points, dtypes=(np.float64,))
        w = np.empty(len(p), dtype=np.float64)
        outside = c_int64()
        ctx._check(L.cd_cage_winding(ctx._h, self._h, A.ptr(p, c_double), len(p), A.ptr(w, c_double),
                                     byref(outside)))
        return w

    def bind(self, points, context=None):
        """Binds points (n x 3) to this cage: a Binding."""
        return Binding(self, points, context)

    def bind_handles(self, points, handles, **options):
        """Binds points (n x 3) in handle space: a HandleBinding (options as HandleBinding's)."""
        from ._handles import HandleBinding
        return HandleBinding(self, points, handles, **options)

    def __repr__(self):
        return "<cagedeform.Cage: %d vertices, %d triangles>" % (self.vertex_count, self.triangle_count)

    def __del__(self):
        _release(self, "cd_cage_destroy")


class Binding:
    """Mean value coordinates of points with respect to a cage.

    Binding(cage, points) binds with the context's backend and precision
    (float32 points use cd_bind_f without a copy); Binding.load(path) and
    Binding.deserialize(data) read bind files."""

    def __init__(self, cage, points, context=None):
        ctx = _ctx(context)
        if not isinstance(cage, Cage):
            raise ValueError("cage: expected a cagedeform.Cage, got %s" % type(cage).__name__)
        p = A.points("points", points)
        h = c_void_p()
        if p.dtype == np.float32:
            ctx._check(L.cd_bind_f(ctx._h, cage._h, A.ptr(p, c_float), len(p), byref(h)))
        else:
            ctx._check(L.cd_bind(ctx._h, cage._h, A.ptr(p, c_double), len(p), byref(h)))
        self._h = h

    @classmethod
    def _wrap(cls, handle):
        b = cls.__new__(cls)
        b._h = handle
        return b

    @classmethod
    def load(cls, path, context=None):
        ctx = _ctx(context)
        h = c_void_p()
        ctx._check(L.cd_binding_load(ctx._h, _path(path), byref(h)))
        return cls._wrap(h)

    @classmethod
    def deserialize(cls, data, context=None):
        ctx = _ctx(context)
        buf = bytes(data)
        h = c_void_p()
        ctx._check(L.cd_binding_deserialize(ctx._h, buf, len(buf), byref(h)))
        return cls._wrap(h)

    def save(self, path, context=None):
        """Writes a bind file (atomically)."""
        ctx = _ctx(context)
        ctx._check(L.cd_binding_save(ctx._h, self._h, _path(path)))

    def serialize(self, context=None):
        ctx = _ctx(context)
        size = L.cd_binding_serialized_size(self._h)
        buf = ctypes.create_string_buffer(size)
        ctx._check(L.cd_binding_serialize(ctx._h, self._h, buf, size))
        return buf.raw

    @property
    def point_count(self):
        return L.cd_binding_point_count(self._h)

    @property
    def cage_vertex_count(self):
        return L.cd_binding_cage_vertex_count(self._h)

    @property
    def cage_triangle_count(self):
        return L.cd_binding_cage_triangle_count(self._h)

    @property
    def near_surface_count(self):
        return L.cd_binding_near_surface_count(self._h)

    @property
    def precision(self):
        return "double" if L.cd_binding_precision(self._h) == 1 else "single"

    @property
    def rest_points(self):
        return A.copy_out(L.cd_binding_rest_points(self._h), (self.point_count, 3), np.float64)

    @property
    def rest_cage(self):
        return A.copy_out(L.cd_binding_rest_cage(self._h), (self.cage_vertex_count, 3), np.float64)

    @property
    def cage_triangles(self):
        return A.copy_out(L.cd_binding_cage_triangles(self._h), (self.cage_triangle_count, 3), np.int32)

    @property
    def triangles(self):
        """Model triangles kept with the binding (shape (0, 3) if none)."""
        count = c_int64()
        p = L.cd_binding_triangles(self._h, byref(count))
        return A.copy_out(p, (count.value, 3), np.int32)

    @triangles.setter
    def triangles(self, tris):
        t = A.triangles("triangles", tris, allow_none=True)
        ctx = _ctx(None)
        ctx._check(L.cd_binding_set_triangles(ctx._h, self._h, A.ptr(t, c_int32), len(t)))

    def weights(self, point, context=None):
        """The cage_vertex_count weights of one point (summing to 1)."""
        ctx = _ctx(context)
        row = np.empty(self.cage_vertex_count, dtype=np.float64)
        ctx._check(L.cd_binding_weights(ctx._h, self._h, int(point), A.ptr(row, c_double), row.size))
        return row

    def check_cage(self, vertices, triangles=None, context=None):
        """Raises InputError unless a deformed cage fits the bound one."""
        ctx = _ctx(context)
        v = A.points("vertices", vertices, dtypes=(np.float64,))
        t = None if triangles is None else A.triangles("triangles", triangles)
        ctx._check(L.cd_binding_check_cage(ctx._h, self._h, A.ptr(v, c_double), len(v),
                                           None if t is None else A.ptr(t, c_int32), 0 if t is None else len(t)))

    def evaluate(self, cages, out=None, dtype=None, context=None):
        """Deformed points for one deformed cage (shape (V, 3): returns (n, 3))
        or for many frames (shape (F, V, 3): returns (F, n, 3), one pass over
        the weights).  One frame gives float64 (float32 for a float32 cage or
        dtype=np.float32); several frames give float32.  out: an array to fill
        (C-contiguous, the result's shape and dtype)."""
        ctx = _ctx(context)
        c, single = A.frames("cages", cages, self.cage_vertex_count)
        n = self.point_count
        if single:
            want = np.dtype(dtype if dtype is not None else c.dtype).type
            if want not in A.FLOATS:
                raise ValueError("dtype must be float64 or float32, not %s" % np.dtype(want))
            o = A.output("evaluate", out, (n, 3), want)
            if want == np.float64:
                c = np.ascontiguousarray(c, dtype=np.float64)
                ctx._check(L.cd_evaluate(ctx._h, self._h, A.ptr(c, c_double), c.size, A.ptr(o, c_double), o.size))
            elif c.dtype == np.float32:
                ctx._check(L.cd_evaluate_ff(ctx._h, self._h, A.ptr(c, c_float), c.size, A.ptr(o, c_float), o.size))
            else:
                ctx._check(L.cd_evaluate_f(ctx._h, self._h, A.ptr(c, c_double), c.size, A.ptr(o, c_float), o.size))
            return o
        if dtype is not None and np.dtype(dtype) != np.float32:
            raise ValueError("several frames are evaluated in float32 (dtype=%s asked)" % np.dtype(dtype))
        o = A.output("evaluate", out, (len(c), n, 3), np.float32)
        if c.dtype == np.float32:
            ctx._check(L.cd_evaluate_batch_ff(ctx._h, self._h, len(c), A.ptr(c, c_float), c.size, A.ptr(o, c_float),
                                              o.size))
        else:
            ctx._check(L.cd_evaluate_batch(ctx._h, self._h, len(c), A.ptr(c, c_double), c.size, A.ptr(o, c_float),
                                           o.size))
        return o

    def __repr__(self):
        return "<cagedeform.Binding: %d points, %d cage vertices, %s precision>" % (
            self.point_count, self.cage_vertex_count, self.precision)

    def __del__(self):
        _release(self, "cd_binding_destroy")


METHODS = {"laplacian": 0, "arap": 1}
LAPLACIANS = {"uniform": 0, "cotan": 1}


class Solver:
    """Laplacian least squares (or ARAP) deformation of a cage from handle
    targets, factored once with CHOLMOD."""

    def __init__(self, cage, handles, method="laplacian", laplacian="uniform", weight=1.0, exact=False,
                 arap_iterations=10, arap_tolerance=1e-6, context=None):
        ctx = _ctx(context)
        if method not in METHODS or laplacian not in LAPLACIANS:
            raise ValueError("method must be one of %s and laplacian one of %s" % (sorted(METHODS), sorted(LAPLACIANS)))
        o = L.SolverOptions()
        L.cd_solver_options_init(byref(o))
        o.method, o.laplacian, o.weight, o.exact = METHODS[method], LAPLACIANS[laplacian], float(weight), int(exact)
        o.arap_iterations, o.arap_tolerance = int(arap_iterations), float(arap_tolerance)
        hs = A.indices("handles", handles)
        h = c_void_p()
        ctx._check(L.cd_solver_create(ctx._h, cage._h, A.ptr(hs, c_int32), len(hs), byref(o), byref(h)))
        self._h = h
        self.vertex_count = cage.vertex_count

    @property
    def handle_count(self):
        return L.cd_solver_handle_count(self._h)

    @property
    def factorization_count(self):
        return L.cd_solver_factorization_count(self._h)

    @property
    def last_iterations(self):
        return L.cd_solver_last_iterations(self._h)

    def set_handles(self, handles, context=None):
        ctx = _ctx(context)
        hs = A.indices("handles", handles)
        ctx._check(L.cd_solver_set_handles(ctx._h, self._h, A.ptr(hs, c_int32), len(hs)))

    def solve(self, targets, out=None, context=None):
        """Cage vertices (V, 3) float64 for the handle targets (handle_count, 3)."""
        ctx = _ctx(context)
        t = A.points("targets", targets, dtypes=(np.float64,), rows=self.handle_count)
        o = A.output("solve", out, (self.vertex_count, 3), np.float64)
        ctx._check(L.cd_solver_solve(ctx._h, self._h, A.ptr(t, c_double), t.size, A.ptr(o, c_double), o.size))
        return o

    def __repr__(self):
        return "<cagedeform.Solver: %d cage vertices, %d handles>" % (self.vertex_count, self.handle_count)

    def __del__(self):
        _release(self, "cd_solver_destroy")


class Mesh:
    """An OBJ mesh (polygons fan-triangulated, vertex order kept); saving
    keeps its texture coordinates, groups and materials."""

    def __init__(self, path, context=None):
        ctx = _ctx(context)
        h = c_void_p()
        ctx._check(L.cd_mesh_load_obj(ctx._h, _path(path), byref(h)))
        self._h = h
        self.path = os.fspath(path)

    load = classmethod(lambda cls, path, context=None: cls(path, context))

    @property
    def vertex_count(self):
        return L.cd_mesh_vertex_count(self._h)

    @property
    def triangle_count(self):
        return L.cd_mesh_triangle_count(self._h)

    @property
    def vertices(self):
        return A.copy_out(L.cd_mesh_vertices(self._h), (self.vertex_count, 3), np.float64)

    @property
    def triangles(self):
        return A.copy_out(L.cd_mesh_triangles(self._h), (self.triangle_count, 3), np.int32)

    def _positions(self, positions):
        if positions is None:
            return None, None, 0
        p = A.points("positions", positions, dtypes=(np.float64,), rows=self.vertex_count)
        return p, A.ptr(p, c_double), p.size

    def normals(self, positions=None, context=None):
        """Unit area-weighted vertex normals (those save() writes)."""
        ctx = _ctx(context)
        keep, p, n = self._positions(positions)
        out = np.empty((self.vertex_count, 3), dtype=np.float64)
        ctx._check(L.cd_mesh_normals(ctx._h, self._h, p, n, A.ptr(out, c_double), out.size))
        return out

    def save(self, path, positions=None, context=None):
        """Writes the mesh (atomically) with new vertex positions (None: its own)."""
        ctx = _ctx(context)
        keep, p, n = self._positions(positions)
        ctx._check(L.cd_mesh_save_obj(ctx._h, self._h, p, n, _path(path)))

    def __repr__(self):
        return "<cagedeform.Mesh %s: %d vertices, %d triangles>" % (self.path, self.vertex_count, self.triangle_count)

    def __del__(self):
        _release(self, "cd_mesh_destroy")


def load_obj(path, context=None):
    return Mesh(path, context)


def write_obj(path, vertices, triangles, context=None):
    """Writes a plain OBJ (v and f lines) from arrays, atomically."""
    ctx = _ctx(context)
    v = A.points("vertices", vertices, dtypes=(np.float64,))
    t = A.triangles("triangles", triangles, allow_none=True)
    ctx._check(L.cd_write_obj(ctx._h, _path(path), A.ptr(v, c_double), len(v), A.ptr(t, c_int32), len(t)))


def vertex_normals(vertices, triangles, context=None):
    """Unit area-weighted vertex normals of a triangle mesh given as arrays."""
    ctx = _ctx(context)
    v = A.points("vertices", vertices, dtypes=(np.float64,))
    t = A.triangles("triangles", triangles)
    out = np.empty((len(v), 3), dtype=np.float64)
    ctx._check(L.cd_vertex_normals(ctx._h, A.ptr(v, c_double), len(v), A.ptr(t, c_int32), len(t),
                                   A.ptr(out, c_double), out.size))
    return out


def _report(r):
    return {name: getattr(r, name) for name, _ in L.AutocageReport._fields_ if name != "struct_size"}


def autocage(vertices, triangles=None, max_triangles=300, margin=0.01, resolution=0, closing=-1.0, context=None):
    """A tight closed cage around a model (triangle soup or point cloud):
    returns (cage_vertices (V, 3) float64, cage_triangles (T, 3) int32, report dict)."""
    ctx = _ctx(context)
    v = A.points("vertices", vertices, dtypes=(np.float64,))
    t = A.triangles("triangles", triangles, vertex_count=len(v), allow_none=True)
    o = L.AutocageOptions()
    L.cd_autocage_options_init(byref(o))
    o.max_triangles, o.margin = int(max_triangles), float(margin)
    o.resolution, o.closing = int(resolution), float(closing)
    rep = L.AutocageReport()
    rep.struct_size = ctypes.sizeof(rep)
    cv, ct = L.c_double_p(), L.c_int32_p()
    nv, nt = c_int64(), c_int64()
    ctx._check(L.cd_autocage(ctx._h, A.ptr(v, c_double), len(v), A.ptr(t, c_int32), len(t), byref(o), byref(cv),
                             byref(nv), byref(ct), byref(nt), byref(rep)))
    try:
        return (A.copy_out(cv, (nv.value, 3), np.float64), A.copy_out(ct, (nt.value, 3), np.int32), _report(rep))
    finally:
        L.cd_free(cv)
        L.cd_free(ct)


def autocage_measure(vertices, triangles, cage_vertices, cage_triangles, context=None):
    """Measures a closed cage against a model: the report dict of autocage."""
    ctx = _ctx(context)
    v = A.points("vertices", vertices, dtypes=(np.float64,))
    t = A.triangles("triangles", triangles, vertex_count=len(v), allow_none=True)
    cv = A.points("cage_vertices", cage_vertices, dtypes=(np.float64,))
    ct = A.triangles("cage_triangles", cage_triangles, vertex_count=len(cv))
    rep = L.AutocageReport()
    rep.struct_size = ctypes.sizeof(rep)
    ctx._check(L.cd_autocage_measure(ctx._h, A.ptr(v, c_double), len(v), A.ptr(t, c_int32), len(t),
                                     A.ptr(cv, c_double), len(cv), A.ptr(ct, c_int32), len(ct), byref(rep)))
    return _report(rep)
