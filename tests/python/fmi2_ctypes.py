"""A minimal ctypes binding of an FMU's shared library for the misuse and memory tests: every
call is made directly, with exactly the arguments given (no FMPy status checking), and log
messages are captured through FMPy's logger proxy (which formats the C variadic arguments)."""

import ctypes
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p

from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

OK, WARNING, DISCARD, ERROR, FATAL = range(5)


class Library:
    def __init__(self, path):
        self.lib = ctypes.CDLL(str(path))
        self.messages = []

        def log(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        addLoggerProxy(byref(self.callbacks))
        L = self.lib
        L.fmi2Instantiate.restype = c_void_p
        L.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]
        for name in ["fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                     "fmi2Terminate", "fmi2Reset", "fmi2CancelStep"]:
            getattr(L, name).argtypes = [c_void_p]
            getattr(L, name).restype = c_int
        L.fmi2FreeInstance.argtypes = [c_void_p]
        L.fmi2FreeInstance.restype = None
        L.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int, c_double]
        L.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]
        for t, ct in [("Real", c_double), ("Integer", c_int), ("Boolean", c_int)]:
            getattr(L, f"fmi2Get{t}").argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
            getattr(L, f"fmi2Set{t}").argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        L.fmi2GetString.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        L.fmi2SetString.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        L.fmi2GetFMUstate.argtypes = [c_void_p, c_void_p]
        L.fmi2SetFMUstate.argtypes = [c_void_p, c_void_p]
        L.fmi2FreeFMUstate.argtypes = [c_void_p, c_void_p]
        L.fmi2SerializedFMUstateSize.argtypes = [c_void_p, c_void_p, c_void_p]
        L.fmi2SerializeFMUstate.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t]
        L.fmi2DeSerializeFMUstate.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        L.fmi2SetDebugLogging.argtypes = [c_void_p, c_int, c_size_t, c_void_p]
        for t in ["", "Real", "Integer", "Boolean", "String"]:
            getattr(L, f"fmi2Get{t}Status").argtypes = [c_void_p, c_int, c_void_p]

    def instantiate(self, guid, name=b"t", kind=1, logging=0):
        return self.lib.fmi2Instantiate(name, kind, guid, None, byref(self.callbacks), 0, logging)

    def errors(self):
        """Takes the captured error/discard messages."""
        out = [m for s, c, m in self.messages if s in (DISCARD, ERROR)]
        self.messages.clear()
        return out

    @staticmethod
    def vrs(*values):
        return (c_uint * len(values))(*values)

    @staticmethod
    def reals(*values):
        return (c_double * len(values))(*values)
