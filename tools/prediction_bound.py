"""Information bounds for `heli-mj deck-predict` (issue #13's prediction goals): how well ANY
predictor could predict the deck from the ship data link, printed as one JSON object.

1. eq. 6.1 (`SinusoidDeck`): the Cramer-Rao bound (`bounds.sinusoid_crlb`) per degree of
   freedom after 20 s and 60 s of observation, as deck-predict scores it (a prediction every
   1 s for 10 s, horizons 1, 2, 5, 10 s), each DOF with its link channels (value and rate);
   frequency known, and unknown; and, for heave and surge, with eq. 6.1's phase (shared by
   every DOF and measured almost exactly by the angles) and mean known as well.
2. sea states 3-5 on the patrol ship and the frigate, default wave heading: the Wiener bound
   (`bounds.wiener_prediction_error`) for the pad's heave and the roll, from the ensemble
   spectrum of the model (`bounds.seastate_spectrum`), noise-free, with the link's noise on
   the value, and with the value and its rate both observed; horizons 1, 2, 5, 10 s after the
   newest sample deck-predict holds (the link's latency rounded up to its sample clock).
   At sea state 4, checked against Welch spectra of long noise-free records of the deck's
   pad motion (the exact, nonlinear pad heave) over many wave seeds.

Usage: python tools/prediction_bound.py [--welch-seeds N] [--predictor-seeds M]
(--welch-seeds 0 skips the Welch check; --predictor-seeds M also scores the harmonic predictor
on eq. 6.1 over M link seeds, the expected error beside the bound)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.signal import welch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from heli_mj.cli.deck_predict import DEFAULT_DURATION, DEFAULT_OBSERVE  # noqa: E402
from heli_mj.estimation.deck.bounds import (  # noqa: E402
    seastate_spectrum,
    sinusoid_crlb,
    wiener_prediction_error,
)
from heli_mj.estimation.deck.evaluate import DEFAULT_HORIZONS  # noqa: E402
from heli_mj.missions.scenario import DeckSpec  # noqa: E402
from heli_mj.sensing.ship_link import ShipLinkConfig  # noqa: E402
from heli_mj.serde import config_to_dict  # noqa: E402
from heli_mj.world.seastate import SHIPS, sea_state  # noqa: E402

HORIZONS = (1.0, 2.0, 5.0, 10.0)
DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
GOALS = {"eq61_10s": 0.01, "ss4_5s": 0.2, "ss4_10s": 0.4}
FREQS = np.linspace(0.0, 6.0, 60001)  # rad/s: the sea decks' spectra vanish above 4 w_p


def _r(x, n: int = 5):
    return [round(float(v), n) for v in x]


def eq61(link: ShipLinkConfig) -> dict:
    deck = DeckSpec(model="sinusoid").build()
    amps = list(deck.scale * np.asarray(deck.amp_position)) + list(
        deck.scale * np.asarray(deck.amp_euler))
    std = link.noise_std  # rows: position, euler, velocity, omega
    duration = DEFAULT_DURATION["sinusoid"]
    out: dict = {"duration_s": duration, "stride_s": 1.0, "horizons_s": list(HORIZONS),
                 "note": "angle rates: the body-rate noise taken as the Euler rate's (exact "
                         "at level attitude)"}
    for observe in (DEFAULT_OBSERVE["sinusoid"], 60.0):
        # the motion's RMS as evaluate() takes it: the record at 10 Hz to the last target
        t_rec = np.arange(0.0, observe + duration + max(DEFAULT_HORIZONS) + 1e-9, 0.1)
        per: dict = {}
        for j, dof in enumerate(DOFS):
            amp = float(amps[j])
            sv = float(std[0 if j < 3 else 1][j % 3])
            sr = float(std[2 if j < 3 else 3][j % 3])
            rms = float(np.std(amp * np.sin(deck.omega * (t_rec - deck.dt_pf))))
            kw = dict(amplitude=amp, omega=deck.omega, noise_std=sv, rate_noise_std=sr,
                      rate_hz=link.rate_hz, latency_s=link.latency_s, observe_s=observe,
                      duration_s=duration, horizons_s=HORIZONS,
                      phase=-deck.omega * deck.dt_pf, motion_rms=rms)
            known = sinusoid_crlb(**kw)
            row = {"amplitude": amp, "noise_std": sv, "rate_noise_std": sr,
                   "motion_rms": round(rms, 5), "n_samples": known["n_samples"],
                   "omega_known": _r(known["nrmse"], 5),
                   "omega_unknown": _r(sinusoid_crlb(**kw, omega_known=False)["nrmse"], 5)}
            if dof in ("surge", "heave"):
                row["phase_known"] = _r(sinusoid_crlb(**kw, phase_known=True)["nrmse"], 5)
                row["phase_and_mean_known"] = _r(sinusoid_crlb(
                    **kw, phase_known=True, mean_known=True)["nrmse"], 5)
            per[dof] = row
        out[f"observe_{observe:g}s"] = per
    return out


def _lag(link: ShipLinkConfig) -> float:
    """How old the newest sample held at a whole-second prediction time is: the latency
    rounded up to the link's sample clock."""
    return math.ceil(link.latency_s * link.rate_hz - 1e-9) / link.rate_hz


