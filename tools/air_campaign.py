"""A small campaign of the `realistic_air` preset over wind over deck x turbulence level: each
cell flies the same deck phases (dt_pf of Table 7.1, a subset), with a seed per landing, and
reports the safe rate with its Wilson 95 % interval and the failure causes. Prints JSON.

    nice -n 10 python tools/air_campaign.py [--wod 0,5,10,15] [--turbulence light,moderate]
        [--dt-pf 0,2,4] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

from heli_mj.campaign.stats import failure_causes, wilson_interval
from heli_mj.missions.landing import land
from heli_mj.missions.presets import preset
from heli_mj.workers import process_pool


def _one(job: tuple) -> dict:
    wod, level, dt_pf, seed = job
    cfg = preset("realistic_air", dt_pf=dt_pf, seed=seed,
                 air_overrides={"wind_over_deck": wod, "turbulence": level})
    try:
        r = land(cfg)
    except Exception as e:  # noqa: BLE001 - a failed row is a result of the campaign
        r = {"error": f"{type(e).__name__}: {e}", "safe": False, "success": False}
    row = {"input": {"landing": cfg.to_dict()}, "result": r}
    return {"wod": wod, "turbulence": level, "dt_pf": dt_pf, "seed": seed,
            "safe": bool(r.get("safe")), "success": bool(r.get("success")),
            "causes": failure_causes(row),
            **{k: r.get(k) for k in ("v_norm", "v_par", "s_e", "alpha_e_deg")}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wod", default="0,5,10,15")
    ap.add_argument("--turbulence", default="light,moderate")
    ap.add_argument("--dt-pf", default="0,2,4")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    wods = [float(v) for v in args.wod.split(",")]
    levels = args.turbulence.split(",")
    dts = [float(v) for v in args.dt_pf.split(",")]
    jobs = [(w, lv, dt, i) for w in wods for lv in levels for i, dt in enumerate(dts)]
    ex = process_pool(args.workers) if args.workers > 1 else None
    try:
        rows = list((ex.map if ex else map)(_one, jobs))
    finally:
        if ex is not None:
            ex.shutdown()
    cells = []
    for w in wods:
        for lv in levels:
            rs = [r for r in rows if r["wod"] == w and r["turbulence"] == lv]
            k = sum(r["safe"] for r in rs)
            lo, hi = wilson_interval(k, len(rs))
            cells.append({"wod": w, "turbulence": lv, "safe": k, "n": len(rs),
                          "wilson95": [lo, hi],
                          "causes": dict(Counter(c for r in rs for c in r["causes"]))})
    k = sum(r["safe"] for r in rows)
    print(json.dumps({"cells": cells, "safe": k, "n": len(rows),
                      "wilson95": list(wilson_interval(k, len(rows))), "rows": rows}))


if __name__ == "__main__":
    main()
