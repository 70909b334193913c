"""The `dependencies` of ModelStructure (Outputs and InitialUnknowns) against what the FMUs
compute: perturb one known at a time, without a step, and watch which outputs change.

* In initialisation mode the knowns are the inputs and the parameters: every output that
  changes must be listed among the perturbed known's InitialUnknowns dependents.
* After initialisation and a step, the knowns are the inputs: every output that changes when
  an input changes must list it in Outputs. An output declared state-only (`dependencies=""`)
  must not change at all.
* The declared feed-through is also the real one where the model makes every term visible
  (field.fmu's gaussian field away from the centres, the flock's energy off the lattice): each
  declared input changes its output there, so the lists are not merely conservative.

An importer reads a missing list as "depends on every known"; OMSimulator then solves a loop
through every connection at initialisation (issue 13).
"""

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import export, registry

N = 2


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """Two-agent exports: the default (quadratic field) and a gaussian field."""
    base = tmp_path_factory.mktemp("deps")
    return {
        "quadratic": export(base / "q", "--agents", str(N)),
        "gaussian": export(base / "g", "--agents", str(N), "--field", "gaussian", "--sources", "2"),
    }


class Probe:
    """One FMU, a fresh instance per experiment, with its variables by name."""

    def __init__(self, path):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.inputs = [v for v in self.md.modelVariables if v.causality == "input"]
        self.parameters = [v for v in self.md.modelVariables
                           if v.causality == "parameter" and v.type != "String"]
        # Declared dependents: known name -> the outputs listing it.
        self.step_deps = {u.variable.name: {d.name for d in u.dependencies} for u in self.md.outputs}
        self.init_deps = {u.variable.name: {d.name for d in u.dependencies} for u in self.md.initialUnknowns}
        assert all(u.dependencies is not None for u in self.md.outputs + self.md.initialUnknowns)

    def instance(self, starts=()):
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="probe")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for name, value in starts:
            self.set(s, self.vars[name], value)
        return s

    @staticmethod
    def get(s, v):
        if v.type == "Real":
            return s.getReal([v.valueReference])[0]
        return s.getInteger([v.valueReference])[0]

    @staticmethod
    def set(s, v, value):
        if v.type == "Real":
            s.setReal([v.valueReference], [value])
        elif v.type == "Boolean":
            s.setBoolean([v.valueReference], [value])
        else:
            s.setInteger([v.valueReference], [value])

    def read(self, s):
        return {v.name: self.get(s, v) for v in self.outputs}

    @staticmethod
    def perturbed(v, value):
        """Values to try: 1 % up, else down, for Reals (0.0123 from 0), another item for
        enumerations, +-1 for Integers."""
        if v.type == "Real":
            d = 0.01 * abs(value) if value != 0.0 else 0.0123
            return [value + d, value - d]
        if v.type == "Boolean":
            return [not value]
        if v.type == "Enumeration":
            items = len(v.declaredType.items)
            return [i for i in range(1, items + 1) if i != value]
        return [value + 1, value - 1]

    def changes(self, s, known, base, value):
        """The outputs that change when `known` is set to `value` (None: the FMU refuses the
        value, e.g. out of the parameter's range); restores the known's value after."""
        old = self.get_known(s, known)
        try:
            self.set(s, known, value)
            after = self.read(s)
        except Exception:
            return None
        changed = {n for n, x in after.items() if not same(x, base[n])}
        self.set(s, known, old)
        restored = self.read(s)
        assert all(same(restored[n], base[n]) for n in base), known.name
        return changed

    def get_known(self, s, v):
        if v.type == "Real":
            return s.getReal([v.valueReference])[0]
        if v.type == "Boolean":
            return s.getBoolean([v.valueReference])[0]
        return s.getInteger([v.valueReference])[0]


def same(a, b):
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def observe_initial(probe, starts=()):
    """known -> outputs that change with it in initialisation mode (a fresh instance per
    try: a refused value leaves an instance in the error state)."""
    seen, refused = {}, []
    for known in probe.inputs + probe.parameters:
        s = probe.instance(starts)
        tries = probe.perturbed(known, probe.get_known(s, known))
        s.freeInstance()
        for value in tries:
            s = probe.instance(starts)
            changed = probe.changes(s, known, probe.read(s), value)
            s.freeInstance()  # fmi2Terminate is not allowed in initialisation mode
            if changed is not None:
                seen[known.name] = changed
                break
        else:
            refused.append(known.name)
    return seen, refused


def observe_step(probe, starts=(), inputs=()):
    """input -> outputs that change with it after initialisation and one step."""
    s = probe.instance(starts)
    s.exitInitializationMode()
    for name, value in inputs:
        probe.set(s, probe.vars[name], value)
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    base = probe.read(s)
    seen = {}
    for known in probe.inputs:
        changed = probe.changes(s, known, base, probe.perturbed(known, probe.get_known(s, known))[0])
        assert changed is not None, known.name
        seen[known.name] = changed
    s.terminate()
    s.freeInstance()
    return seen


