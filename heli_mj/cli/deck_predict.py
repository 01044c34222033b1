"""`heli-mj deck-predict`: how well a deck predictor predicts the deck from the ship data link.

Feeds the predictor a deck record through the link's noise and latency, lets it observe for
`--observe` seconds, then predicts 1..10 s ahead every second for `--duration` seconds and
prints the normalised RMS error per degree of freedom and horizon and the coverage of the
+-2 sigma band (`heli_mj.estimation.deck.evaluate`).
"""

from __future__ import annotations

from pathlib import Path

from heli_mj.cli.common import emit, finite, int_arg, refuse_stray
from heli_mj.errors import ConfigError

DECKS = ("sinusoid", "seastate")
# observation and evaluation spans (s) per deck: eq. 6.1 is judged after 20 s of observation
DEFAULT_OBSERVE = {"sinusoid": 20.0, "seastate": 120.0}
DEFAULT_DURATION = {"sinusoid": 10.0, "seastate": 300.0}


# the sea-state deck's options -> `DeckSpec` fields (refused on eq. 6.1's deck)
_SEA_OPTIONS = (("--sea-state", "sea_state", "sea_state"), ("--ship", "ship", "ship"),
                ("--wave-heading", "wave_heading", "heading_deg"))


def _deck_spec(args):
    """The deck as `DeckSpec` (its defaults for the sea-state options not given), the seed
    the link's and the waves'."""
    from heli_mj.missions.scenario import DeckSpec

    given = {field: getattr(args, opt) for _, opt, field in _SEA_OPTIONS
             if getattr(args, opt) is not None}
    return DeckSpec(model=args.deck, seed=args.seed, **given)


def cmd_deck_predict(args) -> int:
    from heli_mj.estimation.deck import make_predictor
    from heli_mj.estimation.deck.evaluate import evaluate
    from heli_mj.sensing.ship_link import ShipLinkConfig

    if args.plot is not None and not args.plot.endswith(".png"):
        raise ConfigError(f"--plot {args.plot}: the file name must end in .png")
    if args.plot is not None and not Path(args.plot).resolve().parent.is_dir():
        raise ConfigError(f"--plot {args.plot}: folder {Path(args.plot).parent} does not exist")
    if args.deck != "seastate":
        refuse_stray([flag for flag, opt, _ in _SEA_OPTIONS if getattr(args, opt) is not None],
                     "a sea-state deck", "add --deck seastate")
    spec = _deck_spec(args)
    deck = spec.build()
    link = ShipLinkConfig(seed=args.seed)
    predictor = make_predictor(args.predictor, deck=deck, link=link)
    observe = args.observe if args.observe is not None else DEFAULT_OBSERVE[args.deck]
    duration = args.duration if args.duration is not None else DEFAULT_DURATION[args.deck]
    r = evaluate(deck, predictor, link, observe_s=observe, duration_s=duration)
    r["deck"] = args.deck if args.deck == "sinusoid" else f"seastate {spec.sea_state}"
    if args.deck == "seastate":
        r["ship"], r["wave_heading_deg"] = spec.ship, spec.heading_deg
    r["seed"] = args.seed
    if args.plot is not None:
        from heli_mj.io.deck_prediction_plot import plot_prediction_error

        plot_prediction_error(r, args.plot)
        r["plot"] = args.plot
    emit(args, r, _human(r))
    return 0


def _human(r: dict) -> str:
    hs = r["horizons_s"]
    lines = [f"{r['predictor']} on the {r['deck']} deck: {r['observe_s']:g} s observed, "
             f"{r['n_predictions']} predictions over {r['duration_s']:g} s "
             f"(link {r['link']['rate_hz']:g} Hz, {1000 * r['link']['latency_s']:g} ms)",
             "nRMSE      " + " ".join(f"{h:>6g}s" for h in hs) + "   +-2sigma@5s"]
    i5 = hs.index(5.0) if 5.0 in hs else None
    for d in r["dofs"]:
        vals = " ".join("    nan" if v is None else f"{v:7.3f}" for v in r["nrmse"][d])
        cov = "" if i5 is None else f"   {100 * r['coverage_2sigma'][d][i5]:5.1f} %"
        lines.append(f"{d:9s}  {vals}{cov}")
    if "plot" in r:
        lines.append(f"  plot: {r['plot']}")
    return "\n".join(lines)


def register(add) -> None:
    """Add `deck-predict` through `add(name, func, help) -> subparser`."""
    from heli_mj.estimation.deck import PREDICTORS
    from heli_mj.world.seastate import SHIPS

    p = add("deck-predict", cmd_deck_predict,
            "score a deck predictor on a deck record seen through the ship data link",
            heli_params=False, needs_mujoco=False)
    p.add_argument("--deck", choices=DECKS, default="sinusoid",
                   help="eq. 6.1 (sinusoid) or a JONSWAP sea-state ship (seastate)")
    p.add_argument("--sea-state", type=int, choices=(3, 4, 5), default=None,
                   help="WMO sea state of the seastate deck (default 4)")
    p.add_argument("--ship", choices=tuple(SHIPS), default=None,
                   help="seastate deck: the ship the pad rides on (default patrol)")
    p.add_argument("--wave-heading", type=finite("--wave-heading", -360.0, 360.0),
                   default=None, help="seastate deck: wave heading relative to the ship, deg "
                   "(default 150: waves 30 deg on the port bow)")
    p.add_argument("--predictor", choices=PREDICTORS, default="ar")
    p.add_argument("--seed", type=int_arg("--seed", 0), default=0,
                   help="seed of the link's noise and of the sea state's waves")
    p.add_argument("--observe", type=finite("--observe", 0.0, 3600.0, open_lo=True),
                   default=None, help="observation before the first prediction, s (default "
                   + ", ".join(f"{k} {v:g}" for k, v in DEFAULT_OBSERVE.items()) + ")")
    p.add_argument("--duration", type=finite("--duration", 0.0, 3600.0, open_lo=True),
                   default=None, help="span of prediction times, s (default "
                   + ", ".join(f"{k} {v:g}" for k, v in DEFAULT_DURATION.items()) + ")")
    p.add_argument("--plot", metavar="PATH.png", help="error against horizon")
