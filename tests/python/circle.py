"""The planar unicycle's 5 m / 0.5 m/s circle through auv.fmu in fmpy, shared by the tests of the
published and of shoal's planar controller."""

import math

import numpy as np
from fmpy.fmi2 import FMU2Slave


RADIUS, SPEED = 5.0, 0.5


def reference(t):
    """The circle's reference at t: position and velocity (N, E, D)."""
    w = SPEED / RADIUS
    return ([RADIUS * math.sin(w * t), RADIUS * (1 - math.cos(w * t)), 0.0],
            [SPEED * math.cos(w * t), SPEED * math.sin(w * t), 0.0])


def circle_rms(unzipped, md, name):
    """Runs the circle (centre (0, R), tangent start at rest, 63 s at a 10 ms
    communication step); returns (RMS, max) of the distance to the circle after 10 s, in m."""
    vr = {x.name: x.valueReference for x in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="auv", instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setInteger([vr["model"]], [2])  # unicycle, internal control
    s.exitInitializationMode()
    q = [vr[f"q_ref[{k}]"] for k in (1, 2, 3)] + [vr[f"p_ref[{k}]"] for k in (1, 2, 3)]
    xy = [vr["x[1]"], vr["x[2]"]]
    h, tail = 0.01, []
    for k in range(6300):
        t = k * h
        pos, vel = reference(t)
        s.setReal(q, pos + vel)
        s.doStep(t, h)
        te = (k + 1) * h
        x, y = s.getReal(xy)
        if te >= 10.0:
            goal = reference(te)[0]
            tail.append(math.hypot(goal[0] - x, goal[1] - y))
    s.terminate()
    s.freeInstance()
    tail = np.array(tail)
    return float(np.sqrt(np.mean(tail ** 2))), float(tail.max())