def check_declared(probe, seen, declared, mode):
    """Every output that changed lists the known in `declared` (output -> known names)."""
    missing = [(k, o) for k, outs in seen.items() for o in outs if k not in declared[o]]
    assert not missing, f"{mode}: outputs that change with a known they do not list: {missing[:10]}"
    return sum(len(o) for o in seen.values())


def dependents(declared, known):
    return {o for o, ks in declared.items() if known in ks}


@pytest.mark.parametrize("kind", ["quadratic", "gaussian"])
def test_field_dependencies(exports, kind):
    probe = Probe(exports[kind] / "field.fmu")
    # Query points away from the sources and the centres, and (the planar field is flat in D)
    # sources of finite width along D, so that every term shows.
    starts = [(f"agent[{i}].x[{k}]", 0.3 * i + 0.7 * k - 2.1) for i in range(1, N + 1) for k in range(1, 4)]
    if kind == "gaussian":
        starts += [(f"source[{j}].width[3]", 0.05) for j in (1, 2)]
    seen, refused = observe_initial(probe, starts)
    n = check_declared(probe, seen, probe.init_deps, "initialisation")
    assert n > 0 and not refused, refused
    step = observe_step(probe, starts)
    check_declared(probe, step, probe.step_deps, "step")
    if kind == "gaussian":
        # The declared feed-through is the real one: agent i's F, gradient and Hessian all
        # change with each of its own coordinates, and with nothing else.
        for known, outs in step.items():
            assert outs == dependents(probe.step_deps, known), known
    print(f"field.fmu ({kind}): {n} output changes at initialisation, all declared")


@pytest.mark.parametrize("coupling", ["reference", "measured"])
def test_flock_dependencies(exports, coupling):
    probe = Probe(exports["quadratic"] / "flock.fmu")
    items = [i.name for i in probe.vars["coupling"].declaredType.items]
    starts = [("coupling", items.index(coupling) + 1)]
    seen, refused = observe_initial(probe, starts)
    n = check_declared(probe, seen, probe.init_deps, "initialisation")
    assert not refused, refused
    # Agent i's references at initialisation are its own q0, p0.
    for i in range(1, N + 1):
        for k in range(1, 4):
            assert seen[f"agent[{i}].q0[{k}]"] >= {f"agent[{i}].q_ref[{k}]"}
            assert f"agent[{3 - i}].q_ref[{k}]" not in seen[f"agent[{i}].q0[{k}]"]
    # Off the lattice (x != q), with a field that has a gradient and a Hessian, so that the
    # energy's carried field term shows every input it reads.
    inputs = []
    for i in range(1, N + 1):
        for k in range(1, 4):
            inputs += [(f"agent[{i}].x[{k}]", 7.0 * (i - 1) * (k == 1) + 0.4 * k),
                       (f"agent[{i}].grad[{k}]", 0.2 * k - 0.1 * i)]
        inputs += [(f"agent[{i}].hess[{k}]", 0.5 + 0.1 * k) for k in range(1, 7)]
        inputs += [(f"agent[{i}].F", 1.5 * i)]
    step = observe_step(probe, starts, inputs)
    check_declared(probe, step, probe.step_deps, "step")
    energy = {k for k, outs in step.items() if "energy" in outs}
    declared = {k for k in probe.step_deps["energy"]}
    if coupling == "reference":  # F carried to q with x, the gradient and the Hessian
        assert energy == declared, sorted(declared - energy)
    else:  # measured: the held F only
        assert energy == {f"agent[{i}].F" for i in range(1, N + 1)}
    state_only = [o for o, ks in probe.step_deps.items() if not ks]
    assert set(state_only) >= {"lambda2", "links", "min_distance"} | {
        f"agent[{i}].q_ref[{k}]" for i in range(1, N + 1) for k in range(1, 4)}
    print(f"flock.fmu (coupling {coupling}): {n} output changes at initialisation, all declared")


def test_auv_dependencies(exports):
    probe = Probe(exports["quadratic"] / "auv.fmu")
    seen, refused = observe_initial(probe)
    n = check_declared(probe, seen, probe.init_deps, "initialisation")
    assert not refused, refused
    # No output reads an input at initialisation, and x0 shows through.
    assert all(not seen[v.name] for v in probe.inputs)
    assert seen["x0[1]"] >= {"x[1]"}
    inputs = [("q_ref[1]", 0.5), ("p_ref[2]", 0.1), ("current[1]", 0.05)]
    step = observe_step(probe, (), inputs)
    check_declared(probe, step, probe.step_deps, "step")
    assert all(not ks for ks in probe.step_deps.values())
    print(f"auv.fmu: {n} output changes at initialisation, all declared")


@pytest.mark.parametrize("kind", ["quadratic", "gaussian"])
def test_fmpy_still_validates(exports, kind):
    for name in registry():
        assert validate_fmu(str(exports[kind] / f"{name}.fmu")) == [], name
