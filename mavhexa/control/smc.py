"""The paper's six sliding-mode laws in two levels, with the sign corrected.

For each axis, with e = reference - state and S = de + lam e (paper Section 5), the law

    U = (reference acceleration) + lam de + k sw(S)  - (modelled drift) - d_hat

makes dS/dt = -k sw(S) + (d - d_hat), so S dS/dt <= -eta |S| outside the boundary layer
whenever k >= |d - d_hat| + eta (correction 8 in docs/model.md: the paper prints -k sign(S), which
diverges). ``sw`` is sign() or the boundary layer sat(S / phi) (item 10). ``d_hat`` is
none, the true disturbance (oracle, the paper's assumption) or the observer's estimate
(item 9).

Outer level (x, y, z): U is the thrust acceleration in NED; it fixes the thrust and the
roll/pitch set points. Inner level (roll, pitch, yaw): U is the Euler-angle acceleration,
turned into body moments by :meth:`Controller.moment`.
"""

from __future__ import annotations

import math

from mavhexa.control.base import ZERO3, Controller, ControlOutput, DisturbanceTruth
from mavhexa.control.guidance import Reference
from mavhexa.model.plant import Kinematics
from mavhexa.params import AxisGains


def switching(s: float, gains: AxisGains, mode: str) -> float:
    """sign(S) or sat(S / phi)."""
    if mode == "sign":
        return 0.0 if s == 0.0 else math.copysign(1.0, s)
    v = s / gains.phi
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v


class SlidingModeController(Controller):
    """Six sliding-mode laws (x, y, z, roll, pitch, yaw) in two levels."""

    def update(self, dt_s: float, kin: Kinematics, ref: Reference, wrench_meas, landed: bool,
               truth: DisturbanceTruth) -> ControlOutput:
        smc = self.config.smc
        est = self.observe(dt_s, kin, wrench_meas, landed)
        if smc.feedforward == "estimated":
            d_acc, d_ang = est
        elif smc.feedforward == "oracle":
            d_acc, d_ang = truth.acc_ned_m_s2, truth.ang_rad_s2
        else:
            d_acc, d_ang = ZERO3, ZERO3
        mode = smc.switching
        surfaces = []
        acc = []
        for i, gains in enumerate((smc.x, smc.y, smc.z)):
            e = ref.pos_ned_m[i] - kin.pos_ned_m[i]
            de = ref.vel_ned_m_s[i] - kin.vel_ned_m_s[i]
            s = de + gains.lam * e
            surfaces.append(s)
            acc.append(ref.acc_ned_m_s2[i] + gains.lam * de + gains.k * switching(s, gains, mode)
                       + self.drag_per_mass * kin.vel_ned_m_s[i] - d_acc[i])
        acc[2] -= self.gravity
        tt = self.tilt((acc[0], acc[1], acc[2]), kin, dt_s)
        _, _, sp_acc, e, de = self.attitude_errors(kin, ref)
        euler_acc = []
        for i, gains in enumerate((smc.roll, smc.pitch, smc.yaw)):
            s = de[i] + gains.lam * e[i]
            surfaces.append(s)
            euler_acc.append(sp_acc[i] + gains.lam * de[i] + gains.k * switching(s, gains, mode))
        moment = self.moment((euler_acc[0], euler_acc[1], euler_acc[2]), kin, d_ang)
        return self.output(tt, moment, kin, ref, tuple(surfaces), est)
