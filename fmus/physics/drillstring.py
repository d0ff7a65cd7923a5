"""Lumped-segment 3D drillstring with platform, wellbore contact and cam bit (paper Section V): the
model the Drillstring FMU and the monolithic reference step.

Bodies: ``n_segments`` rigid segments (6 DOF each, Newton-Euler in body-fixed frames) and the bit,
joined by spring-damper interfaces; the platform (rig floor carrying the motor) is a mass on its
supports. Its parts: :mod:`.drillstring_layout` (frames, bodies, stiffness, contact table and the
parameters), :mod:`.drillstring_kernels` (forces and integration, compiled by numba) and
:mod:`.modal` (the linearisation that chooses the internal step).
"""

from __future__ import annotations

import math

import numpy as np

from . import drillstring_layout as layout
from . import modal  # no lazy imports in this package: an FMU's extracted copy may be deleted
from .contract import INPUT, OUTPUT, Component, Port
from .drillstring_kernels import (
    N_EXTRA, N_OUT, N_U, N_U_HELD, OUT, OUT_NAMES, X_LOBE, X_PHI_BIT, State, advance, interface_loads,
)
from .drillstring_layout import MAX_SEGMENTS, P_DT, P_ZBASE, PARAMETERS
from .params import validate

STEP_SAFETY = 0.85  # internal step as a fraction of the Verlet stability limit 2 / omega_max
_NO_MONO = np.zeros(0)  # the kernel's "coupling mode" marker (read only, shared)


