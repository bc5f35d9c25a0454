"""The project is configured in pyproject.toml; this adds what a setup.cfg cannot say:

- the scenario files: ``scenarios/`` becomes ``cmmg_fmu/scenario/shipped/`` in the wheel, so
  that an installed ``cmmg`` lists and runs them (cmmg_fmu/scenario/shipped.py finds them);
- the compiled segment kernel, cmmg_fmu/physics/kernel.py through Cython with the directives
  and flags of fmu_build/kernel.py (docs/model.md, decision 48). It is optional: where it
  cannot be built the install goes on without it, and the package runs the same source as
  Python and says so once (cmmg_fmu/physics/kernel_loader.py).
"""

import importlib.util
import shutil
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


def _kernel_build():
    """fmu_build/kernel.py, loaded by path (the fmu_build package imports pythonfmu)."""
    spec = importlib.util.spec_from_file_location("_kernel_build", ROOT / "fmu_build" / "kernel.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildPyWithScenarios(build_py):
    def run(self):
        super().run()
        source = ROOT / "scenarios"
        target = Path(self.build_lib) / "cmmg_fmu" / "scenario" / "shipped"
        shutil.copytree(source, target, dirs_exist_ok=True)


class OptionalBuildExt(build_ext):
    """Builds the kernel if it can; a failure is a warning, not a failed install."""

    def run(self):
        try:
            super().run()
        except Exception as err:  # noqa: BLE001 (no compiler, no Python headers, ...)
            self.warn(f"the compiled kernel is not built, the pure-Python one runs: {err}")
            return
        # the kernel_loader runs a built kernel only beside the source it was built from
        build = _kernel_build()
        source = ROOT / "cmmg_fmu" / build.SOURCE
        places = [Path(self.build_lib) / "cmmg_fmu" / "physics"]
        if self.inplace:
            places.append(source.parent)
        for place in places:
            if list(place.glob("kernel.*.so")) or list(place.glob("kernel.*.pyd")):
                build.write_digest(source, place)

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as err:  # noqa: BLE001
            self.warn(f"the compiled kernel is not built, the pure-Python one runs: {err}")


def _extensions():
    build = _kernel_build()
    try:
        from Cython.Build import cythonize
    except ImportError:
        print("Cython is not installed: the compiled kernel is not built")
        return []
    kernel = Extension(
        "cmmg_fmu.physics.kernel",
        [str(Path("cmmg_fmu") / build.SOURCE)],
        extra_compile_args=build.COMPILE_ARGS,
    )
    try:
        # the C file goes to build/, not into the package (and so not into the wheel)
        return cythonize(
            [kernel], compiler_directives=build.DIRECTIVES, build_dir="build/cython", quiet=True
        )
    except Exception as err:  # noqa: BLE001 (Cython's CompileError)
        print(f"the kernel cannot be translated to C, the pure-Python one runs: {err}")
        return []


setup(
    cmdclass={"build_py": BuildPyWithScenarios, "build_ext": OptionalBuildExt},
    ext_modules=_extensions(),
)
