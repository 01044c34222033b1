"""Confirm the cascade's delay margin in MuJoCo: hover in still air through the realistic
actuators (rate limits, saturation, the 0.12 s flapping lag) from 0.2 m off the hold point,
with the transport delay raised tick by tick (4 ms at 250 Hz) until the hover no longer
settles. Prints JSON: per delay, the position error over the last 10 s, and the first delay
that does not settle, beside the linear loop-break figure.

    nice -n 10 python tools/delay_margin_mujoco.py [--cascade realistic|realistic_air|thesis]

`realistic_air` is the redesigned cascade with realistic_air's thrust observer on the
collective (`CascadeConfig.thrust_observer_hz`), fed the scene's accelerometer; its copy of
the servos keeps the nominal 16 ms delay while the rotor's is raised (what a margin is: a
delay the pilot does not know of). The linear figure is the cascade's without the observer
(the linear loop-break analysis has no accelerometer path).
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from heli_mj.control.cascade import REALISTIC_CASCADE, CascadeConfig
from heli_mj.control.margins import broken_loop, critical_delay
from heli_mj.missions.hover import HoverConfig, hover
from heli_mj.missions.presets import preset
from heli_mj.model.actuators import DELAY, ActuatorConfig, ActuatorsConfig
from heli_mj.model.params import HeliParams

TICK = 0.004
SETTLED_M = 0.02  # the 0.28 m start error decays below this over the last 10 s


def settles(delay: float, cascade: CascadeConfig) -> tuple[bool, float | None]:
    r = hover(HoverConfig(duration=10.0, settle_s=20.0, offset=(0.2, 0.2, 0.0),
                          deck_scale=0.0, actuators=ActuatorsConfig("realistic", delay),
                          cascade=cascade),
              observer_actuators=ActuatorConfig.realistic(delay=DELAY))
    if r["diverged"]:
        return False, None
    err = float(r["position_max_m"])
    return err < SETTLED_M, err


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cascade", choices=("realistic", "realistic_air", "thesis"),
                    default="realistic")
    args = ap.parse_args()
    cas = {"realistic": REALISTIC_CASCADE, "thesis": CascadeConfig(),
           "realistic_air": dataclasses.replace(
               REALISTIC_CASCADE,
               thrust_observer_hz=preset("realistic_air").cascade.thrust_observer_hz)
           }[args.cascade]
    linear = critical_delay(broken_loop(HeliParams(), dataclasses.replace(
        cas, thrust_observer_hz=0.0)), lag=REALISTIC_CASCADE.flap_lag)
    rows = []
    lo, hi = 0, None  # ticks: lo settles, hi does not
    k = 4
    while hi is None and k <= 60:  # coarse: 16 ms steps up to 240 ms
        ok, err = settles(k * TICK, cas)
        rows.append({"delay_s": k * TICK, "settles": ok, "max_error_last_10s_m": err})
        if ok:
            lo, k = k, k + 4
        else:
            hi = k
    while hi is not None and hi - lo > 1:  # bisect to the tick
        mid = (lo + hi) // 2
        ok, err = settles(mid * TICK, cas)
        rows.append({"delay_s": mid * TICK, "settles": ok, "max_error_last_10s_m": err})
        lo, hi = (mid, hi) if ok else (lo, mid)
    print(json.dumps({"cascade": args.cascade, "linear_critical_delay_s": linear,
                      "mujoco_first_unsettled_delay_s": None if hi is None else hi * TICK,
                      "mujoco_last_settled_delay_s": lo * TICK if lo else None,
                      "rows": sorted(rows, key=lambda r: r["delay_s"])}))


if __name__ == "__main__":
    main()