class Drillstring:
    """The lumped-segment drillstring with its platform.

    Parameters
    ----------
    params : dict
        Values for :data:`PARAMETERS` (defaults for the rest). Raises ValueError naming the first
        non-physical one.

    Attributes
    ----------
    layout : drillstring_layout.Layout
        The string's bodies, interfaces, contact table and parameter vector.
    state : drillstring_kernels.State
        Positions, velocities, orientations, spins, extras and friction, advanced in place by :meth:`step`.
    out : ndarray, shape (N_OUT,)
        The outputs after the last step, in the order of :data:`OUT_NAMES` then per contact point.
    """

    def __init__(self, params: dict | None = None):
        self.p = validate(PARAMETERS, dict(params or {}))
        self.layout = layout.build(self.p)
        self.n_bodies = len(self.layout.mass)
        self.segment_length = layout.segment_length(self.p)
        self.hook_load = layout.hook_load(self.p, self.layout.mass)
        self.state, _ = self.static_state()
        self.dt_stable = self.stability_step()
        # The dampers shrink the scheme's stability limit below omega dt = 2.
        shrink = modal.verlet_stability_limit(self.p["damping_ratio"]) / 2.0
        self.dt_max = self.p["max_step"] or STEP_SAFETY * self.dt_stable * shrink
        self.layout.prm[P_DT] = self.dt_max
        self.reset()

    def stability_step(self) -> float:
        """Velocity-Verlet stability limit 2/omega_max [s] of the model linearised at its state.

        The highest mode is the chain's axial / shear-rotation mode; the contact penalties and the
        holder spring are included in the linearisation when they are engaged.
        """
        w_max = modal.natural_modes(self.layout, self.state)["omega_max"]
        w_max = max(w_max, math.sqrt(self.p["wall_stiffness"] / self.layout.mass[0]),
                    math.sqrt(self.p["rubber_stiffness"] / self.layout.mass[0]),
                    math.sqrt(self.p["platform_stiffness"] / self.p["platform_mass"]))
        return 2.0 / w_max

    # -- state --------------------------------------------------------------------------------
    def static_state(self) -> tuple[State, np.ndarray]:
        """Straight string in static axial equilibrium under gravity, hook load and WOB; sets the
        base reference ``prm[P_ZBASE]`` at which the bit carries the WOB.

        Returns the :class:`State` and the interface tensions [N] (top to bottom).
        """
        p, s = self.p, self.layout
        n, l, g = p["n_segments"], self.segment_length, p["gravity"]
        nb = self.n_bodies
        P = np.zeros((nb, 3))
        Q = np.zeros((nb, 4))
        Q[:, 0] = 1.0
        tension = np.empty(n)
        # Top end position: at 0, or held by the clamp spring under the whole weight.
        if p["top_clamped"]:
            t_top = s.mass.sum() * g - (p["wob"] if p["cam_stiffness"] > 0 else 0.0)
            z_top = t_top / s.Kg[2]
        else:
            t_top = self.hook_load
            z_top = 0.0
        # Chain the bodies down from the top end along the initial centre line: straight, or the
        # half-sine bow x(s) = a sin(pi s / L) of the lateral disturbance (segments tilted along
        # its slope, so that the disturbance is pure bending, not shear).
        a = p["lateral_disturbance"]
        length = p["length"]
        t = t_top
        end = np.array([0.0, 0.0, z_top])
        for j in range(n):
            s_mid = (j + 0.5) * l
            theta = math.atan(a * math.pi / length * math.cos(math.pi * s_mid / length))
            axis = np.array([math.sin(theta), 0.0, math.cos(theta)])
            Q[j] = (math.cos(0.5 * theta), 0.0, math.sin(0.5 * theta), 0.0)
            t -= s.mass[j] * g
            tension[j] = t
            P[j] = end + 0.5 * l * axis
            end = P[j] + 0.5 * l * axis + np.array([0.0, 0.0, t / s.Ki[j, 2]])
        # the bit hangs from the last segment's end (the joint elongation included above)
        P[n] = end + np.array([p["bit_imbalance"], 0.0, 0.5 * p["bit_length"]])
        ext = np.zeros(N_EXTRA)
        ext[X_PHI_BIT] = p["cam_phase"]
        lam = 2.0 * math.pi / p["cam_lobes"]
        ext[X_LOBE] = math.floor(p["cam_phase"] / lam)
        # Base reference such that the static contact carries the WOB.
        z_bottom = P[n, 2] + 0.5 * p["bit_length"]
        floor = p["cam_step"] / lam * (p["cam_phase"] - ext[X_LOBE] * lam)
        pen = p["wob"] / p["cam_stiffness"] if p["cam_stiffness"] > 0 else 0.0
        s.prm[P_ZBASE] = z_bottom + floor - pen
        state = State(P, np.zeros((nb, 3)), Q, np.zeros((nb, 3)), ext, np.zeros((nb, 6)))
        return state, tension

    def reset(self):
        """Back to the static operating point at t = 0."""
        self.state, self.static_tension = self.static_state()
        self.out = np.zeros(N_OUT)
        self.time = 0.0
        self.step(np.zeros(N_U), 0.0)

    def get_state(self):
        """A copy of the full internal state (for FMU state save/restore): the :class:`State`'s
        arrays, the outputs and the time."""
        return tuple(x.copy() for x in self.state) + (self.out.copy(), self.time)

    def set_state(self, state):
        *arrays, out, time = state
        for mine, saved in zip(self.state, arrays, strict=True):
            mine[...] = saved
        self.out[...] = out
        self.time = float(time)

    def substeps(self, h: float) -> int:
        """Internal steps per communication step ``h`` (the internal step divides h exactly)."""
        return max(1, math.ceil(h / self.dt_max - 1e-9))

    def step(self, u, h: float, mono=None, mono_prm=None) -> None:
        """Advance by ``h`` [s] with the coupling inputs ``u`` (see N_U: torque, shortening, its rate
        and the coupling's linearisation; the first three alone hold the torque over the step), or
        in the monolithic mode with the motor's state ``mono`` (N_MONO_STATE, advanced in place)
        and ``mono_prm`` (:func:`~.drillstring_kernels.monolithic_parameters`) in place of ``u``.

        Raises
        ------
        FloatingPointError
            When the state diverged, naming the time and the variable.
        """
        u = np.asarray(u, dtype=float)
        if u.shape == (N_U_HELD,):  # no linearisation: the torque held over the step
            u = np.concatenate((u, np.zeros(N_U - N_U_HELD)))
        if u.shape != (N_U,):
            raise ValueError(f"inputs must be {N_U_HELD} values (top.tau, top.shortening, top.shortening_rate) "
                             f"or {N_U} (the drillstring's input ports, with the coupling's linearisation)")
        n_sub = self.substeps(h) if h > 0 else 0
        prm = self.layout.prm
        if n_sub:
            prm[P_DT] = h / n_sub  # an internal step that divides h: outputs on the grid t0 + k h
        if mono is None:
            mono = mono_prm = _NO_MONO
        code = advance(tuple(self.state), tuple(self.layout), u, n_sub, mono, mono_prm, self.out)
        if h > 0:
            self.time += h
        if code:  # the kernel's energy sums see any non-finite position, velocity or rotation
            raise FloatingPointError(f"drillstring state diverged at t = {self.time:.6g} s: {self._diverged_variable()}")

    def _diverged_variable(self) -> str:
        """The first state variable that is not finite, or the runaway energy, named for a user."""
        n, s = self.n_bodies - 1, self.state
        body = lambda b: "bit" if b == n else f"segment[{b}]"  # noqa: E731
        for arr, what, axes in ((s.P, "position", "xyz"), (s.V, "velocity", "xyz"),
                                (s.W, "angular velocity", "xyz"), (s.Q, "orientation quaternion", "wxyz")):
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                b, c = bad[0]
                return f"{body(b)} {what} {axes[c]} is {arr[b, c]}"
        for i, name in enumerate(("platform position", "platform velocity", "top spin angle", "bit spin angle")):
            if not math.isfinite(s.ext[i]):
                return f"{name} is {s.ext[i]}"
        ke = self.out[OUT["energy.kinetic"]]
        b = int(np.argmax(self.layout.mass * (s.V ** 2).sum(axis=1)))
        return f"kinetic energy ran away to {ke:.3g} J (largest: {body(b)} velocity {np.abs(s.V[b]).max():.3g} m/s)"

    def interface_efforts(self) -> np.ndarray:
        """Efforts of all interfaces, shape (n_segments, 6): shear x, shear y, axial (tension +) [N],
        bending x, bending y, torque [N.m] in the upper body's frame; the last row is the bit joint."""
        out = np.zeros((self.n_bodies - 1, 6))
        interface_loads(tuple(self.state), tuple(self.layout), out)
        return out

    def output(self, name: str) -> float:
        return float(self.out[OUT[name]])

    def energy(self) -> float:
        """Total mechanical energy [J]: kinetic + gravity + springs + contacts + platform."""
        return float(self.out[OUT["energy.kinetic"]] + self.out[OUT["energy.potential"]])


