"""Drillstring.fmu: the lumped-segment 3D bond graph of string, bit, wellbore and platform."""

import drilltwin_physics

drilltwin_physics.adopt(__file__)

from drilltwin_physics.requirements import required  # noqa: E402 (after adopt)

with required("Drillstring"):
    import numpy as np

    from drilltwin_physics import drillstring
    from drilltwin_physics.slave import PhysicsSlave


class DrilltwinDrillstring(PhysicsSlave):
    component = drillstring.COMPONENT  # its outputs are in the order of the kernel's output vector

    def make_model(self, params):
        return drillstring.Drillstring(params)

    def step(self, t, h):
        self.model.step(self.inputs, h)

    def output_array(self):
        return self.model.out

    def get_state(self):
        return self.model.get_state()

    def set_state(self, state):
        self.model.set_state([np.asarray(x) for x in state[:-1]] + [state[-1]])
