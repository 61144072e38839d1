"""The wheel motors as DC gear motors, through MuJoCo's own ``<dcmotor>`` actuator.

Datasheet: Pololu "37D Metal Gearmotors" (Rev 1.2), the 12 V motor with the 50:1 gearbox
and the 64 CPR encoder (items #4743 / #4753, pololu.com/product/4753). Every number below
is from its performance summary table, at 12 V: no-load speed 200 RPM at 0.2 A; stall torque
(extrapolated) 210 kg·mm at 5.5 A; maximum efficiency at 180 RPM, 22 kg·mm, 0.66 A; a
64 CPR quadrature encoder on the motor shaft (64 × 50 = 3200 counts per output turn).
kg·mm is kilogram-force millimetres (× 9.80665e-3 N·m). A robot of Table 1's size is the
size class these motors are used for.

Model, at the OUTPUT shaft (the wheel hinge, relative to the chassis), SI units:
``τ(V, ω) = Kt (V − Ke ω) / R − b ω``, with ``R = V/I_stall``, ``Kt = τ_stall/I_stall``
(the gearbox's losses folded in), ``Ke = (V − R I_noload)/ω_noload`` and the viscous
friction ``b = Kt I_noload/ω_noload`` (the no-load current is what friction costs at no-load
speed). Viscous friction is a choice that keeps the model linear; Coulomb friction (the
joint's ``frictionloss``) is the alternative. Motor-shaft constants are the output ones / the
gear ratio (friction / its square).

- Quasi-static: the datasheet gives no inductance, so the current follows the voltage at
  once (no activation state, ``na`` = 0).
- No rotor inertia in the datasheet: the joints' armature stays 0.
- The four constants reproduce the four numbers they come from: the stall torque
  ``Kt V/R`` and the no-load speed ``Kt V/(Kt Ke + b R)`` are the datasheet's 2.0594 N·m and
  20.944 rad/s (200 RPM) to rounding. The independent check is the maximum-efficiency point:
  at 180 RPM the model gives 21.0 kg·mm (datasheet 22, −4.5 %) at 0.73 A (0.66, +11 %).

MuJoCo's dcmotor (engine ``mjGAIN_DCMOTOR``) has ONE motor constant: ``motorconst="Kt Ke"``
compiles to ``K = √(Kt Ke)`` (gainprm[1]) and the motor-space force is ``K (V − K ω_m)/R``.
The datasheet's ``Kt/Ke`` is 0.68 (the gearbox efficiency η), so :func:`apply_dcmotor` sets
``K = Ke/G`` and the resistance ``R Ke/Kt`` (= R/η): with gear ``G`` the joint torque is then
the line above exactly (MuJoCo's internal current ``actuator_force/K`` is η × the winding's).
The driver is MuJoCo's own: ``input="ff"`` (a torque command in the actuator's output
space, ``ctrl`` in motor-shaft N·m) with the ``controller`` attribute's Vmax = the supply. Every
physics step MuJoCo applies the voltage that gives that torque at the present speed,
``V = R τ/K + K ω_m`` (back-EMF compensated), clipped to ±Vmax — what a motor driver's current
loop does, at the physics rate. The torque is the command until the supply runs out; then it
is the torque–speed line at ±supply. A feed-forward of the back-EMF from the controller's own
sampled estimate was tried first: this gear motor's back-EMF damps the wheels at
b1·Kt·Ke/(R·R_wheel) ≈ 210 s⁻¹, so a 200 Hz feed-forward of it (≈ 1 per period) is a loop of
its own, and was unstable on every corner of the box.

The firmware commands a current T/Kt_board for a torque T; the motor makes Kt × that
(:func:`current_command`): a motor whose torque constant differs from the datasheet's gives
proportionally more or less torque.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from mip_mj.robot.params import MipParams, uniform_factors

if TYPE_CHECKING:
    import mujoco

#: MotorParams a scaling or randomization may change (the gear ratio is fixed).
MOTOR_PARAMS: tuple[str, ...] = ("resistance", "torque_constant", "back_emf", "friction", "supply_voltage")

#: (actuator, hinge joint) of each wheel in models/mip.xml, T1 (right) first.
WHEEL_MOTORS: tuple[tuple[str, str], ...] = (("right_motor", "right_wheel"), ("left_motor", "left_wheel"))

_KGMM = 9.80665e-3  # N·m per kg·mm (kilogram-force millimetre)
_RPM = 2.0 * math.pi / 60.0  # rad/s per RPM


@dataclasses.dataclass(frozen=True)
class GearMotor:
    """A gear motor's datasheet, as printed, and the constants derived from it."""

    voltage: float = 12.0  # V: rated voltage ("12 V motor")
    gear_ratio: float = 50.0  # motor turns per output turn ("50:1 gearbox")
    noload_speed_rpm: float = 200.0  # RPM at the output, at 12 V (summary table)
    noload_current: float = 0.2  # A at no load, 12 V (summary table)
    stall_torque_kgmm: float = 210.0  # kg·mm at the output, 12 V, extrapolated (summary table)
    stall_current: float = 5.5  # A at stall, 12 V (summary table)
    max_eff_speed_rpm: float = 180.0  # RPM at maximum efficiency (summary table)
    max_eff_torque_kgmm: float = 22.0  # kg·mm at maximum efficiency (summary table)
    max_eff_current: float = 0.66  # A at maximum efficiency (summary table)
    encoder_cpr: int = 64  # counts per MOTOR-shaft turn, quadrature (item #4753)

    @property
    def stall_torque(self) -> float:
        """Datasheet stall torque at the output, N·m."""
        return self.stall_torque_kgmm * _KGMM

    @property
    def noload_speed(self) -> float:
        """Datasheet no-load speed at the output, rad/s."""
        return self.noload_speed_rpm * _RPM

    @property
    def resistance(self) -> float:
        """Terminal resistance R = V/I_stall, Ω."""
        return self.voltage / self.stall_current

    @property
    def torque_constant(self) -> float:
        """Output torque constant Kt = τ_stall/I_stall, N·m/A (gearbox losses included)."""
        return self.stall_torque / self.stall_current

    @property
    def back_emf(self) -> float:
        """Output back-EMF constant Ke = (V − R I_noload)/ω_noload, V·s/rad."""
        return (self.voltage - self.resistance * self.noload_current) / self.noload_speed

    @property
    def friction(self) -> float:
        """Viscous friction at the output b = Kt I_noload/ω_noload, N·m·s/rad."""
        return self.torque_constant * self.noload_current / self.noload_speed

    @property
    def motor_shaft(self) -> dict[str, float]:
        """Kt (N·m/A), Ke (V·s/rad) and b (N·m·s/rad) at the MOTOR shaft."""
        g = self.gear_ratio
        return {"torque_constant": self.torque_constant / g, "back_emf": self.back_emf / g,
                "friction": self.friction / g**2}

    @property
    def counts_per_turn(self) -> int:
        """Encoder counts per OUTPUT turn (quadrature, all edges)."""
        return round(self.encoder_cpr * self.gear_ratio)

    def params(self) -> MotorParams:
        """The model's parameters at the rated voltage."""
        return MotorParams(self.resistance, self.torque_constant, self.back_emf, self.friction,
                           self.voltage, self.gear_ratio)


