"""A minimal fmpy-based driver of one Co-Simulation FMU for the tests (names resolved once)."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

__all__ = ["Slave"]


class Slave:
    """Instantiate an FMU, set start values, step it, read named outputs."""

    def __init__(self, path, start=None, instance="test", log=None):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages = log if log is not None else []

        def logger(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance,
        )
        self.fmu.instantiate(loggingOn=True, callbacks=self.callbacks)
        self.t = 0.0
        self.start = dict(start or {})

    def initialize(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(self.start)
        self.fmu.exitInitializationMode()

    def set(self, values):
        for name, value in values.items():
            if self.types[name] == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            elif self.types[name] == "Boolean":
                self.fmu.setBoolean([self.vr[name]], [bool(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def assert_set_refused(self, values, expected):
        """Setting ``values`` fails, the FMU logs a message containing ``expected``; frees the instance."""
        with pytest.raises(FMICallException):
            self.set(values)
        assert any(expected in msg for _, _, msg in self.messages), self.messages
        self.fmu.freeInstance()

    def get(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def flags(self, *names):
        """Boolean variables, as a numpy bool array."""
        return np.array(self.fmu.getBoolean([self.vr[n] for n in names]), dtype=bool)

    def array(self, base, n):
        return self.get(*[f"{base}[{i + 1}]" for i in range(n)])

    def step(self, k, h=1e-3, t0=0.0):
        """Step k times; communication points t0 + i*h (never accumulated)."""
        for i in range(k):
            self.fmu.doStep(currentCommunicationPoint=t0 + i * h, communicationStepSize=h)
        self.t = t0 + k * h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
