"""Motor.fmu: the DC gear motor, the slot where vendor motor models plug in."""

import math

import drilltwin_physics

drilltwin_physics.adopt(__file__)

from drilltwin_physics.requirements import required  # noqa: E402 (after adopt)

with required("Motor"):
    import numpy as np

    from drilltwin_physics import motor
    from drilltwin_physics.slave import PhysicsSlave

#: The outputs (flange.w, flange.phi, i) in the state vector (i, w, phi).
_OUTPUTS_IN_STATE = np.array([1, 2, 0])


class DrilltwinMotor(PhysicsSlave):
    component = motor.COMPONENT

    def make_model(self, params):
        self.p = params
        self.x = np.zeros(motor.N_X)  # i, w, phi: at rest; no load speed seen yet
        self._constants = np.array([params[k] for k in ("R", "L", "k", "J", "b", "ratio", "eta")])
        self._substeps = {}  # communication step -> (RK4 steps, their length)
        return self.x

    def step_outputs(self, t, h):
        sub = self._substeps.get(h)
        if sub is None:
            n = max(1, math.ceil(h / self.p["max_step"] - 1e-9))
            sub = self._substeps[h] = (h / n, n)
        return motor.motor_step(self.x, self.inputs, self.outputs, sub[0], sub[1], self._constants)

    def output_array(self):
        return self.x[_OUTPUTS_IN_STATE]

    def get_state(self):
        return self.x.copy()

    def set_state(self, state):
        self.x[:] = state
