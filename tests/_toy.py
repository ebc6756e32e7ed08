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
    state_names = ("z", "z_dot")

    def __init__(self, mass=1.0, frequency_hz=25.0, damping_ratio=0.05, gain=1000.0,
                 substeps=4, many=False, blow_up_at=None):
        self.m = mass
        self.k = mass * (2 * math.pi * frequency_hz) ** 2
        self.c = 2 * damping_ratio * math.sqrt(self.k * mass)
        self.g = gain
        self.substeps = substeps
        self.blow_up_at = blow_up_at
        if many:
            self.advance_many = self._advance_many

    def describe(self):
        return {"name": "ToyPlant", "k": self.k, "c": self.c, "m": self.m, "g": self.g}

    def controller_info_data(self):
        k, c, m, g = self.k, self.c, self.m, self.g

        def secondary(f):
            s = 2j * np.pi * np.asarray(f, dtype=float)
            # F_net = -(k + c s) z, z = g T / (m s^2 + c s + k)
            return (-(k + c * s) * g / (m * s**2 + c * s + k))[:, None, None]

        return {"secondary_path": secondary, "gain": g}

    def reset(self, scenario):
        return np.zeros(2)

    def outputs(self, state):
        return np.array([-self.k * state[0] - self.c * state[1], state[0], 0.0])

    @staticmethod
    def _x(drive, tau):
        ph = drive.phase0 + drive.omega * tau
        arg = drive.orders * ph + drive.phases
        x = float(np.dot(drive.amplitudes, np.sin(arg)))
        xd = float(np.dot(drive.amplitudes * drive.orders * drive.omega, np.cos(arg)))
        return x, xd

    def advance(self, state, t0, dt, command, drive):
        if self.blow_up_at is not None and t0 >= self.blow_up_at:
            z, v = state
            return state, np.array([np.inf, z, float(command[0])])
        T = float(command[0])
        z, v = float(state[0]), float(state[1])
        h = dt / self.substeps
        k, c, m, g = self.k, self.c, self.m, self.g

        def f(tau, z, v):
            x, xd = self._x(drive, tau)
            return v, (k * (x - z) + c * (xd - v) + g * T) / m

        tau = 0.0
        for _ in range(self.substeps):
            a1, b1 = f(tau, z, v)
            a2, b2 = f(tau + h / 2, z + h / 2 * a1, v + h / 2 * b1)
            a3, b3 = f(tau + h / 2, z + h / 2 * a2, v + h / 2 * b2)
            a4, b4 = f(tau + h, z + h * a3, v + h * b3)
            z += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            v += h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            tau += h
        x, xd = self._x(drive, dt)
        return np.array([z, v]), np.array([k * (x - z) + c * (xd - v), z, T])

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
