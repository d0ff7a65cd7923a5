"""FlexibleCoupling.fmu: the paper's Eq. 5-6 compliance between motor and string (no states)."""

import drilltwin_physics

drilltwin_physics.adopt(__file__)

from drilltwin_physics.requirements import required  # noqa: E402 (after adopt)

with required("FlexibleCoupling"):
    import numpy as np

    from drilltwin_physics import coupling
    from drilltwin_physics.slave import PhysicsSlave


class DrilltwinCoupling(PhysicsSlave):
    component = coupling.COMPONENT

    def make_model(self, params):
        self.p = params
        self._c_t, self._k_stop = params["c_t"], params["k_stop"]
        self._out = np.zeros(len(self.component.outputs))
        return params

    def feedthrough(self):
        return True

    def output_array(self):
        coupling.coupling_outputs(self.inputs, self._c_t, self._k_stop, self._out)
        return self._out

    def step_outputs(self, t, h):
        # a compliance without internal states: the step only brings the outputs up to the inputs
        return coupling.coupling_step(self.inputs, self._c_t, self._k_stop, self._out, self.outputs)

    def get_state(self):
        return []

    def set_state(self, state):
        pass