_DRILLSTRING_OUTPUTS = {
    "top.phi": ("rad", "string top angle"),
    "top.w": ("rad/s", "string top angular speed (the rotary speed measurement)"),
    "top.z": ("m", "string top depth from the static operating point"),
    "top.v": ("m/s", "string top axial velocity (down)"),
    "platform.z": ("m", "platform displacement from its static position (down)"),
    "platform.v": ("m/s", "platform velocity (down)"),
    "platform.a": ("m/s2", "platform axial acceleration (down), mean over the step: the rig-floor accelerometer"),
    "top.a_lat": ("m/s2", "lateral acceleration of the top segment along the rig's x axis, mean over the step (rotary-table accelerometer)"),
    "bit_joint.Fx": ("N", "bit joint shear force, string-fixed x"),
    "bit_joint.Fy": ("N", "bit joint shear force, string-fixed y"),
    "bit_joint.Fz": ("N", "bit joint axial force, tension positive"),
    "bit_joint.Mx": ("N.m", "bit joint bending moment about string-fixed x"),
    "bit_joint.My": ("N.m", "bit joint bending moment about string-fixed y"),
    "bit_joint.Mz": ("N.m", "bit joint torque about the string axis"),
    "bit.w": ("rad/s", "downhole truth: bit angular speed"),
    "bit.phi": ("rad", "downhole truth: bit angle"),
    "bit.z": ("m", "downhole truth: height of the bit's bottom above the base reference"),
    "bit.contact_force": ("N", "downhole truth: bit-base contact force (the dynamic weight on bit)"),
    "bit.x": ("m", "downhole truth: lateral position of the bit's axis, x"),
    "bit.y": ("m", "downhole truth: lateral position of the bit's axis, y"),
    "bit.locked": ("1", "downhole truth: 1 while the bit is locked against a cam cliff face (the stick phase), else 0"),
    "energy.kinetic": ("J", "kinetic energy of string, bit and platform"),
    "energy.potential": ("J", "potential energy: gravity, springs, contact penalties, preload"),
}
_SEGMENT_OUTPUTS = {
    "x": ("m", "downhole truth: lateral x of segment {j}'s lower end (0 beyond n_segments)"),
    "y": ("m", "downhole truth: lateral y of segment {j}'s lower end (0 beyond n_segments)"),
    "wall_force": ("N", "downhole truth: wall contact force at segment {j}'s lower end (0 beyond n_segments)"),
}


def _drillstring_ports() -> tuple[Port, ...]:
    """Inputs, then outputs in the order of the kernel's output vector (so no copy is needed)."""
    ports = [
        Port("top.tau", INPUT, "N.m", "torque acting on the string top about the vertical (clockwise positive)"),
        Port("top.shortening", INPUT, "m", "axial shortening of the coupling between platform and string top"),
        Port("top.shortening_rate", INPUT, "m/s", "rate of the coupling's axial shortening (flow source), also used to follow it through a step"),
        # the coupling's linearisation: 0 slopes (the start values) hold top.tau over the step
        Port("top.stiffness", INPUT, "N.m/rad", "coupling stiffness d top.tau / d twist at the communication point "
             "(0: torque held over the step)"),
        Port("top.damping", INPUT, "N.m.s/rad", "coupling damping d top.tau / d twist rate at the communication point"),
        Port("top.shortening_slope", INPUT, "m/rad", "d top.shortening / d twist at the communication point"),
        Port("top.shortening_curvature", INPUT, "m/rad2", "d2 top.shortening / d twist2 at the communication point"),
        Port("top.twist", INPUT, "rad", "coupling twist at the communication point (motor-side angle - top angle)"),
        Port("top.twist_rate", INPUT, "rad/s", "coupling twist rate at the communication point"),
        Port("top.drive_phi", INPUT, "rad", "motor-side flange angle at the communication point, extrapolated "
             "with top.drive_w and its change since the last communication point through the step"),
        Port("top.drive_w", INPUT, "rad/s", "motor-side flange speed at the communication point"),
    ]
    ports += [Port(name, OUTPUT, *_DRILLSTRING_OUTPUTS[name]) for name in OUT_NAMES]
    for j in range(1, MAX_SEGMENTS + 1):
        ports += [Port(f"segment[{j}].{field}", OUTPUT, unit, text.format(j=j))
                  for field, (unit, text) in _SEGMENT_OUTPUTS.items()]
    return tuple(ports)


COMPONENT = Component(
    "Drillstring",
    "drillstring",
    "Lumped-segment 3D bond-graph drillstring (Newton-Euler, body-fixed frames) with platform, "
    "wellbore contact with Stribeck friction, rubber-skinned holder region and cam bit (chatter mechanism)",
    _drillstring_ports(),
    PARAMETERS,
)
