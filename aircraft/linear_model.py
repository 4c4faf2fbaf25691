"""Linear models of a trimmed JSBSim aircraft, from ``jsbsim.FGLinearization``.

The aircraft is trimmed exactly as the harness trims it for a run (same
adapter, same initial-condition order), then linearized about that trim.
JSBSim gives ``dx/dt = A x + B u`` in feet, knots-free fps and radians, with
the inputs ``fcs/*-cmd-norm`` the autopilot writes. Here the states become SI
(m/s, m) and four are dropped: heading, latitude and longitude, which are
pure integrators of the motion that nothing the inner loops measure depends
on, and the engine rpm, whose column in A is (near) zero in both shipped
models (thrust follows the throttle through B) while its own entry is a
small spurious positive number. The rest splits into its longitudinal and
lateral parts, each a python-control state-space system with named states
and inputs.

The linearization treats thrust as following the throttle instantly; in
JSBSim it does not (the propeller spins up: about 1 s for both shipped
aircraft). ``linearize`` therefore identifies the powerplant's lag from a
small throttle step of the trimmed JSBSim aircraft, a first-order fit of the
thrust, and puts it in series with the throttle input as the state
``thrust_lag`` (the steady effect of the throttle stays JSBSim's).
"""

from dataclasses import dataclass

import control as ct
import numpy as np

import scipy.optimize

from aircraft.geodesy import FT_M, LocalFrame
from aircraft.jsbsim_fleet import JSBSimFleet, JSBSimModel

# JSBSim's state names -> ours, with the factor from JSBSim's unit to SI
STATES = {
    "Vt": ("airspeed_mps", FT_M),
    "Alpha": ("alpha_rad", 1.0),
    "Theta": ("pitch_rad", 1.0),
    "Q": ("q_rad_s", 1.0),
    "Alt": ("altitude_m", FT_M),
    "Beta": ("beta_rad", 1.0),
    "Phi": ("bank_rad", 1.0),
    "P": ("p_rad_s", 1.0),
    "R": ("r_rad_s", 1.0),
}
DROPPED = ("Psi", "Latitude", "Longitude", "Rpm0")
INPUTS = {"ThtlCmd": "throttle", "DaCmd": "aileron", "DeCmd": "elevator", "DrCmd": "rudder"}
LONGITUDINAL = (("airspeed_mps", "alpha_rad", "pitch_rad", "q_rad_s", "altitude_m", "thrust_lag"), ("throttle", "elevator"))
THRUST = "propulsion/engine/thrust-lbs"
THROTTLE_STEP = 0.05  # small against the trim throttle, large against JSBSim's round-off
LAG_FIT_S = 5.0
LATERAL = (("beta_rad", "bank_rad", "p_rad_s", "r_rad_s"), ("aileron", "rudder"))


@dataclass(frozen=True, eq=False)
class DesignPoint:
    """Steady, wings-level flight the loops are designed or checked at."""

    speed_mps: float
    altitude_m: float


@dataclass(frozen=True, eq=False)
class LinearModel:
    """``dx/dt = A x + B u`` about a trim, SI states; ``trim`` holds the operating point."""

    point: DesignPoint
    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    trim: dict  # state and input name -> value at the operating point (SI)
    thrust_lag_s: float  # identified powerplant time constant

    def index(self, names):
        return [self.states.index(n) for n in names]

    def system(self, states=None, inputs=None, name="plant") -> ct.StateSpace:
        """The (sub)system on ``states`` driven by ``inputs``; outputs are the states."""
        states = tuple(states or self.states)
        inputs = tuple(inputs or self.inputs)
        xs = self.index(states)
        us = [self.inputs.index(n) for n in inputs]
        A = self.A[np.ix_(xs, xs)]
        B = self.B[np.ix_(xs, us)]
        return ct.ss(A, B, np.eye(len(xs)), np.zeros((len(xs), len(us))), states=list(states), inputs=list(inputs), outputs=list(states), name=name)

    def longitudinal(self) -> ct.StateSpace:
        return self.system(*LONGITUDINAL, name="longitudinal")

    def lateral(self) -> ct.StateSpace:
        return self.system(*LATERAL, name="lateral")

    def coupling(self) -> float:
        """Largest entry coupling the two parts, relative to the largest entry of A.

        Small means the split is a fair model of wings-level flight."""
        lon = self.index(LONGITUDINAL[0])
        lat = self.index(LATERAL[0])
        cross = max(np.abs(self.A[np.ix_(lon, lat)]).max(), np.abs(self.A[np.ix_(lat, lon)]).max())
        return float(cross / np.abs(self.A).max())


