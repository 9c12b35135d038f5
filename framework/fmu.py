"""FMUs as components: ``impl: fmu`` with ``path:`` wraps an FMI 2.0 or 3.0 co-simulation FMU (fmpy).

The FMU's scalar inputs and outputs become scalar ports with the units of its modelDescription: Real
(Float64/Float32) as float64, Integer (and FMI 3 IntN/UIntN, Enumeration) as integers, Boolean as int8
(0 or 1; netCDF has no boolean type). Strings, binaries, clocks and array variables are left out, and
the run's notes say which. Parameters are set through ``params.parameters``.

Safety and lifetime: the ``modelIdentifier`` must be a plain file name (kegon loads only a library
inside the FMU's ``binaries/`` folder); the working directory is restored after fmpy loads the library
(fmpy changes it, and leaves it changed when loading fails); the extraction directory is removed on
every exit path (``terminate`` is called however a run ends, and by a failed setup itself).

An FMU that ends the simulation itself (doStep status discard; FMI 3 ``terminateSimulation``) ends the
run cleanly, as fmpy's ``simulate_fmu`` does, with a note in the summary. Rollback (implicit coupling,
checkpoints) uses the FMU's get/set state and serialisation where the FMU declares them
(``canGetAndSetFMUstate`` and ``canSerializeFMUstate``), and is refused with a clear error otherwise.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from .core import (
    Component,
    EndOfSimulation,
    Port,
    ScenarioError,
    SimulationError,
    StateUnavailable,
    param,
    readonly,
    scalar,
)
from .core import Parameters as BaseParameters  # the nested class Parameters below shadows the name
from .units import is_known

_PLAIN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_DISCARD, _ERROR, _FATAL = 2, 3, 4
_FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated

# FMI type -> (port dtype, fmpy getter/setter suffix, Python type of a value)
_FMI2 = {
    "Real": ("float64", "Real", float),
    "Integer": ("int32", "Integer", int),
    "Enumeration": ("int32", "Integer", int),
    "Boolean": ("int8", "Boolean", bool),
}
_FMI3 = {
    "Float64": ("float64", "Float64", float),
    "Float32": ("float64", "Float32", float),
    "Enumeration": ("int64", "Int64", int),
    "Boolean": ("int8", "Boolean", bool),
    **{f"{u}Int{n}": (f"{u.lower()}int{n}", f"{u}Int{n}", int) for u in ("", "U") for n in (8, 16, 32, 64)},
}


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
                power = int(token[len(sym) :] or 1)
                parts.append(f"{sym}-{power}")
        unit = " ".join(parts) or "1"
    return unit if is_known(unit) else "1"


def _description(path: str):
    from fmpy import read_model_description

    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"path: {path}: no such FMU file")
    try:
        md = read_model_description(str(p))
    except Exception as exc:  # fmpy raises many kinds for a broken archive
        raise ScenarioError(f"path: {path}: not a readable FMU ({exc})") from None
    if md.coSimulation is None:
        raise ScenarioError(f"path: {path}: the FMU has no co-simulation interface")
    ident = md.coSimulation.modelIdentifier
    if not isinstance(ident, str) or not _PLAIN.match(ident) or ".." in ident:
        raise ScenarioError(
            f"path: {path}: the FMU's modelIdentifier {ident!r} is not a plain file name; "
            f"kegon loads only a library inside the FMU's binaries/ folder"
        )
    return md


def _unit(var) -> str:
    unit = getattr(var, "unit", None) or (var.declaredType.unit if getattr(var, "declaredType", None) else None)
    return fmi_units(unit)


def _types(md) -> dict:
    return _FMI3 if md.fmiVersion.startswith("3") else _FMI2


def _variables(md, causality: str) -> list:
    types = _types(md)
    return [v for v in md.modelVariables if v.causality == causality and v.type in types and not v.dimensions]


def _left_out(md) -> list[str]:
    types = _types(md)
    return [
        f"{v.name} ({v.type}{' array' if v.dimensions else ''} {v.causality})"
        for v in md.modelVariables
        if v.causality in ("input", "output") and (v.type not in types or v.dimensions)
    ]


def _port(md, var, **kw) -> Port:
    dtype = _types(md)[var.type][0]
    what = " (FMI Boolean: 0 or 1)" if var.type == "Boolean" else ""
    return scalar(
        var.name,
        _unit(var) if dtype.startswith("float") else "1",
        dtype=dtype,
        description=(var.description or "") + what,
        **kw,
    )


class FMUComponent(Component):
    """A co-simulation FMU: its numeric scalar inputs and outputs are scalar ports."""

    kind = "*"
    impl = "fmu"

    class Parameters(BaseParameters):
        path: str = param(..., description="the .fmu file")
        parameters: dict[str, float] = Field(
            default_factory=dict, description="start values of the FMU's parameters, by name"
        )
        max_step: float | None = param(None, units="s", gt=0, description="largest communication step")

    params: Parameters  # an instance of the nested class above (Component types it as the base)

    @classmethod
    def ports(cls, params) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
        md = _description(params.path)
        types = _types(md)
        known = {
            v.name
            for v in md.modelVariables
            if v.causality in ("parameter", "input") and v.type in types and not v.dimensions
        }
        unknown = sorted(set(params.parameters) - known)
        if unknown:
            raise ScenarioError(
                f"params.parameters: {', '.join(unknown)} not in the FMU; its parameters: "
                f"{', '.join(sorted(known)) or 'none'}"
            )
        inputs = tuple(_port(md, v, required=False) for v in _variables(md, "input"))
        outputs = tuple(_port(md, v, view="scalar") for v in _variables(md, "output"))
        return inputs, outputs

    @classmethod
    def port_notes(cls, params) -> list[str]:
        left = _left_out(_description(params.path))
        return [f"FMU variables left out (ports carry numbers only): {', '.join(left)}"] if left else []

    def setup(self, context):
        super().setup(context)
        md = _description(self.params.path)
        self.md = md
        self.fmi3 = md.fmiVersion.startswith("3")
        self.can_state = bool(md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate)
        types = _types(md)
        self.vars = {
            v.name: (v.valueReference, types[v.type]) for v in md.modelVariables if v.type in types and not v.dimensions
        }
        self.out_names = [v.name for v in _variables(md, "output")]
        self.status = 0  # the worst status an FMI call returned
        self.file = Path(self.params.path).name
        self._dir = tempfile.mkdtemp(prefix="kegon-fmu-")
        cwd = os.getcwd()
        try:
            from fmpy import extract

            extract(self.params.path, self._dir)
            self._instantiate(context)
        except Exception as exc:
            self.terminate()
            raise SimulationError(f"{self.name}: the FMU {self.file} cannot be loaded: {exc}") from None
        finally:
            os.chdir(cwd)

    def _instantiate(self, context) -> None:
        md = self.md
        kwargs = dict(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=context.name,
        )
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
        by_kind: dict[str, tuple[list, list, type]] = {}
        for name, value in values.items():
            vr, (_, kind, py) = self.vars[name]
            refs, vals, _ = by_kind.setdefault(kind, ([], [], py))
            refs.append(vr)
            vals.append(py(value))
        for kind, (refs, vals, _) in by_kind.items():
            getattr(self.fmu, f"set{kind}")(refs, vals)

    def set_inputs(self, values):
        super().set_inputs(values)
        self._set({k: np.asarray(v).item() for k, v in values.items()})

    def do_step(self, t, dt):
        from fmpy.fmi1 import FMICallException

        try:
            result = self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        except FMICallException as exc:
            status = getattr(exc, "status", None)
            if status == _DISCARD:
                raise EndOfSimulation(
                    f"the FMU {self.file} returned discard from doStep"
                    f"{self._terminated()}; the run ends here, as in fmpy"
                ) from None
            self.status = max(self.status, status or _FATAL)
            raise SimulationError(
                f"{self.name}: the FMU {self.file} failed in doStep at t = {t:g} s (dt = {dt:g} s): {exc}"
            ) from exc
        except Exception as exc:
            raise SimulationError(
                f"{self.name}: the FMU {self.file} failed in doStep at t = {t:g} s (dt = {dt:g} s): {exc}"
            ) from exc
        if self.fmi3 and result[1]:  # terminateSimulation
            raise EndOfSimulation(f"the FMU {self.file} asked to terminate the simulation")

    def _terminated(self) -> str:
        if self.fmi3:
            return ""
        try:
            return (
                " (it reports fmi2Terminated)"
                if self.fmu.getBooleanStatus(_FMI2_TERMINATED)
                else " (it did not say it terminated: a shorter time.window may let it go on)"
            )
        except Exception:  # fmi2GetBooleanStatus is optional
            return ""

    def max_dt(self):
        return self.params.max_step

    def get_outputs(self, names=None):
        out = {}
        by_kind: dict[str, list[str]] = {}
        for name in self.out_names if names is None else [n for n in self.out_names if n in names]:
            by_kind.setdefault(self.vars[name][1][1], []).append(name)
        for kind, of_kind in by_kind.items():
            values = getattr(self.fmu, f"get{kind}")([self.vars[n][0] for n in of_kind])
            for n, v in zip(of_kind, values):
                out[n] = readonly(np.asarray(v, dtype=self.vars[n][1][0]))
        return out

    def get_state(self):
        if not self.can_state:
            raise StateUnavailable(
                f"{self.name}: the FMU {self.file} cannot save its state "
                f"(canGetAndSetFMUstate/canSerializeFMUstate are false): implicit coupling and "
                f"checkpoints need it; use gauss-seidel or jacobi and output.checkpoint: false"
            )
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
        """End the instance (as far as its status allows) and remove the extraction directory."""
        fmu, self.fmu = getattr(self, "fmu", None), None
        try:
            status = getattr(self, "status", 0)
            if fmu is not None and status < _FATAL:  # after fatal no FMI call is allowed
                try:
                    if status < _ERROR:
                        fmu.terminate()
                finally:
                    fmu.freeInstance()
        finally:
            folder, self._dir = getattr(self, "_dir", None), None
            if folder:
                shutil.rmtree(folder, ignore_errors=True)
