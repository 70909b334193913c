"""A raw ctypes view of an FMU's binary: every fmi2 function with its exact C signature, and
the statuses and log lines it returns, without fmpy's exception wrapping. Log messages are
formatted by fmpy's native logger proxy (the FMI logger is variadic)."""

import contextlib
import os
import pathlib
import zipfile
from ctypes import (CDLL, POINTER, byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint,
                    c_void_p, create_string_buffer)

from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy
from fmpy.model_description import read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

vr_p = POINTER(c_uint)
SIGNATURES = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [c_void_p, c_int, c_size_t, POINTER(c_char_p)]),
    "fmi2Instantiate": (c_void_p, [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]),
    "fmi2FreeInstance": (None, [c_void_p]),
    "fmi2SetupExperiment": (c_int, [c_void_p, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [c_void_p]),
    "fmi2ExitInitializationMode": (c_int, [c_void_p]),
    "fmi2Terminate": (c_int, [c_void_p]),
    "fmi2Reset": (c_int, [c_void_p]),
    "fmi2GetReal": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_double)]),
    "fmi2GetInteger": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int)]),
    "fmi2GetBoolean": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int)]),
    "fmi2GetString": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_char_p)]),
    "fmi2SetReal": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_double)]),
    "fmi2SetInteger": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int)]),
    "fmi2SetBoolean": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int)]),
    "fmi2SetString": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_char_p)]),
    "fmi2GetFMUstate": (c_int, [c_void_p, POINTER(c_void_p)]),
    "fmi2SetFMUstate": (c_int, [c_void_p, c_void_p]),
    "fmi2FreeFMUstate": (c_int, [c_void_p, POINTER(c_void_p)]),
    "fmi2SerializedFMUstateSize": (c_int, [c_void_p, c_void_p, POINTER(c_size_t)]),
    "fmi2SerializeFMUstate": (c_int, [c_void_p, c_void_p, POINTER(c_char), c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [c_void_p, POINTER(c_char), c_size_t, POINTER(c_void_p)]),
    "fmi2GetDirectionalDerivative": (c_int, [c_void_p, vr_p, c_size_t, vr_p, c_size_t,
                                             POINTER(c_double), POINTER(c_double)]),
    "fmi2SetRealInputDerivatives": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int), POINTER(c_double)]),
    "fmi2GetRealOutputDerivatives": (c_int, [c_void_p, vr_p, c_size_t, POINTER(c_int), POINTER(c_double)]),
    "fmi2DoStep": (c_int, [c_void_p, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [c_void_p]),
    "fmi2GetStatus": (c_int, [c_void_p, c_int, POINTER(c_int)]),
    "fmi2GetRealStatus": (c_int, [c_void_p, c_int, POINTER(c_double)]),
    "fmi2GetIntegerStatus": (c_int, [c_void_p, c_int, POINTER(c_int)]),
    "fmi2GetBooleanStatus": (c_int, [c_void_p, c_int, POINTER(c_int)]),
    "fmi2GetStringStatus": (c_int, [c_void_p, c_int, POINTER(c_char_p)]),
}


# fmu-field's test hook (feature `test-hooks`, only in the tests' build of field.fmu, see
# conftest.field_with_test_hooks): while this is set, fmi2DoStep panics.
PANIC_ON_STEP = "SHOAL_TEST_PANIC_ON_STEP"


@contextlib.contextmanager
def panic_on_step():
    """Makes the test-hook build of field.fmu panic in fmi2DoStep within the block."""
    os.environ[PANIC_ON_STEP] = "1"
    try:
        yield
    finally:
        del os.environ[PANIC_ON_STEP]


def vrs(*values):
    return (c_uint * len(values))(*values)


def reals(*values):
    return (c_double * len(values))(*values)


def ints(*values):
    return (c_int * len(values))(*values)


# fmpy's native logger proxy keeps the Python logger it wraps in one global (s_logger in its
# logging library): every addLoggerProxy call replaces it for all callers, fmpy's own FMU2Slave
# included. So there is exactly one logger here, registered once and alive for the process;
# a per-FMU logger would dangle once its object is collected.
LOG = []  # (instance name, status, category, message) from every instance in this process


def _on_log(env, name, status, category, message):
    LOG.append(((name or b"").decode(), status, (category or b"").decode(), (message or b"").decode()))


_LOGGER = fmi2CallbackLoggerTYPE(_on_log)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _LOGGER
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(CALLBACKS))


class RawFmu:
    """An unpacked FMU and its binary loaded with ctypes."""

    def __init__(self, fmu: pathlib.Path, unpack_to: pathlib.Path):
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unpack_to)
        self.dir = unpack_to
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        ident = self.md.coSimulation.modelIdentifier
        self.lib = CDLL(str(unpack_to / "binaries" / "linux64" / f"{ident}.so"))
        for name, (restype, argtypes) in SIGNATURES.items():
            f = getattr(self.lib, name)
            f.restype = restype
            f.argtypes = argtypes
        self.log = LOG
        self.callbacks = CALLBACKS

    def resource_uri(self) -> bytes:
        return (self.dir / "resources").as_uri().encode()

    def instantiate(self, name=b"raw", guid=None, resources=True, logging_on=1):
        guid = guid if guid is not None else self.md.guid.encode()
        uri = self.resource_uri() if resources else None
        return self.lib.fmi2Instantiate(name, 1, guid, uri, byref(self.callbacks), 0, logging_on)

    def __getattr__(self, name):
        # fmu.DoStep(c, ...) -> lib.fmi2DoStep(c, ...)
        return getattr(self.lib, "fmi2" + name)

    def lines_since(self, mark: int):
        return self.log[mark:]
