"""``weaving-cosim drive``: open-loop drive of the X1 bicycle model with a printed summary."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("drive", help="open-loop drive of the X1 model (constant steering and force)",
                       description="Integrate the X1 dynamic bicycle model (Fiala tires, RK4 at 100 Hz) "
                                   "with constant inputs and print a summary.")
    p.add_argument("--speed", type=float, default=20.0, help="initial forward speed Ux [m/s] (default 20)")
    p.add_argument("--steer", type=float, default=0.02, help="steering angle delta [rad] (default 0.02)")
    p.add_argument("--force", type=float, default=None,
                   help="longitudinal force Fx [N] (default: the drag at the initial speed)")
    p.add_argument("--duration", type=float, default=5.0, help="duration [s] (default 5)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..vehicles import X1, Bicycle, simulate
    from ..vehicles.bicycle import resistance

    if not args.speed > 0:
        raise ValueError(f"--speed must be > 0 m/s, got {args.speed}")
    if not args.duration > 0:
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    model = Bicycle(X1)
    fx = resistance(args.speed, X1.packed()) if args.force is None else args.force
    control = model.clip_control([args.steer, fx], args.speed)
    dt = 0.01
    traj = simulate(model.derivative, [0.0, 0.0, 0.0, args.speed, 0.0, 0.0], dt, round(args.duration / dt), control)
    x, y, psi, ux, uy, r = traj[-1]
    deriv = model.derivative(traj[-1], control)
    a_lat = deriv[4] + r * ux
    r_linear = ux * control[0] / (X1.wheelbase + X1.understeer_gradient() * ux**2)
    print(f"X1 open-loop drive: {args.duration:g} s, delta = {control[0]:.4f} rad, Fx = {control[1]:.0f} N")
    print(f"  final position     x = {x:9.2f} m, y = {y:8.2f} m, heading = {np.degrees(psi):7.2f} deg")
    print(f"  final velocity     Ux = {ux:6.2f} m/s, Uy = {uy:6.3f} m/s, r = {r:7.4f} rad/s")
    print(f"  lateral accel      {a_lat:6.3f} m/s^2;  sideslip {np.degrees(np.arctan2(uy, ux)):6.3f} deg")
    print(f"  linear-model r_ss  {r_linear:7.4f} rad/s (understeer gradient "
          f"{X1.understeer_gradient() * 1e3:.3f} mrad/(m/s^2))")
    return 0
