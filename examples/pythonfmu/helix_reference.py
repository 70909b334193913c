"""The helix of examples/scenarios/helix.toml as a pythonfmu FMU: position and velocity
references for auv.fmu's `q_ref` and `p_ref` inputs, for generic system files (which have no
master-driven signals).

q = centre + (R cos(w t + phase), R sin(w t + phase), climb t), p = dq/dt (NED: m, m/s), the
same formula, in the same order of operations, as shoal's master uses for the helix scenario.

Build: pythonfmu build -f examples/pythonfmu/helix_reference.py -d examples/pythonfmu/fmu
"""

import math

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class HelixReference(Fmi2Slave):
    author = "shoal examples"
    description = "Helix reference (position and velocity, NED) for auv.fmu"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=200.0, step_size=0.1)

    PARAMETERS = (
        ("radius", 3.0, "helix radius [m]"),
        ("omega", -0.031415926535897934, "turn rate [rad/s]"),
        ("phase", 1.5707963267948966, "angle at t = 0 [rad]"),
        ("climb", 0.01, "speed along Down [m/s]"),
        ("centre_north", 0.0, "centre, North [m]"),
        ("centre_east", 0.0, "centre, East [m]"),
        ("centre_down", 0.0, "centre at t = 0, Down [m]"),
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        for name, default, doc in self.PARAMETERS:
            setattr(self, name, default)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, description=doc))
        for i, axis in enumerate(("North", "East", "Down")):
            self.register_variable(Real(f"q_ref[{i + 1}]", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        description=f"position reference, {axis} [m]",
                                        getter=lambda i=i: self.reference(self.time)[0][i]))
        for i, axis in enumerate(("North", "East", "Down")):
            self.register_variable(Real(f"p_ref[{i + 1}]", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        description=f"velocity reference, {axis} [m/s]",
                                        getter=lambda i=i: self.reference(self.time)[1][i]))

    def reference(self, t):
        """(q, p) at time t [s]."""
        a = self.omega * t + self.phase
        s, c = math.sin(a), math.cos(a)
        q = (self.centre_north + self.radius * c, self.centre_east + self.radius * s,
             self.centre_down + self.climb * t)
        p = (-self.radius * self.omega * s, self.radius * self.omega * c, self.climb)
        return q, p

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True
