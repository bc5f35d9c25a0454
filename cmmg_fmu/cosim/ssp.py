"""Export FMUs and their connections as an SSP 1.0 package (System Structure and Parameterization).

An ``.ssp`` is a zip with ``SystemStructure.ssd`` (components, connectors, connections, units),
the FMUs under ``resources/`` and each component's parameter values in
``resources/<component>.ssv``, bound on that Component with the FMU's own variable names
(``external_outlet`` in ``bladder.ssv``; SSP 1.0, section on ParameterBinding). That is where
libcosim reads bindings (it ignores system-level ones silently) and where the SSP examples put
them. ``bladder_urethra_system`` describes the issue-5 system: the bladder's
pressure drives a urethra FMU whose flow is the bladder's outflow. Every name is an argument,
so any urethra FMU with a pressure input and a flow output can be plugged in.

fmpy 0.3.32 reads such a package (``fmpy.ssp.ssd.read_ssd``, validated against the SSP 1.0
schema) but its ``simulate_ssp`` ignores parameter bindings; ``fmpy_parameter_set`` gives
them to it (docs/ssp.md). fmu-manipulation-toolbox's FMU Container ignores them at any level
(docs/engines.md).
"""

from __future__ import annotations

import datetime
import math
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from .. import __version__

SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: The Open Simulation Platform's annotation of a fixed step, which libcosim reads from
#: ``DefaultExperiment`` (SSP 1.0 has no step size field)
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_MIME = "application/x-fmu-sharedlibrary"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

ET.register_namespace("ssc", SSC)
ET.register_namespace("ssd", SSD)
ET.register_namespace("ssv", SSV)
ET.register_namespace("osp", OSP)

Value = bool | int | float


class SSPExportError(ValueError):
    """The system cannot be exported; the message names the component and variable."""


@dataclass(frozen=True)
class Component:
    """One FMU in the system, its parameter values and the variables it exposes."""

    name: str
    fmu: Path
    parameters: Mapping[str, Value] = field(default_factory=dict)
    #: variables shown as connectors besides the connected ones (e.g. outputs to record)
    expose: Sequence[str] = ()


@dataclass(frozen=True)
class Connection:
    """Output ``start`` = (component, variable) drives input ``end``."""

    start: tuple[str, str]
    end: tuple[str, str]


@dataclass(frozen=True)
class OutletNames:
    """Variable names of the bladder-urethra coupling (defaults: our FMUs)."""

    bladder_pressure: str = "P"  # bladder output [Pa]
    bladder_outflow: str = "Q_out"  # bladder input [m3/s]
    bladder_switch: str = "external_outlet"  # bladder Boolean parameter
    urethra_pressure: str = "P"  # urethra input [Pa]
    urethra_flow: str = "Q"  # urethra output [m3/s]


def bladder_urethra_system(
    bladder_fmu: Path | str,
    urethra_fmu: Path | str,
    urethra_parameters: Mapping[str, Value] | None = None,
    names: OutletNames = OutletNames(),
    bladder_parameters: Mapping[str, Value] | None = None,
    bladder_expose: Sequence[str] = (),
) -> tuple[list[Component], list[Connection]]:
    """The bladder with its outflow taken from a urethra FMU driven by the bladder pressure.

    The bladder's switch parameter is set true; ``bladder_parameters`` add to it.
    """
    bladder = Component(
        "bladder",
        Path(bladder_fmu),
        {names.bladder_switch: True, **(bladder_parameters or {})},
        tuple(bladder_expose),
    )
    urethra = Component("urethra", Path(urethra_fmu), dict(urethra_parameters or {}))
    connections = [
        Connection(("bladder", names.bladder_pressure), ("urethra", names.urethra_pressure)),
        Connection(("urethra", names.urethra_flow), ("bladder", names.bladder_outflow)),
    ]
    return [bladder, urethra], connections


@dataclass(frozen=True)
class Experiment:
    """The package's DefaultExperiment: start and stop time [s] and the fixed step [s]
    (``None``: no step annotation)."""

    start_time: float
    stop_time: float
    step_size: float | None = None


