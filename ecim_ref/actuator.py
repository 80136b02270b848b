"""The joint actuator: legged_gym's ANYdrive response as a PD law on a first-order torque lag.

Not an equation of the paper. The paper trains legged_gym's ANYmal C (Sec.
4.1), which drives its joints through a learned actuator model of the
ANYdrive series-elastic actuator. That model's weights are legged_gym's file
and are not used here; this module is our own model with the response that
model was measured to have when driven by position errors at gait
frequencies:

* effective stiffness 76-85 N m/rad and effective damping 3.8-5 N m s/rad;
* a torque lag: 45 % of the final torque 5 ms after a step of the error, all of
  it after about 20 ms;
* a joint step-response rise time of 75-85 ms (an ideal PD of 80 / 2: 40-60 ms).

The model, per joint, at every physics step of length h::

    tau_cmd = kp (q_target - q) - kd qdot                  (the PD law)
    tau    <- tau + alpha (tau_cmd - tau),  alpha = 1 - exp(-h / T)   (first-order lag, exact for constant tau_cmd)
    tau     = clip(tau, -tau_max, tau_max)

With T = 8.4 ms a step of tau_cmd reaches 1 - exp(-5 / 8.4) = 45 % after 5 ms
and 91 % after 20 ms, whatever the physics step. kp 80 is legged_gym's
stiffness; kd 5 puts the lagged law's stiffness and damping at 1-2 Hz inside
the measured ranges (`frequency_response`, checked by tests/test_actuator.py),
and it gives the leg its measured rise time (`bench actuator`). The choice and
the figures are in PAPER_NOTES.md ("The plant").

Pure torch, so that both physics engines share it: the task (env.py) calls
`LaggedPD.torque` before every physics substep and writes the result to the
model's motor actuators. On the CPU engine the same law runs inside MuJoCo's
step instead, in C, bit for bit (fused_actuator.py): one engine call per
policy step instead of one per substep.
"""

from __future__ import annotations

import math

import torch


class LaggedPD:
    """PD on a first-order torque lag for a batch of robots, [N, J] joints; state: the applied torque."""

    def __init__(self, num_envs: int, num_joints: int, kp: float, kd: float, lag_s: float, torque_limit: float,
                 sim_dt: float, dtype=torch.float64, device="cpu"):
        if kp < 0 or kd < 0 or lag_s < 0 or torque_limit <= 0 or sim_dt <= 0:
            raise ValueError("LaggedPD needs kp, kd, lag_s >= 0 and torque_limit, sim_dt > 0")
        self.kp, self.kd, self.torque_limit = float(kp), float(kd), float(torque_limit)
        self.alpha = 1.0 - math.exp(-sim_dt / lag_s) if lag_s > 0 else 1.0
        """share of the gap to tau_cmd closed in one physics step (1: no lag)."""
        self.tau = torch.zeros(num_envs, num_joints, dtype=dtype, device=device)
        """the torque applied in the last physics step [N, J]."""

    def torque(self, q_target: torch.Tensor, q: torch.Tensor, qdot: torch.Tensor,
               ids: torch.Tensor | None = None) -> torch.Tensor:
        """Advance the lag by one physics step and return the torque to apply during it [N, J]; with `ids`,
        of those robots only (the inputs and the result are their rows)."""
        tau = self.tau if ids is None else self.tau[ids]
        tau_cmd = self.kp * (q_target - q) - self.kd * qdot
        tau += self.alpha * (tau_cmd - tau)
        tau.clamp_(-self.torque_limit, self.torque_limit)
        if ids is not None:
            self.tau[ids] = tau
        return tau

    def reset(self, ids: torch.Tensor) -> None:
        """Robots `ids` start with no torque in the lag (a fresh episode)."""
        self.tau[ids] = 0.0


def frequency_response(kp: float, kd: float, lag_s: float, freq_hz: float) -> tuple[float, float]:
    """Effective (stiffness, damping) of the lagged PD law at `freq_hz`: the in-phase and
    quadrature parts of tau / (-error) for a sinusoidal position error, continuous time:
    H(jw) = (kp + j w kd) / (1 + j w T); stiffness = Re H, damping = Im H / w."""
    w = 2.0 * math.pi * freq_hz
    h = complex(kp, w * kd) / complex(1.0, w * lag_s)
    return h.real, h.imag / w