@dataclasses.dataclass(frozen=True)
class MotorParams:
    """One wheel motor's model constants, SI, at the OUTPUT shaft (the wheel hinge)."""

    resistance: float  # terminal resistance R, Ω
    torque_constant: float  # Kt, N·m/A at the output
    back_emf: float  # Ke, V·s/rad at the output
    friction: float  # viscous friction b, N·m·s/rad at the output
    supply_voltage: float  # the driver's supply (the voltage limit), V
    gear_ratio: float  # motor turns per output turn (fixed: never scaled or drawn)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"motor parameter {f.name} must be a finite number > 0, got {v!r}")

    def as_dict(self) -> dict[str, float]:
        """All parameters by name."""
        return dataclasses.asdict(self)

    def scaled(self, factors: Mapping[str, float]) -> MotorParams:
        """A copy with parameters of :data:`MOTOR_PARAMS` multiplied by ``factors``."""
        unknown = set(factors) - set(MOTOR_PARAMS)
        if unknown:
            raise ValueError(f"unknown motor parameter(s) {sorted(unknown)}; known: {MOTOR_PARAMS}")
        return dataclasses.replace(self, **{n: getattr(self, n) * float(k) for n, k in factors.items()})

    def randomized(
        self,
        seed: int | np.random.SeedSequence,
        fraction: float = 0.25,
        names: Iterable[str] = MOTOR_PARAMS,
    ) -> MotorParams:
        """Independent uniform draw of each named parameter in ``[1 − fraction, 1 + fraction]``
        times its value here, from ``seed``; the full drawn set."""
        return self.scaled(uniform_factors(seed, fraction, names))

    def torque(self, volts: float, speed: float) -> float:
        """Output torque (N·m) at terminal voltage ``volts`` (V) and hinge rate ``speed``
        (rad/s): Kt (V − Ke ω)/R − b ω, friction included."""
        return self.torque_constant * (volts - self.back_emf * speed) / self.resistance - self.friction * speed

    @property
    def stall_torque(self) -> float:
        """Output torque at zero speed and the supply voltage, N·m: Kt V/R."""
        return self.torque_constant * self.supply_voltage / self.resistance

    @property
    def noload_speed(self) -> float:
        """Free-running output speed at the supply voltage, rad/s: Kt V/(Kt Ke + b R)."""
        return (self.torque_constant * self.supply_voltage
                / (self.torque_constant * self.back_emf + self.friction * self.resistance))


#: The datasheet above.
POLOLU_37D_50 = GearMotor()
#: Its model at 12 V: the constants a robot's firmware knows.
NOMINAL_MOTOR = POLOLU_37D_50.params()


