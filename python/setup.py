"""Build step of the cagedeform Python package: bundles the project's shared
library (libcagedeform.so.*) into cagedeform/_native/.

The library is taken from, in order: the CAGEDEFORM_LIBRARY environment
variable (a path to libcagedeform.so*), the project's build folder next to
this one (../build, or $CAGEDEFORM_BUILD), or the installed copy that
pkg-config reports.  Without one the build stops and says what to do.
"""
import glob
import os
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

HERE = os.path.dirname(os.path.abspath(__file__))


def find_library():
    env = os.environ.get("CAGEDEFORM_LIBRARY")
    if env:
        if not os.path.isfile(env):
            raise SystemExit("CAGEDEFORM_LIBRARY=%s is not a file" % env)
        return env
    build = os.environ.get("CAGEDEFORM_BUILD", os.path.join(HERE, "..", "build"))
    found = sorted(glob.glob(os.path.join(build, "libcagedeform.so.*.*.*")))
    if found:
        return found[-1]
    try:
        libdir = subprocess.run(["pkg-config", "--variable=libdir", "cagedeform"], check=True,
                                capture_output=True, text=True).stdout.strip()
        found = sorted(glob.glob(os.path.join(libdir, "libcagedeform.so.*.*.*")))
        if found:
            return found[-1]
    except (OSError, subprocess.CalledProcessError):
        pass
    raise SystemExit("cagedeform: libcagedeform.so not found: run `make` in the project first (it builds "
                     "build/libcagedeform.so), or set CAGEDEFORM_LIBRARY=/path/to/libcagedeform.so.X.Y.Z, "
                     "or install the library where pkg-config finds it")


class BuildWithLibrary(build_py):
    def run(self):
        super().run()
        lib = find_library()
        target = os.path.join(self.build_lib, "cagedeform", "_native")
        os.makedirs(target, exist_ok=True)
        for old in glob.glob(os.path.join(target, "libcagedeform*")):
            os.remove(old)
        shutil.copy2(os.path.realpath(lib), os.path.join(target, "libcagedeform.so"))
        self.announce("bundled %s" % os.path.realpath(lib), level=2)


class BinaryDistribution(Distribution):
    """The wheel holds a native library: platform specific."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildWithLibrary}, distclass=BinaryDistribution)