@dataclass
class _Fmu:
    """What the export needs from one FMU's modelDescription."""

    variables: dict  # name -> fmpy ScalarVariable
    units: dict  # name -> fmpy Unit
    experiment: object = None  # fmpy DefaultExperiment or None

    @classmethod
    def read(cls, component: Component) -> _Fmu:
        if not component.fmu.is_file():
            raise SSPExportError(f"component {component.name}: FMU {component.fmu} not found")
        try:
            md = read_model_description(str(component.fmu), validate=False)
        except Exception as err:  # fmpy raises bare Exceptions for unreadable FMUs
            raise SSPExportError(
                f"component {component.name}: {component.fmu} is not a readable FMU: {err}"
            ) from err
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise SSPExportError(
                f"component {component.name}: {component.fmu} is not an FMI 2.0 co-simulation "
                f"FMU (fmiVersion {md.fmiVersion})"
            )
        return cls(
            {v.name: v for v in md.modelVariables},
            {u.name: u for u in md.unitDefinitions},
            md.defaultExperiment,
        )

    def variable(self, component: str, name: str):
        if name not in self.variables:
            raise SSPExportError(f"component {component}: its FMU has no variable {name!r}")
        return self.variables[name]


def _check_components(components: Sequence[Component]) -> dict[str, _Fmu]:
    fmus: dict[str, _Fmu] = {}
    sources: dict[str, Path] = {}
    for c in components:
        if not c.name or "." in c.name or c.name in fmus:
            raise SSPExportError(f"component name {c.name!r} is empty, has a dot or is repeated")
        earlier = sources.setdefault(c.fmu.name, c.fmu.resolve())
        if earlier != c.fmu.resolve():
            raise SSPExportError(
                f"component {c.name}: two different FMUs are named {c.fmu.name} "
                f"({earlier} and {c.fmu}); rename one"
            )
        fmus[c.name] = _Fmu.read(c)
    return fmus


def _connector_kinds(
    components: Sequence[Component], connections: Sequence[Connection], fmus: dict[str, _Fmu]
) -> dict[str, dict[str, str]]:
    """Component -> connector name -> kind, after checking each connection's causalities."""
    kinds: dict[str, dict[str, str]] = {c.name: {} for c in components}
    for connection in connections:
        for (component, name), wanted in ((connection.start, "output"), (connection.end, "input")):
            if component not in fmus:
                raise SSPExportError(f"connection {connection}: no component {component!r}")
            causality = fmus[component].variable(component, name).causality
            if causality != wanted:
                raise SSPExportError(
                    f"connection {connection}: {component}.{name} is an {causality}, "
                    f"not an {wanted}"
                )
            kinds[component][name] = wanted
    for c in components:
        for name in c.expose:
            causality = fmus[c.name].variable(c.name, name).causality
            if causality not in _KINDS:
                raise SSPExportError(
                    f"component {c.name}: {name} is a {causality} variable; only inputs, "
                    "outputs and parameters can be connectors"
                )
            kinds[c.name].setdefault(name, causality)
    return kinds


#: FMI 2.0 causalities that are SSP connector kinds of the same name (SSP 1.0: they must match)
_KINDS = ("input", "output", "parameter", "calculatedParameter")


def _typed(component: str, variable, value: Value) -> tuple[str, str]:
    """The SSP type element name and XML literal of a parameter value."""
    where = f"parameter {component}.{variable.name} = {value!r}"
    if variable.causality not in ("parameter", "input"):
        raise SSPExportError(f"{where}: a {variable.causality} has no value to set")
    if variable.type == "Boolean":
        if not isinstance(value, bool):
            raise SSPExportError(f"{where}: the variable is Boolean, give true or false")
        return "Boolean", "true" if value else "false"
    if variable.type == "Integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise SSPExportError(f"{where}: the variable is an Integer")
        return "Integer", str(value)
    if variable.type != "Real":
        raise SSPExportError(f"{where}: {variable.type} parameters are not exported")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SSPExportError(f"{where}: the variable is Real, give a finite number")
    return "Real", repr(float(value))


def _type_element(parent: ET.Element, namespace: str, kind: str, value=None, unit=None) -> None:
    element = ET.SubElement(parent, f"{{{namespace}}}{kind}")
    if value is not None:
        element.set("value", value)
    if unit:
        element.set("unit", unit)


