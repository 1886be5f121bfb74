"""Gravity compensation: the pedal floats where you leave it.

    python examples/gravity_compensation.py [--url sim://right] [--seconds 3]

Teaches: ``platform.dynamics.gravity(q)`` (the Pinocchio model's g(q)),
``command_force(F, gravity=True)`` (J^T F + g(q)), the effort ramp after
``enable()`` and the safety supervisor's thermal budget read-out
(``platform.safety_status()``).  First with compensation the pitch holds,
then without it the pedal falls onto its stop (the velocity threshold may
trip: effort off + brake, reported in ``state.faults``).
"""

from __future__ import annotations

import argparse

import numpy as np

import footpad


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="sim://right?homed=1", help="platform URL (default sim://right?homed=1)")
    parser.add_argument("--seconds", type=float, default=3.0, help="run time [s of platform time]")
    args = parser.parse_args()
    np.set_printoptions(precision=4, suppress=True)

    with footpad.open(args.url) as platform:
        if not platform.read().homed[:3].all():
            print(platform.home())
        platform.center(enable=True)
        q_start = platform.read().q.copy()
        print(f"centred at q={q_start[:3]}, g(q)={platform.dynamics.gravity(q_start)[:3]} [N, N, Nm]")
        n = max(2, int(round(args.seconds / platform.period)))
        for k in range(n):
            s = platform.read()
            compensate = k < n // 2
            platform.command_force([0.0, 0.0, 0.0], gravity=compensate)
            platform.step()
            if k in (0, n // 4, n // 2 - 1, n // 2 + n // 8, n - 1):
                print(f"t={s.t:6.3f} s  gravity={'on ' if compensate else 'off'}  theta={np.degrees(s.q[2]):7.2f} deg  "
                      f"dtheta={s.dq[2]:+.3f} rad/s  effort={s.effort[:3]}  mode={s.mode.value}  "
                      f"faults={[str(f) for f in s.faults] or 'none'}")
            if s.faults:
                break
        status = platform.safety_status() if hasattr(platform, "safety_status") else {}
        if status:
            print(f"thermal budget used per joint: {status['thermal'][:3]}")
    print("closed (zero effort)")


if __name__ == "__main__":
    main()
