"""Read the state of a platform: open ``sim://right``, print what it measures.

    python examples/read_state.py [--url sim://right] [--seconds 1]

Teaches: ``footpad.open(url)`` as a context manager, ``read()`` and the
fields of :class:`footpad.PlatformState` (SI units, joint order d1, d2,
theta, phi, psi).  On the twin, ``step()`` advances one 1 ms control period;
on hardware the same loop runs at the device's rate.  Nothing is homed yet,
so the encoders read the displacement since power-up (zero) while the
passive roll/yaw potentiometers are absolute.
"""

from __future__ import annotations

import argparse

import numpy as np

import footpad


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="sim://right", help="platform URL (default sim://right)")
    parser.add_argument("--seconds", type=float, default=1.0, help="how long to read [s of platform time]")
    args = parser.parse_args()

    np.set_printoptions(precision=4, suppress=True)
    with footpad.open(args.url) as platform:
        print(f"opened {platform.url}: {platform.spec.name}, capabilities {platform.capabilities}")
        state = platform.read()
        print("first sample:")
        for name in ("t", "seq", "q", "dq", "tip", "wrench", "effort", "limit_switches", "homed", "mode"):
            print(f"  {name:15s} {getattr(state, name)}")
        period = platform.period
        n = max(1, int(round(args.seconds / period)))
        every = max(1, n // 5)
        for k in range(1, n + 1):
            platform.step()
            if k % every == 0:
                s = platform.read()
                print(f"t={s.t:6.3f} s  q={s.q}  tip={s.tip}  switches={s.limit_switches.astype(int)}")
    print("closed (zero effort)")


if __name__ == "__main__":
    main()
