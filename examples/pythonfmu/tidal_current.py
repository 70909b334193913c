"""A tidal current as a pythonfmu FMU: the ocean model of examples/pythonfmu (docs/tools.md,
"pythonfmu FMUs").

The depth-averaged current of one tidal constituent (M2 by default, 12.42 h) is an ellipse:
along its major axis the current is `major cos(w t + phase)`, across it `minor sin(w t + phase)`,
with w = 2 pi / period, the axis at `direction` from North towards East, and a residual
(mean) current on top. Outputs are in NED, as auv.fmu's `current` input wants them; the vertical
current is zero. pythonfmu 0.7.0 writes no units, so the descriptions carry them.

Build: pythonfmu build -f examples/pythonfmu/tidal_current.py -d examples/pythonfmu/fmu
"""

import math

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class TidalCurrent(Fmi2Slave):
    author = "shoal examples"
    description = "Tidal current (one constituent's ellipse plus a residual current), NED [m/s]"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=200.0, step_size=0.1)

    # (name, default, description) of the parameters.
    PARAMETERS = (
        ("major", 0.05, "current amplitude along the ellipse's major axis [m/s]"),
        ("minor", 0.02, "current amplitude across it [m/s]; > 0: the current turns from North towards East"),
        ("direction", 0.0, "major axis (flood direction) from North towards East [rad]"),
        ("period", 44714.16, "period of the constituent [s] (M2: 12.4206 h)"),
        ("phase", 0.0, "phase at t = 0 [rad]; 0: flood at its strongest"),
        ("residual_north", 0.0, "residual (mean) current, North [m/s]"),
        ("residual_east", 0.0, "residual (mean) current, East [m/s]"),
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        for name, default, doc in self.PARAMETERS:
            setattr(self, name, default)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, description=doc))
        for i, axis in enumerate(("North", "East", "Down")):
            # A getter, not a stored value: the outputs are right whenever they are read, in
            # initialisation mode too and after a parameter changed.
            self.register_variable(Real(f"current[{i + 1}]", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        description=f"ocean current, {axis} [m/s]",
                                        getter=lambda i=i: self.current(self.time)[i]))

    def current(self, t):
        """The current at time t [s] (NED, m/s)."""
        a = 2.0 * math.pi / self.period * t + self.phase
        along, across = self.major * math.cos(a), self.minor * math.sin(a)
        s, c = math.sin(self.direction), math.cos(self.direction)
        return (self.residual_north + along * c - across * s,
                self.residual_east + along * s + across * c,
                0.0)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True
