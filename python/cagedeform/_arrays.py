"""numpy array checks: shapes and dtypes are checked here, with a ValueError
that names the argument; C-contiguous arrays of the right dtype are passed
to the library without a copy."""
import ctypes

import numpy as np

FLOATS = (np.float64, np.float32)


def points(name, a, dtypes=FLOATS, rows=None):
    """An (n, 3) float array (n = rows if given), C-contiguous, of one of
    dtypes (the first one when converting from another float type)."""
    arr = np.asarray(a)
    if arr.dtype.kind != "f":
        raise ValueError("%s: expected a float array (float64 or float32), got dtype %s" % (name, arr.dtype))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError("%s: expected shape (n, 3), got %s" % (name, arr.shape))
    if rows is not None and arr.shape[0] != rows:
        raise ValueError("%s: expected %d rows (shape (%d, 3)), got %d" % (name, rows, rows, arr.shape[0]))
    dtype = arr.dtype.type if arr.dtype.type in dtypes else dtypes[0]
    return np.ascontiguousarray(arr, dtype=dtype)


def frames(name, a, rows):
    """(frames, rows, 3) or (rows, 3) floats: returns the array as
    (frames, rows, 3), C-contiguous float64 or float32, and whether it was one frame."""
    arr = np.asarray(a)
    if arr.dtype.kind != "f":
        raise ValueError("%s: expected a float array (float64 or float32), got dtype %s" % (name, arr.dtype))
    if arr.ndim == 2:
        single = True
        arr = arr[np.newaxis]
    elif arr.ndim == 3:
        single = False
    else:
        raise ValueError("%s: expected shape (%d, 3) or (frames, %d, 3), got %s" % (name, rows, rows, arr.shape))
    if arr.shape[1:] != (rows, 3):
        raise ValueError("%s: expected shape (%d, 3) or (frames, %d, 3) (the bound cage has %d vertices), got %s"
                         % (name, rows, rows, rows, np.asarray(a).shape))
    dtype = arr.dtype.type if arr.dtype.type in FLOATS else np.float64
    return np.ascontiguousarray(arr, dtype=dtype), single


def triangles(name, a, vertex_count=None, allow_none=False):
    """An (m, 3) integer array as C-contiguous int32 (indices checked against vertex_count)."""
    if a is None and allow_none:
        return np.zeros((0, 3), dtype=np.int32)
    arr = np.asarray(a)
    if arr.dtype.kind not in "iu":
        raise ValueError("%s: expected an integer array of vertex indices, got dtype %s" % (name, arr.dtype))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError("%s: expected shape (m, 3), got %s" % (name, arr.shape))
    if arr.size and (arr.min() < 0 or arr.max() > np.iinfo(np.int32).max):
        raise ValueError("%s: indices must be in 0 .. %d" % (name, np.iinfo(np.int32).max))
    if vertex_count is not None and arr.size and arr.max() >= vertex_count:
        raise ValueError("%s: index %d is out of range (%d vertices)" % (name, int(arr.max()), vertex_count))
    return np.ascontiguousarray(arr, dtype=np.int32)


def indices(name, a):
    """A 1-D integer array as C-contiguous int32."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "iu":
        raise ValueError("%s: expected integer indices, got dtype %s" % (name, arr.dtype))
    if arr.ndim != 1:
        raise ValueError("%s: expected a 1-D array, got shape %s" % (name, arr.shape))
    if arr.size and (arr.min() < 0 or arr.max() > np.iinfo(np.int32).max):
        raise ValueError("%s: indices must be in 0 .. %d" % (name, np.iinfo(np.int32).max))
    return np.ascontiguousarray(arr, dtype=np.int32)


def output(name, out, shape, dtype):
    """The caller's out array (checked: shape, dtype, C-contiguous, writeable) or a new one."""
    if out is None:
        return np.empty(shape, dtype=dtype)
    if not isinstance(out, np.ndarray):
        raise ValueError("%s: out must be a numpy array" % name)
    if out.shape != tuple(shape) or out.dtype != np.dtype(dtype):
        raise ValueError("%s: out must have shape %s and dtype %s, got %s %s"
                         % (name, tuple(shape), np.dtype(dtype), out.shape, out.dtype))
    if not out.flags.c_contiguous or not out.flags.writeable:
        raise ValueError("%s: out must be C-contiguous and writeable" % name)
    return out


def ptr(arr, ctype):
    return arr.ctypes.data_as(ctypes.POINTER(ctype))


def copy_out(pointer, shape, dtype):
    """A numpy copy of library-owned memory (None for NULL)."""
    count = int(np.prod(shape))
    if not pointer or count == 0:
        return np.zeros(shape, dtype=dtype)
    return np.ctypeslib.as_array(pointer, shape=(count,)).reshape(shape).astype(dtype, copy=True)