def trimmed_fleet(model: JSBSimModel, point: DesignPoint, dt_s: float) -> JSBSimFleet:
    """One aircraft trimmed at ``point``, flying east (theta = 0) from 0 N 0 E, the way a run trims it."""
    frame = LocalFrame(0.0, 0.0, 0.0)
    return JSBSimFleet(["design"], [model], frame, np.zeros((1, 2)), point.altitude_m, [0.0], [point.speed_mps], dt_s, [1])


def thrust_lag_s(model: JSBSimModel, point: DesignPoint, dt_s: float) -> float:
    """Time constant of a first-order fit to JSBSim's thrust after a small throttle step."""
    fleet = trimmed_fleet(model, point, dt_s)
    fdm, trim = fleet.fdms[0], fleet.trim
    if not fdm.get_property_manager().hasNode(THRUST):
        raise ValueError(f"model {model.name} has no {THRUST}: cannot identify its powerplant lag")
    thrust0 = fdm[THRUST]
    fdm["fcs/throttle-cmd-norm"] = float(trim.throttle[0]) + THROTTLE_STEP  # the other controls hold their trim
    n = round(LAG_FIT_S / dt_s)
    t = np.arange(1, n + 1) * dt_s
    thrust = np.empty(n)
    for k in range(n):
        fleet.step(1)
        thrust[k] = fdm[THRUST] - thrust0

    def first_order(t, gain, tau):
        return gain * (1.0 - np.exp(-t / tau))

    (gain, tau), _ = scipy.optimize.curve_fit(first_order, t, thrust, p0=(thrust[-1], 1.0), bounds=((0, 1e-3), (np.inf, 100.0)))
    return float(tau)


def linearize(model: JSBSimModel, point: DesignPoint, dt_s: float = 1.0 / 120.0) -> LinearModel:
    import jsbsim

    fleet = trimmed_fleet(model, point, dt_s)
    fdm = fleet.fdms[0]
    lin = jsbsim.FGLinearization(fdm)
    fdm.set_dt(dt_s)  # FGLinearization leaves the step at 0 (JSBSim #989)
    A, B, _, _ = (np.asarray(m, dtype=float) for m in lin.state_space)
    x_names, u_names = list(lin.x_names), list(lin.u_names)
    unknown = [n for n in x_names if n not in STATES and n not in DROPPED] + [n for n in u_names if n not in INPUTS]
    if unknown:
        raise ValueError(f"JSBSim linearization of {model.name} has unexpected states/inputs {unknown}")
    keep = [k for k, n in enumerate(x_names) if n in STATES]
    scale = np.array([STATES[x_names[k]][1] for k in keep])
    A = A[np.ix_(keep, keep)] * scale[:, None] / scale[None, :]
    B = B[keep, :] * scale[:, None]
    states = tuple(STATES[x_names[k]][0] for k in keep)
    inputs = tuple(INPUTS[n] for n in u_names)
    x0 = np.asarray(lin.x0, dtype=float)[keep] * scale
    trim = dict(zip(states, x0.tolist())) | dict(zip(inputs, np.asarray(lin.u0, dtype=float).tolist()))
    # the throttle drives thrust through a lag: x_T' = (throttle - x_T) / tau
    tau = thrust_lag_s(model, point, dt_s)
    k = inputs.index("throttle")
    n = len(states)
    A_lag = np.zeros((n + 1, n + 1))
    A_lag[:n, :n] = A
    A_lag[:n, n] = B[:, k]
    A_lag[n, n] = -1.0 / tau
    B_lag = np.vstack([B, np.zeros((1, B.shape[1]))])
    B_lag[:n, k] = 0.0
    B_lag[n, k] = 1.0 / tau
    trim["thrust_lag"] = trim["throttle"]
    return LinearModel(point, A_lag, B_lag, states + ("thrust_lag",), inputs, trim, tau)
