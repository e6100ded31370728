"""The plant's native libraries, built by CMake into ``$MIC_BUILD_DIR/plant`` (default
build/firmware/plant): the ``mic.forces`` MuJoCo engine plugin (plant/plugin) and the sensor
sampler (plant/sampler), the same code the native plant node runs.

* ``load_plugin()`` registers the plugin with MuJoCo (once per process); a model of the plant's
  MJCF compiles only after it.
* ``Sampler(model, data, names, seed)`` is the C sampler over a model's sensors (ctypes).
"""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

import mujoco
import numpy as np

from .model import PLUGIN
from mic_sffr.paths import build_dir  # the one build-folder rule (mic_sffr/paths.py); re-exported


class NativeLibraryError(RuntimeError):
    """A native plant library is missing or unusable: the message names the file."""




def library_path(name: str) -> Path:
    """$MIC_PY_NATIVE_DIR/plant/lib{name}.so, else the build's: a sanitizer build's instrumented
    libraries cannot load into an uninstrumented Python (undefined __asan_* symbols), so `make
    test-asan` points the Python side at the plain build's (the same sources)."""
    native = os.environ.get("MIC_PY_NATIVE_DIR")
    return (Path(native) if native else build_dir()) / "plant" / f"lib{name}.so"


_loaded: dict = {}


def load_plugin() -> Path:
    """Register mic.forces with MuJoCo (idempotent). NativeLibraryError when it cannot."""
    if "plugin" in _loaded:
        return _loaded["plugin"]
    path = library_path("mic_forces")
    if not path.is_file():
        raise NativeLibraryError(f"{path}: the {PLUGIN} plugin is not built (run `make build`)")
    mujoco.mj_loadPluginLibrary(str(path))
    _loaded["plugin"] = path
    return path


class Momentum(ctypes.Structure):
    """mic_momentum of plant/sampler/mic_sampler.h."""
    _fields_ = [("mass", ctypes.c_double), ("cm", ctypes.c_double * 2), ("p", ctypes.c_double * 2),
                ("l_origin", ctypes.c_double), ("l_cm", ctypes.c_double), ("kinetic_energy", ctypes.c_double)]


def momentum_of(model: mujoco.MjModel, data: mujoco.MjData, ls: float) -> Momentum:
    """The system's momentum and energy by the native plant's one definition (mic_momentum_of:
    needs mj_forward's position and velocity stages at data)."""
    out = Momentum()
    _sampler_lib().mic_momentum_of(model._address, data._address, ls, ctypes.byref(out))
    return out


def _sampler_lib() -> ctypes.CDLL:
    if "sampler" not in _loaded:
        path = library_path("mic_sampler")
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as e:
            raise NativeLibraryError(f"{path}: {e} (run `make build`)") from None
        lib.mic_sampler_size.restype = ctypes.c_int
        lib.mic_sampler_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(ctypes.c_char_p),
                                         ctypes.c_int, ctypes.c_uint64, ctypes.c_char_p, ctypes.c_int]
        lib.mic_sampler_init.restype = ctypes.c_int
        for f in (lib.mic_sampler_truth, lib.mic_sampler_sample):
            f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
            f.restype = None
        lib.mic_sampler_reseed.argtypes = [ctypes.c_void_p]
        lib.mic_sampler_normal.argtypes = [ctypes.c_void_p]
        lib.mic_sampler_normal.restype = ctypes.c_double
        lib.mic_momentum_of.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                                        ctypes.POINTER(Momentum)]
        lib.mic_momentum_of.restype = None
        _loaded["sampler"] = lib
    return _loaded["sampler"]


class Sampler:
    """plant/sampler/mic_sampler.h over (model, data): signals by name, in the given order."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, names, seed: int):
        self.lib = lib = _sampler_lib()
        self.names = tuple(names)
        self._buf = ctypes.create_string_buffer(lib.mic_sampler_size())
        self._m, self._d = model._address, data._address
        arr = (ctypes.c_char_p * len(self.names))(*[n.encode() for n in self.names])
        err = ctypes.create_string_buffer(256)
        if lib.mic_sampler_init(self._buf, self._m, arr, len(self.names), seed, err, len(err)) != 0:
            raise NativeLibraryError(f"sampler: {err.value.decode()}")
        self.out = np.zeros(len(self.names))
        self._out = self.out.ctypes.data

    def reseed(self) -> None:
        self.lib.mic_sampler_reseed(self._buf)

    def truth(self) -> np.ndarray:
        self.lib.mic_sampler_truth(self._buf, self._m, self._d, self._out)
        return self.out.copy()

    def sample(self) -> np.ndarray:
        self.lib.mic_sampler_sample(self._buf, self._m, self._d, self._out)
        return self.out.copy()

    def normal(self) -> float:
        return float(self.lib.mic_sampler_normal(self._buf))