def _units_element(parent: ET.Element, tag: str, units: dict) -> None:
    if not units:
        return
    holder = ET.SubElement(parent, tag)
    for name in sorted(units):
        unit = ET.SubElement(holder, f"{{{SSC}}}Unit", name=name)
        base = units[name].baseUnit
        attributes = {k: str(getattr(base, k)) for k in _BASE_UNITS if base and getattr(base, k)}
        if base and base.factor != 1.0:
            attributes["factor"] = repr(base.factor)
        if base and base.offset != 0.0:
            attributes["offset"] = repr(base.offset)
        ET.SubElement(unit, f"{{{SSC}}}BaseUnit", attributes)


def _unit_of(fmu: _Fmu, variable, used: dict) -> str | None:
    """The variable's unit, recorded in ``used`` if the FMU defines it."""
    unit = getattr(variable, "unit", None) or getattr(variable.declaredType, "unit", None)
    if unit and unit in fmu.units:
        used[unit] = fmu.units[unit]
        return unit
    return None


def _tag(namespace: str, name: str) -> str:
    return f"{{{namespace}}}{name}"


def _connector(holder: ET.Element, name: str, kind: str, fmu: _Fmu, variable, units: dict):
    connector = ET.SubElement(holder, _tag(SSD, "Connector"), name=name, kind=kind)
    _type_element(connector, SSC, variable.type, unit=_unit_of(fmu, variable, units))


def _system_inputs(system, inputs, fmus, kinds, units) -> None:
    """The system's input connectors, each driving one component input."""
    if not inputs:
        return
    holder = ET.SubElement(system, _tag(SSD, "Connectors"))
    for outer, (component, name) in inputs.items():
        if component not in fmus:
            raise SSPExportError(f"system input {outer}: no component {component!r}")
        variable = fmus[component].variable(component, name)
        if variable.causality != "input":
            raise SSPExportError(f"system input {outer}: {component}.{name} is not an input")
        kinds[component][name] = "input"
        _connector(holder, outer, "input", fmus[component], variable, units)


def parameters_resource(component: str) -> str:
    """The SSV file in the package that holds the parameter values of ``component``."""
    return f"resources/{component}.ssv"


def _components(system, components, fmus, kinds, units) -> None:
    elements = ET.SubElement(system, _tag(SSD, "Elements"))
    for c in components:
        element = ET.SubElement(
            elements, _tag(SSD, "Component"), name=c.name, type=FMU_MIME, source=_source(c)
        )
        if kinds[c.name]:
            holder = ET.SubElement(element, _tag(SSD, "Connectors"))
            for name, kind in kinds[c.name].items():
                _connector(holder, name, kind, fmus[c.name], fmus[c.name].variables[name], units)
        if c.parameters:  # after Connectors (and ElementGeometry), as the schema orders them
            bindings = ET.SubElement(element, _tag(SSD, "ParameterBindings"))
            ET.SubElement(
                bindings, _tag(SSD, "ParameterBinding"), source=parameters_resource(c.name)
            )


def _connections(system, connections, inputs) -> None:
    links = [
        {"startConnector": outer, "endElement": c, "endConnector": n}
        for outer, (c, n) in inputs.items()
    ]
    links += [
        {
            "startElement": link.start[0],
            "startConnector": link.start[1],
            "endElement": link.end[0],
            "endConnector": link.end[1],
        }
        for link in connections
    ]
    if links:  # the schema wants at least one Connection in Connections
        holder = ET.SubElement(system, _tag(SSD, "Connections"))
        for attributes in links:
            ET.SubElement(holder, _tag(SSD, "Connection"), attributes)


def _ssd(
    name: str,
    description: str,
    components: Sequence[Component],
    connections: Sequence[Connection],
    fmus: dict[str, _Fmu],
    system_inputs: Mapping[str, tuple[str, str]],
    experiment: Experiment,
) -> bytes:
    kinds = _connector_kinds(components, connections, fmus)
    units: dict = {}
    root = ET.Element(
        _tag(SSD, "SystemStructureDescription"),
        version="1.0",
        name=name,
        generationTool=f"cmmg-fmu {__version__} (cmmg_fmu.cosim.ssp)",
        generationDateAndTime=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    )
    # Children in the order of the SSP 1.0 schema.
    system = ET.SubElement(root, _tag(SSD, "System"), name=name, description=description)
    _system_inputs(system, system_inputs, fmus, kinds, units)
    _components(system, components, fmus, kinds, units)
    _connections(system, connections, system_inputs)
    _units_element(root, _tag(SSD, "Units"), units)
    _default_experiment(root, experiment)
    return _xml(root)


