"""`heli-mj hover`: station keeping 2 m over the pad in the chosen air, through the chosen
actuators; position RMS and maximum, input usage."""

from __future__ import annotations

from heli_mj.cli.common import (
    add_config_options,
    config_overrides,
    emit,
    given_overrides,
    params,
)


def hover_config(args):
    """The HoverConfig of `--config`, `--preset` (its air and actuators) and the flags given
    (defaults < preset < scenario file's [hover] < flags)."""
    from heli_mj.cli.common import scenario

    hv = config_overrides(args, "hover_")
    air = given_overrides(args, "hair_")
    act = given_overrides(args, "hact_")
    if air:
        hv["air"] = air
    if act:
        hv["actuators"] = act
    return scenario(args, hover=hv).hover


def cmd_hover(args) -> int:
    from heli_mj.missions.hover import hover
    from heli_mj.missions.hover_config import GOAL_RMS_M

    cfg = hover_config(args)
    r = hover(cfg, params(args))
    a = cfg.air
    where = (f"turbulence {a.turbulence}, wind over deck {a.wind_over_deck:g} m/s from "
             f"{a.wind_direction:g} deg, ground effect {a.ground_effect}, rotor inflow "
             f"{a.rotor_inflow}, actuators {cfg.actuators.mode} ({r['cascade']} cascade)")
    if r["diverged"]:
        human = f"hover DIVERGED {r['diverged_reason']}\n  {where}"
    else:
        i = r["inputs"]
        human = (f"hover {cfg.height:g} m over the pad, {cfg.duration:g} s after {cfg.settle_s:g}"
                 f" s settling: position RMS {r['position_rms_m']:.3f} m (N/E/D "
                 f"{' / '.join(f'{v:.3f}' for v in r['position_rms_axes_m'])}), max "
                 f"{r['position_max_m']:.3f} m, goal RMS <= {GOAL_RMS_M:g} m "
                 f"{'met' if r['goal_met'] else 'NOT met'}\n"
                 f"  inputs: a RMS {i['a_rms_deg']:.2f} deg (max {i['a_max_deg']:.2f}), b RMS "
                 f"{i['b_rms_deg']:.2f} deg (max {i['b_max_deg']:.2f}), T_M "
                 f"{i['T_M_range_N'][0]:.1f}..{i['T_M_range_N'][1]:.1f} N (std "
                 f"{i['T_M_std_N']:.1f}), T_T {i['T_T_range_N'][0]:.2f}.."
                 f"{i['T_T_range_N'][1]:.2f} N\n  {where}")
    emit(args, r, human)
    return 0


def register(add) -> None:
    """Add `hover` through `add(name, func, help) -> subparser`."""
    from heli_mj.missions.hover_config import HoverConfig
    from heli_mj.missions.presets import PRESETS
    from heli_mj.model.actuators import ActuatorsConfig
    from heli_mj.world.air_config import AirConfig

    p = add("hover", cmd_hover, "station keeping over the pad in wind, turbulence and "
            "ground effect, through realistic actuators")
    p.add_argument("--config", metavar="FILE.toml",
                   help="scenario file: its [hover] table (`heli-mj config --defaults` prints "
                        "it); the options given here override it")
    p.add_argument("--preset", choices=PRESETS, default=None,
                   help="air and actuators of a named configuration (default: the scenario "
                        "file's, else thesis: still air, ideal actuators)")
    p.set_defaults(default_preset="thesis")
    add_config_options(p, HoverConfig, ("height", "duration", "settle_s", "seed",
                                        "deck_scale"), prefix="hover_")
    add_config_options(p, AirConfig, ("turbulence", "wind_over_deck", "wind_direction",
                                      "ground_effect", "rotor_inflow"), prefix="hair_",
                       unset=True)
    add_config_options(p, ActuatorsConfig, ("mode", "delay"), prefix="hact_", unset=True)
