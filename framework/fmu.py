"""FMUs as components: ``impl: fmu`` with ``path:`` wraps an FMI 2.0 or 3.0 co-simulation FMU (fmpy).

The FMU's inputs and outputs (Real / Float64 scalars) become scalar ports with the units of its
modelDescription; its parameters are set through ``params.parameters``. Rollback (implicit coupling,
checkpoints) uses the FMU's get/set state and serialisation where the FMU declares them
(``canGetAndSetFMUstate`` and ``canSerializeFMUstate``), and is refused with a clear error otherwise.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from .core import (Component, Parameters, Port, ScenarioError, SimulationError, StateUnavailable, param,
                   readonly, scalar)
from .units import is_known


def fmi_units(unit: str | None) -> str:
    """FMI unit strings ("m/s", "kg/m3", "degC") in kegon's CF style ("m s-1", "kg m-3")."""
    if not unit:
        return "1"
    if "/" in unit:
        num, *dens = unit.split("/")
        parts = [num.strip()] if num.strip() not in ("", "1") else []
        for d in dens:
            for token in d.replace(".", " ").split():
                sym = token.rstrip("0123456789")
                power = int(token[len(sym):] or 1)
                parts.append(f"{sym}-{power}")
        unit = " ".join(parts) or "1"
    return unit if is_known(unit) else "1"


def _description(path: str):
    from fmpy import read_model_description
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"path: {path}: no such FMU file")
    try:
        return read_model_description(str(p))
    except Exception as exc:  # fmpy raises many kinds for a broken archive
        raise ScenarioError(f"path: {path}: not a readable FMU ({exc})") from None


def _unit(var) -> str:
    unit = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    return fmi_units(unit)


_REAL = ("Real", "Float64", "Float32")


def _variables(md, causality: str) -> list:
    return [v for v in md.modelVariables if v.causality == causality and v.type in _REAL and not v.dimensions]


class FMUComponent(Component):
    """A co-simulation FMU: its Real inputs and outputs are scalar ports."""

    kind = "*"
    impl = "fmu"

    class Parameters(Parameters):
        path: str = param(..., description="the .fmu file")
        parameters: dict[str, float] = Field(default_factory=dict,
                                             description="start values of the FMU's parameters, by name")
        max_step: float | None = param(None, units="s", gt=0, description="largest communication step")

    @classmethod
    def ports(cls, params) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
        md = _description(params.path)
        if md.coSimulation is None:
            raise ScenarioError(f"path: {params.path}: the FMU has no co-simulation interface")
        known = {v.name for v in md.modelVariables if v.causality in ("parameter", "input")}
        unknown = sorted(set(params.parameters) - known)
        if unknown:
            raise ScenarioError(f"params.parameters: {', '.join(unknown)} not in the FMU; its parameters: "
                                f"{', '.join(sorted(known)) or 'none'}")
        inputs = tuple(scalar(v.name, _unit(v), description=v.description or "", required=False)
                       for v in _variables(md, "input"))
        outputs = tuple(scalar(v.name, _unit(v), description=v.description or "", view="scalar")
                        for v in _variables(md, "output"))
        return inputs, outputs

    def setup(self, context):
        super().setup(context)
        from fmpy import extract
        md = _description(self.params.path)
        self.md = md
        self.fmi3 = md.fmiVersion.startswith("3")
        self.can_state = bool(md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate)
        self._dir = tempfile.mkdtemp(prefix="kegon-fmu-")
        extract(self.params.path, self._dir)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.out_names = [v.name for v in _variables(md, "output")]
        kwargs = dict(guid=md.guid, unzipDirectory=self._dir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=context.name)
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(**kwargs)  # fmpy passes md.guid as the FMI 3 instantiation token
            self.fmu.instantiate()
            self._set(self.params.parameters)
            self.fmu.enterInitializationMode(startTime=context.t_start)
        else:
            from fmpy.fmi2 import FMU2Slave
            self.fmu = FMU2Slave(**kwargs)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=context.t_start)
            self._set(self.params.parameters)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def _set(self, values: dict[str, Any]) -> None:
        if not values:
            return
        vrs = [self.vr[k] for k in values]
        vals = [float(v) for v in values.values()]
        (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)(vrs, vals)

    def set_inputs(self, values):
        super().set_inputs(values)
        self._set({k: float(v) for k, v in values.items()})

    def do_step(self, t, dt):
        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        except Exception as exc:
            raise SimulationError(f"{self.name}: the FMU {Path(self.params.path).name} failed in doStep at "
                                  f"t = {t:g} s (dt = {dt:g} s): {exc}") from exc

    def max_dt(self):
        return self.params.max_step

    def get_outputs(self):
        vrs = [self.vr[n] for n in self.out_names]
        vals = (self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal)(vrs) if vrs else []
        return {n: readonly(np.float64(v)) for n, v in zip(self.out_names, vals)}

    def get_state(self):
        if not self.can_state:
            raise StateUnavailable(f"{self.name}: the FMU {Path(self.params.path).name} cannot save its state "
                                   f"(canGetAndSetFMUstate/canSerializeFMUstate are false): implicit coupling and "
                                   f"checkpoints need it; use gauss-seidel or jacobi and output.checkpoint: false")
        if self.fmi3:
            s = self.fmu.getFMUState()
            data = self.fmu.serializeFMUState(s)
            self.fmu.freeFMUState(s)
        else:
            s = self.fmu.getFMUstate()
            data = self.fmu.serializeFMUstate(s)
            self.fmu.freeFMUstate(s)
        return {"fmu": bytes(data)}

    def set_state(self, state):
        if not self.can_state:
            self.get_state()  # raises the explanation
        if self.fmi3:
            s = self.fmu.deserializeFMUState(state["fmu"])
            self.fmu.setFMUState(s)
            self.fmu.freeFMUState(s)
        else:
            s = self.fmu.deSerializeFMUstate(state["fmu"])
            self.fmu.setFMUstate(s)
            self.fmu.freeFMUstate(s)

    def terminate(self):
        fmu = getattr(self, "fmu", None)
        if fmu is not None:
            try:
                fmu.terminate()
                fmu.freeInstance()
            finally:
                self.fmu = None
                shutil.rmtree(self._dir, ignore_errors=True)