def apply_dcmotor(spec: mujoco.MjSpec, motor: MotorParams) -> None:
    """Make the robot's ``right_motor`` and ``left_motor`` MuJoCo dcmotors of ``motor``: gear
    ratio, motor-shaft constant, resistance (see the module docstring), driven by MuJoCo's
    torque input (``ctrl``: motor-shaft N·m, :func:`current_command`) at a voltage limited to
    ±supply, and the friction as the wheel hinges' damping. Raises ValueError unless each
    drives its wheel's hinge joint."""
    import mujoco  # here: the scenario schema imports this module's names, and no physics

    k = motor.back_emf / motor.gear_ratio  # V·s/rad = N·m/A at the motor shaft
    r = motor.resistance * motor.back_emf / motor.torque_constant  # R/η: Kt ≠ Ke in one K
    for act_name, joint_name in WHEEL_MOTORS:
        act, joint = spec.actuator(act_name), spec.joint(joint_name)
        if (act is None or joint is None or act.trntype != mujoco.mjtTrn.mjTRN_JOINT
                or act.target != joint_name or joint.type != mujoco.mjtJoint.mjJNT_HINGE):
            raise ValueError(f"actuator {act_name!r} must drive the hinge joint {joint_name!r}")
        # controller = (kp, ki, kd, slew, ?, Vmax): only the supply's Vmax (gainprm[7]) is set
        act.set_to_dcmotor(motorconst=[k, k], resistance=r, controller=[0.0] * 5 + [motor.supply_voltage],
                           ctrlspec=int(mujoco.mjtCtrlInput.mjINPUT_FF))
        act.gear = [motor.gear_ratio, 0.0, 0.0, 0.0, 0.0, 0.0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.damping = [motor.friction, 0.0, 0.0]
    # MuJoCo's implicit integrators take the dcmotor's back-EMF slope −K²/R into the step's
    # velocity derivative even for the torque input, whose force does not depend on the speed
    # (the driver compensates it): an artificial damping of every change of wheel speed, c·dt
    # (c = Kt Ke/R ≈ 0.095 N·m·s/rad: at 1 ms, 3.3 times the wheel's own inertia, measured as
    # a loop that the analysis predicts unstable holding in MuJoCo). The Euler integrator, implicit
    # in the joints' damping only, integrates the torque the driver gives.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER


def euler_timestep_limit(wheel_inertia: float, motor: MotorParams) -> float:
    """The longest physics step (s) at which MuJoCo's Euler step keeps a wheel stable that spins
    free (slipping, or off the floor) with its motor at the supply limit: the motor then damps it
    at c = Kt·Ke/R (N·m·s/rad at the hinge), explicitly, a rate c/I on the wheel's inertia I about
    its axle (kg·m²), and Euler needs dt·c/I < 2. (The gearbox friction, the hinge's damping, is
    implicit.) On Table 1's wheel with the datasheet's motor: 0.60 ms. The 1 N·m pulse makes a
    wheel of this light robot slip: the floor's friction holds about 0.2 N·m of it."""
    return 2.0 * wheel_inertia * motor.resistance / (motor.torque_constant * motor.back_emf)


def current_command(torque: float, true: MotorParams, board: MotorParams) -> float:
    """The dcmotor's ``ctrl`` (motor-shaft N·m) for an output torque command ``torque`` (N·m):
    the firmware sets the current T/Kt of the ``board``'s (datasheet) constants, the ``true``
    motor turns it into Kt_true × that, through its gear."""
    return torque * (true.torque_constant / board.torque_constant) / true.gear_ratio


def deliverable_torque(torque: float, speed: float, motor: MotorParams) -> float:
    """The part of a torque command ``torque`` (N·m at the hinge) that a driver at ±supply can
    deliver at hinge rate ``speed`` (rad/s): clipped to Kt (±V − Ke ω)/R, the motor's
    electromagnetic torque at the supply's limits (the gearbox friction is the model's own)."""
    emf = motor.back_emf * speed
    gain = motor.torque_constant / motor.resistance
    return min(max(torque, gain * (-motor.supply_voltage - emf)), gain * (motor.supply_voltage - emf))


def hinge_rates_matrix(params: MipParams) -> np.ndarray:
    """S (2×6): the wheel hinge rates relative to the chassis, [right, left] in rad/s, from the
    paper state [x, ẋ, ψ, ψ̇, φ, φ̇]: (ẋ ± l ψ̇)/R − φ̇ (rolling without slip)."""
    S = np.zeros((2, 6))
    S[:, 1] = 1.0 / params.R
    S[:, 3] = np.array([1.0, -1.0]) * params.l / params.R
    S[:, 5] = -1.0
    return S


def wheel_torque_terms(true: MotorParams, board: MotorParams) -> tuple[float, float]:
    """(gain, damping): the hinge torque (N·m) of the ``true`` motor for a torque command T
    (:func:`current_command`) is ``gain·T − damping·ω`` at hinge rate ω (rad/s), while the
    supply lasts; damping is the friction."""
    return true.torque_constant / board.torque_constant, true.friction