def _channels(link: ShipLinkConfig) -> dict[str, tuple[float, float]]:
    std = link.noise_std
    # the link's heave is the pad's NED z with the position noise (not the ship's heave plus
    # a lever arm through the noisy angles); roll rate ~ the body rate p (small angles)
    return {"heave": (float(std[0][2]), float(std[2][2])),
            "roll": (float(std[1][0]), float(std[3][0]))}


def seastates(link: ShipLinkConfig, welch_seeds: int) -> dict:
    lag = _lag(link)
    dt = 1.0 / link.rate_hz
    hz = [h + lag for h in HORIZONS]
    out: dict = {"dt_s": dt, "lag_s": lag, "horizons_s": list(HORIZONS),
                 "heading_deg": DeckSpec().heading_deg}
    chans = _channels(link)
    for ship in SHIPS:
        for ss in (3, 4, 5):
            deck = sea_state(ss, heading_deg=DeckSpec().heading_deg, seed=0, ship=ship)
            row: dict = {}
            for dof, spec_dof in (("heave", "pad_heave"), ("roll", "roll")):
                sv, sr = chans[dof]
                S = seastate_spectrum(deck, spec_dof, FREQS)
                free = wiener_prediction_error(FREQS, S, dt, hz)
                one = wiener_prediction_error(FREQS, S, dt, hz, noise_var=sv**2)
                two = wiener_prediction_error(FREQS, S, dt, hz, noise_var=sv**2,
                                              rate_noise_var=sr**2)
                entry = {"rms": round(math.sqrt(one["variance"]), 5),
                         "noise_std": sv, "rate_noise_std": sr,
                         "noise_free": _r(free["nrmse"]),
                         "value_noise": _r(one["nrmse"]),
                         "value_and_rate": _r(two["nrmse"])}
                if welch_seeds > 0 and ss == 4:
                    entry["welch"] = _welch_check(ss, ship, dof, welch_seeds, dt, hz, sv, sr)
                row[dof] = entry
            out[f"{ship} ss{ss}"] = row
    return out


def _welch_check(ss: int, ship: str, dof: str, seeds: int, dt: float, hz: list[float],
                 sv: float, sr: float) -> dict:
    """The bound from Welch spectra of 2000 s noise-free records of the deck's pad motion
    (25 Hz, 328 s Hann segments), averaged over `seeds` wave seeds: the line spectra of single
    records smoothed into the ensemble's density (few seeds leave it lumpy, and a lumpy
    spectrum is more predictable: 4 seeds of 4000 s give a bound ~15 % lower)."""
    t = np.arange(0.0, 2000.0, dt)
    acc = None
    for seed in range(seeds):
        d = sea_state(ss, heading_deg=DeckSpec().heading_deg, seed=seed, ship=ship)
        pos, eul = d.pad_motion(t)[:2]
        x = pos[:, 2] if dof == "heave" else eul[:, 0]
        fh, p = welch(x, fs=1.0 / dt, nperseg=2**13)
        acc = p if acc is None else acc + p
    w, S = 2.0 * np.pi * fh, acc / seeds / (2.0 * np.pi)  # one-sided per rad/s
    one = wiener_prediction_error(w, S, dt, hz, noise_var=sv**2)
    two = wiener_prediction_error(w, S, dt, hz, noise_var=sv**2, rate_noise_var=sr**2)
    return {"seeds": seeds, "rms": round(math.sqrt(one["variance"]), 5),
            "value_noise": _r(one["nrmse"]), "value_and_rate": _r(two["nrmse"])}