def _default_experiment(root: ET.Element, experiment: Experiment) -> None:
    """Start and stop time as SSP 1.0 attributes (OMSimulator and pyssp-standard need both),
    the step in the Open Simulation Platform's annotation, which libcosim runs with."""
    element = ET.SubElement(
        root,
        _tag(SSD, "DefaultExperiment"),
        startTime=repr(float(experiment.start_time)),
        stopTime=repr(float(experiment.stop_time)),
    )
    if experiment.step_size is None:
        return
    annotations = ET.SubElement(element, _tag(SSD, "Annotations"))
    annotation = ET.SubElement(annotations, _tag(SSC, "Annotation"), type=OSP_ANNOTATION)
    algorithm = ET.SubElement(annotation, _tag(OSP, "Algorithm"))
    ET.SubElement(
        algorithm,
        _tag(OSP, "FixedStepAlgorithm"),
        baseStepSize=repr(float(experiment.step_size)),
    )


def _ssv(c: Component, fmu: _Fmu) -> bytes:
    """The parameter set of one component, named as its FMU names the variables."""
    units: dict = {}
    root = ET.Element(f"{{{SSV}}}ParameterSet", version="1.0", name=c.name)
    parameters = ET.SubElement(root, f"{{{SSV}}}Parameters")
    for variable_name, value in c.parameters.items():
        variable = fmu.variable(c.name, variable_name)
        kind, literal = _typed(c.name, variable, value)
        parameter = ET.SubElement(parameters, f"{{{SSV}}}Parameter", name=variable_name)
        unit = _unit_of(fmu, variable, units) if kind == "Real" else None
        _type_element(parameter, SSV, kind, literal, unit)
    _units_element(root, f"{{{SSV}}}Units", units)
    return _xml(root)


