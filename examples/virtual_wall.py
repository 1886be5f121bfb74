"""Render a virtual wall with the foot pushing into it, and watch the supervisor.

    python examples/virtual_wall.py [--url sim://right] [--seconds 3]

Teaches: a user-side haptic effect (a stiff spring-damper wall on d2 at
+50 mm) commanded every cycle, the simulated foot (``platform.foot``, twin
only) pushing the pedal into it, and the supervisor's own safety walls near
the hard stops.  Each print shows the requested and the applied effort and
``limits_active``: ``peak:d2`` / ``thermal:d2`` (ratings and I^2 t budget),
``wall:d2`` (the safety wall), ``ramp`` (just enabled).
"""

from __future__ import annotations

import argparse

import numpy as np

import footpad


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="sim://right?homed=1", help="platform URL (default sim://right?homed=1)")
    parser.add_argument("--seconds", type=float, default=3.0, help="how long to run [s of platform time]")
    parser.add_argument("--wall", type=float, default=0.05, help="wall position on d2 [m]")
    parser.add_argument("--stiffness", type=float, default=3000.0, help="wall stiffness [N/m]")
    args = parser.parse_args()
    np.set_printoptions(precision=3, suppress=True)

    with footpad.open(args.url) as platform:
        if not platform.read().homed[:3].all():
            print(platform.home())
        platform.enable()
        foot = getattr(platform, "foot", None)  # the twin's operator foot; hardware has a real one
        n = max(1, int(round(args.seconds / platform.period)))
        for k in range(n):
            t = k * platform.period
            if foot is not None and k == int(0.5 / platform.period):
                # push the pedal toward +x (d2): 12 N from 0.5 s on
                foot.push([12.0, 0.0, 0.0])
            s = platform.read()
            tau = platform.dynamics.gravity(s.q)  # hold the pitch against gravity
            tau[3:] = 0.0
            pen = s.q[1] - args.wall
            if pen > 0:  # inside the user's wall: spring-damper pushing back
                tau[1] += -args.stiffness * pen - 30.0 * max(s.dq[1], 0.0)
            tau[0] += -200.0 * s.q[0] - 30.0 * s.dq[0]  # keep d1 near 0
            platform.command_effort(tau)
            platform.step()
            if k % max(1, n // 10) == 0:
                print(f"t={t:5.2f} s  d2={1e3 * s.q[1]:7.2f} mm  requested d2={s.effort_requested[1]:7.2f} N  "
                      f"applied d2={s.effort[1]:7.2f} N  limits={s.limits_active}")
        s = platform.read()
        print(f"final d2 {1e3 * s.q[1]:.2f} mm (wall at {1e3 * args.wall:.0f} mm), faults: {s.faults or 'none'}")
    print("closed (zero effort)")


if __name__ == "__main__":
    main()