def predictor_check(link: ShipLinkConfig, seeds: int, name: str = "harmonic") -> dict:
    """deck-predict's nRMSE of `name` on eq. 6.1 (20 s and 60 s observed) over link seeds
    0..seeds-1, RMS over the seeds per horizon: the expected error the bound is for (one
    seed's 11 predictions share one estimate, so a single seed's figure scatters widely)."""
    from heli_mj.estimation.deck import make_predictor
    from heli_mj.estimation.deck.evaluate import evaluate

    deck = DeckSpec(model="sinusoid").build()
    out: dict = {"predictor": name, "seeds": seeds}
    for observe in (DEFAULT_OBSERVE["sinusoid"], 60.0):
        acc: dict[str, list[list[float]]] = {"surge": [], "heave": []}
        for seed in range(seeds):
            cfg = dataclasses.replace(link, seed=seed)
            r = evaluate(deck, make_predictor(name, link=cfg), cfg, observe_s=observe,
                         duration_s=DEFAULT_DURATION["sinusoid"])
            for dof, rows in acc.items():
                rows.append([r["nrmse"][dof][r["horizons_s"].index(h)] for h in HORIZONS])
        out[f"observe_{observe:g}s"] = {
            dof: {"rms_over_seeds": _r(np.sqrt(np.mean(np.square(rows), axis=0))),
                  "seed0": _r(rows[0]),
                  "range_at_10s": _r([min(x[-1] for x in rows), max(x[-1] for x in rows)])}
            for dof, rows in acc.items()}
    return out


def _verdict(bound: float, goal: float) -> str:
    """The goal against a bound computed to a few per cent (grid, spectrum estimate)."""
    if bound > 1.05 * goal:
        return "unreachable (bound above the goal)"
    if bound >= 0.95 * goal:
        return "at the bound (within 5 %): unreachable in practice"
    return "not excluded (bound below the goal)"


def verdicts(e: dict, s: dict) -> list[str]:
    i10, i5 = HORIZONS.index(10.0), HORIZONS.index(5.0)
    lines = []
    for dof in ("surge", "heave"):
        b = e["observe_20s"][dof]["omega_known"][i10]
        lines.append(f"eq. 6.1 {dof} at 10 s after 20 s: bound {b:.4f} (w known) vs goal "
                     f"{GOALS['eq61_10s']}: " + _verdict(b, GOALS["eq61_10s"]))
    for ship in SHIPS:
        for dof in ("heave", "roll"):
            v = s[f"{ship} ss4"][dof]["value_and_rate"]
            for i, goal in ((i5, GOALS["ss4_5s"]), (i10, GOALS["ss4_10s"])):
                lines.append(f"sea state 4 {ship} {dof} at {HORIZONS[i]:g} s: bound "
                             f"{v[i]:.3f} vs goal {goal}: " + _verdict(v[i], goal))
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--welch-seeds", type=int, default=32,
                    help="wave seeds of the Welch check at sea state 4 (0: skip it)")
    ap.add_argument("--predictor-seeds", type=int, default=0,
                    help="also score the harmonic predictor on eq. 6.1 over this many link "
                    "seeds (0: skip; ~0.5 s a seed)")
    args = ap.parse_args(argv)
    for flag, v in (("--welch-seeds", args.welch_seeds),
                    ("--predictor-seeds", args.predictor_seeds)):
        if v < 0:
            ap.error(f"{flag} {v}: must be >= 0")
    link = ShipLinkConfig()
    e = eq61(link)
    if args.predictor_seeds:
        e["measured"] = predictor_check(link, args.predictor_seeds)
    s = seastates(link, args.welch_seeds)
    print(json.dumps({"link": config_to_dict(link), "goals": GOALS, "eq61": e,
                      "seastate": s, "verdicts": verdicts(e, s)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