def _source(component: Component) -> str:
    return f"resources/{component.fmu.name}"


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(
    out: Path | str,
    components: Sequence[Component],
    connections: Sequence[Connection],
    *,
    name: str = "BladderUrethra",
    description: str = "",
    system_inputs: Mapping[str, tuple[str, str]] | None = None,
    start_time: float | None = None,
    stop_time: float | None = None,
    step_size: float | None = None,
) -> Path:
    """Write the SSP package ``out``: SSD, FMUs and parameter values; returns its path.

    ``system_inputs`` maps an input connector of the system to the (component, input) it
    drives. ``start_time``, ``stop_time`` and ``step_size`` [s] go into the DefaultExperiment;
    each one not given is the first component's FMU's default experiment value (the step
    size is left out if that FMU has none). Raises SSPExportError for a missing FMU or
    variable, a connection whose ends are not an output and an input, a parameter value of
    the wrong type, or times that are no experiment.
    """
    out = Path(out)
    fmus = _check_components(components)
    experiment = _experiment(components, fmus, start_time, stop_time, step_size)
    ssd = _ssd(
        name, description, components, connections, fmus, dict(system_inputs or {}), experiment
    )
    ssvs = {parameters_resource(c.name): _ssv(c, fmus[c.name]) for c in components if c.parameters}
    _check_arguments(components, fmus)  # after the types: then the ranges
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    try:
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as package:
            package.writestr("SystemStructure.ssd", ssd)
            for resource, ssv in ssvs.items():
                package.writestr(resource, ssv)
            for source, fmu in sorted({_source(c): c.fmu for c in components}.items()):
                package.write(fmu, source)
        partial.replace(out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return out


def _experiment(
    components: Sequence[Component],
    fmus: dict[str, _Fmu],
    start_time: float | None,
    stop_time: float | None,
    step_size: float | None,
) -> Experiment:
    """The given times, the others from the first component's FMU; refuses a start that
    is no finite time >= 0, a stop that is not after it, a step that is no time > 0."""
    first = fmus[components[0].name].experiment if components else None

    def given_or_fmu(value, attribute):
        if value is not None or first is None or getattr(first, attribute) is None:
            return value
        return float(getattr(first, attribute))

    start = given_or_fmu(start_time, "startTime")
    stop = given_or_fmu(stop_time, "stopTime")
    step = given_or_fmu(step_size, "stepSize")
    start = 0.0 if start is None else start
    if stop is None:
        raise SSPExportError(
            "no stop time: give one, or put first a component whose FMU has a default stop time"
        )
    if not (_is_time(start) and start >= 0.0):
        raise SSPExportError(f"start time {start!r} must be a finite number of seconds >= 0")
    if not (_is_time(stop) and stop > start):
        raise SSPExportError(
            f"stop time {stop!r} must be a finite number of seconds > the start time {start!r}"
        )
    if step is not None and not (_is_time(step) and step > 0.0):
        raise SSPExportError(f"step size {step!r} must be a finite number of seconds > 0")
    return Experiment(float(start), float(stop), None if step is None else float(step))


def _is_time(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_arguments(components: Sequence[Component], fmus: dict[str, _Fmu]) -> None:
    """Refuse what the package would carry but no importer could run: a Real parameter
    outside its FMU's min/max, and for the bladder the values its own initialisation would
    refuse (``parameters.checks``, one code path)."""
    from ..parameters import get as get_parameter_set
    from ..parameters.checks import ParameterError, check_parameters

    for c in components:
        for name, value in c.parameters.items():
            variable = fmus[c.name].variable(c.name, name)
            if variable.type != "Real" or isinstance(value, bool):
                continue
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise SSPExportError(f"{c.name}.{name} = {value!r}: give a finite number")
            for bound, inside in ((variable.min, value >= _float(variable.min)),
                                  (variable.max, value <= _float(variable.max))):  # fmt: skip
                if bound is not None and not inside:
                    raise SSPExportError(
                        f"{c.name}.{name} = {value!r} is outside its FMU's range "
                        f"[{variable.min}, {variable.max}]"
                    )
        if {"t_next_event", "lambda_Rm"} <= set(fmus[c.name].variables):  # the bladder
            sham = get_parameter_set("sham").values()
            try:
                check_parameters(sham | {k: v for k, v in c.parameters.items() if k in sham})
            except ParameterError as err:
                raise SSPExportError(f"{c.name}: {err}") from None


def _float(text) -> float:
    return -math.inf if text is None else float(text)


def parameter_start_values(fmu: Path | str) -> dict[str, Value]:
    """The start values of an FMU's parameters, by name (to write them all into the SSP)."""
    md = read_model_description(str(fmu), validate=False)
    return {
        v.name: _parse(v.type, v.start)
        for v in md.modelVariables
        if v.causality == "parameter" and v.start is not None and v.type in _TYPES
    }


def fmpy_parameter_set(ssp: Path | str):
    """The package's parameter bindings as an ``fmpy.ssp.ssd.ParameterSet`` for simulate_ssp.

    fmpy's ``simulate_ssp`` applies only a ``parameter_set`` argument, never the bindings it
    reads, and sets a Boolean from ``value != 0.0``, which is true for the literal "false";
    here values are converted to bool, int and float. Bindings on a Component (ours) get the
    component's name as prefix, ``bladder.external_outlet``, the hierarchical name
    simulate_ssp matches; system-level bindings (older packages) keep their names.
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    merged = ParameterSet(name=ssd.name)
    owners = [("", ssd.system)] + [(f"{e.name}.", e) for e in ssd.system.elements]
    for path, owner in owners:
        for binding in owner.parameterBindings:
            strip = f"{binding.prefix}" if binding.prefix else ""
            for parameter_set in binding.parameterValues:
                for p in parameter_set.parameters:
                    name = p.name[len(strip) :] if strip and p.name.startswith(strip) else p.name
                    merged.parameters.append(
                        Parameter(name=path + name, type=p.type, value=_parse(p.type, p.value))
                    )
    return merged


_TYPES = ("Real", "Integer", "Boolean")


def _parse(kind: str, literal: str) -> Value:
    if kind == "Boolean":
        return literal in ("true", "1")
    if kind == "Integer":
        return int(literal)
    return float(literal)
