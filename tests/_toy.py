"""Tiny plants and controllers used by the loop, results, metrics and conformance tests.

ToyPlant: a base-excited mass-spring-damper with a torque input (not the EHA; its only
purpose is to exercise the loop with known linear dynamics):
    m z'' = k (x - z) + c (x' - z') + g T,   F_net = k (x - z) + c (x' - z')
integrated by RK4 with ``substeps`` per sample interval, the drive evaluated analytically.
"""

from __future__ import annotations

import math

import numpy as np

from acsr.protocols import Drive


class ToyPlant:
    input_names = ("T",)
    output_names = ("F_net", "z", "torque")
    sensor_names = ("F_net",)
    state_names = ("z", "z_dot", "T_eff")

    def __init__(self, mass=1.0, frequency_hz=25.0, damping_ratio=0.05, gain=1000.0,
                 substeps=4, many=False, blow_up_at=None, torque_lag_s=0.0):
        self.m = mass
        self.k = mass * (2 * math.pi * frequency_hz) ** 2
        self.c = 2 * damping_ratio * math.sqrt(self.k * mass)
        self.g = gain
        self.substeps = substeps
        self.blow_up_at = blow_up_at
        self.lag = torque_lag_s  # first-order lag of the torque, 0 = none
        if many:
            self.advance_many = self._advance_many

    def describe(self):
        return {"name": "ToyPlant", "k": self.k, "c": self.c, "m": self.m, "g": self.g}

    def controller_info_data(self):
        k, c, m, g, lag = self.k, self.c, self.m, self.g, self.lag

        def secondary(f):
            s = 2j * np.pi * np.asarray(f, dtype=float)
            # F_net = -(k + c s) z, z = g T_eff / (m s^2 + c s + k), T_eff = T / (1 + lag s)
            return (-(k + c * s) * g / (m * s**2 + c * s + k) / (1 + lag * s))[:, None, None]

        return {"secondary_path": secondary, "gain": g}

    def passive_response(self, f):
        """F_net / x of the base excitation [N/m] at frequencies f [Hz]."""
        s = 2j * np.pi * np.asarray(f, dtype=float)
        k, c, m = self.k, self.c, self.m
        return (k + c * s) * m * s**2 / (m * s**2 + c * s + k)

    def reset(self, scenario):
        return np.array([0.0, 0.0, float(getattr(scenario, "offset_torque_nm", 0.0))])

    def outputs(self, state):
        return np.array([-self.k * state[0] - self.c * state[1], state[0], state[2]])

    @staticmethod
    def _x(drive, tau):
        ph = drive.phase0 + drive.omega * tau
        arg = drive.orders * ph + drive.phases
        x = float(np.dot(drive.amplitudes, np.sin(arg)))
        xd = float(np.dot(drive.amplitudes * drive.orders * drive.omega, np.cos(arg)))
        return x, xd

    def advance(self, state, t0, dt, command, drive):
        if self.blow_up_at is not None and t0 >= self.blow_up_at:
            return state, np.array([np.inf, state[0], float(command[0])])
        T = float(command[0])
        z, v, te = float(state[0]), float(state[1]), float(state[2])
        h = dt / self.substeps
        k, c, m, g, lag = self.k, self.c, self.m, self.g, self.lag

        def f(tau, z, v, te):
            x, xd = self._x(drive, tau)
            torque = te if lag > 0 else T
            dte = (T - te) / lag if lag > 0 else 0.0
            return v, (k * (x - z) + c * (xd - v) + g * torque) / m, dte

        tau = 0.0
        for _ in range(self.substeps):
            a1, b1, c1 = f(tau, z, v, te)
            a2, b2, c2 = f(tau + h / 2, z + h / 2 * a1, v + h / 2 * b1, te + h / 2 * c1)
            a3, b3, c3 = f(tau + h / 2, z + h / 2 * a2, v + h / 2 * b2, te + h / 2 * c2)
            a4, b4, c4 = f(tau + h, z + h * a3, v + h * b3, te + h * c3)
            z += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            v += h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            te += h / 6 * (c1 + 2 * c2 + 2 * c3 + c4)
            tau += h
        x, xd = self._x(drive, dt)
        return np.array([z, v, te]), np.array([k * (x - z) + c * (xd - v), z, T])

    def _advance_many(self, state, t0, dt, commands, phase0, omega, orders, amplitudes, phases):
        out = np.empty((len(phase0), 3))
        for i in range(len(phase0)):
            d = Drive(phase0[i], omega[i], orders, amplitudes, phases)
            state, out[i] = self.advance(state, t0 + i * dt, dt, commands[i], d)
        return state, out


class NullPlant:
    """Does nothing: for measuring the loop's own overhead."""

    input_names = ("T",)
    output_names = ("F_net", "torque")
    sensor_names = ("F_net",)
    state_names = ("s",)

    def __init__(self):
        self._out = np.zeros(2)

    def controller_info_data(self):
        return {}

    def reset(self, scenario):
        return np.zeros(1)

    def advance(self, state, t0, dt, command, drive):
        return state, self._out


class ConstantController:
    """Returns a fixed command (possibly bad, for error tests)."""

    def __init__(self, value):
        self.value = value

    def reset(self, info):
        self.info = info
        self.n = 0

    def step(self, t, rotor_phase, rotor_speed, measurement):
        self.n += 1
        return np.array([self.value])

    def diagnostics(self):
        return {"steps": self.n, "label": "x"}
