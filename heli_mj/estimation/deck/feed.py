"""The deck predictor in the loop: the ship data link sampled on the loop's clock, its messages
fed to a predictor, and the prediction offered as a `DeckMotion` (`PredictedDeck`).

`DeckFeed` is a block observer of `heli_mj.sim.loop.Simulation`: after every control tick it
polls the link at the loop's time and hands the predictor what arrived (it needs no physics
step's sensors, so it never makes the loop step one by one). Before the flight,
`warm_up(t0)` feeds the record from `t0 - observe_s` to t0: the helicopter's "observe" phase
of thesis 6.2.3, extended by an optional observation before the run (the ship's motion
reference unit is on before the helicopter arrives).

Fed to the oracle (which reads nothing of a message but its time of validity) and tapped by
no one, the feed samples the link lazily: after a tick it only notes the loop's time, and the
messages owed are delivered, by one poll at that time, when anything reads the feed's
`latest`, `recent`, `z_min`, `n_messages`, `link`, `predictor` or `keep_s` (the link gives
the same messages however often it is polled; a thesis landing, perfect sensing and the
oracle, then samples no message after the warm-up unless a pilot or sink reads one).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck.base import DeckPrediction, DeckPredictor, NotReadyError, _all_f64
from heli_mj.estimation.deck.oracle import OraclePredictor
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig, ShipLinkMessage
from heli_mj.world.deck import (
    DeckMotion,
    DeckState,
    body_rates_rows,
    normal_up_rows,
    rotation_rows,
)

RECENT_S = 3.0  # seconds of received messages kept for the pilot's departure check


class DeckForecast:
    """A frozen prediction as a `DeckMotion`: the states at the grid `pred.times` (within 1e-9
    s) come from the prediction made when it was taken (each built when first asked for);
    other times are asked of the predictor then, once, and remembered. Taking a new forecast
    after new measurements gives a new object, so a planner's per-deck cache cannot serve
    stale states."""

    def __init__(self, predictor: DeckPredictor, pred: DeckPrediction):
        self.predictor = predictor
        self.prediction = pred
        self.t_valid = pred.t_valid
        self._states: dict[float, DeckState] = {}
        # `relative.planned_deck_state`'s last answer (its time's bits, the state): a control
        # tick asks it for one time up to three times (deck guard, pad tracking, press)
        self._taylor: tuple[str, DeckState] | None = None
        # the grid's times, to their index in the prediction (the last of equal keys)
        self._grid = {round(tk, 9): i for i, tk in enumerate(pred.times.tolist())}

    def state(self, t: float) -> DeckState:
        key = round(float(t), 9)
        s = self._states.get(key)
        if s is None:
            i = self._grid.get(key)
            s = (self.prediction.state(i) if i is not None
                 else self.predictor.predict(np.array([float(t)])).state(0))
            self._states[key] = s
        return s

    def plane_rows(self, times: list[float]) -> np.ndarray | None:
        """(n, 9) rows (normal_up, position, euler) of `state(t)` for each of `times`, when
        every time is on the grid (else None): the prediction's rows (what its states copy)
        and their normals in one compiled pass (`world.deck.normal_up_rows`), without
        building the states (a planner's deck samples)."""
        grid = self._grid
        idx = [grid.get(round(float(t), 9)) for t in times]
        pred = self.prediction
        if None in idx or not _all_f64(pred.position, pred.euler):
            return None
        i = np.array(idx, dtype=np.int64)
        out = np.empty((len(idx), 9))
        out[:, 3:6] = pred.position[i]
        out[:, 6:9] = pred.euler[i]
        normal_up_rows(pred.euler, i, out)
        return out

    def motion_rows(self, times: list[float]) -> tuple[np.ndarray, ...] | None:
        """(position, euler, velocity, euler_rate, normal_up, omega_world), each (n, 3), of
        `state(t)` for each of `times` when every time is on the grid (else None): the
        prediction's rows, their normals (`normal_up_rows`), and omega_world = R @ omega_body
        with R (`rotation_rows`) and omega_body (`body_rates_rows`) as a state computes them
        and the same 3 x 3 @ 3 matmul per sample, without building the states."""
        grid = self._grid
        idx = [grid.get(round(float(t), 9)) for t in times]
        pred = self.prediction
        if None in idx or not _all_f64(pred.position, pred.euler, pred.velocity,
                                       pred.euler_rate):
            return None
        i = np.array(idx, dtype=np.int64)
        euler, rates = pred.euler[i], pred.euler_rate[i]
        n_up = np.empty((len(idx), 3))
        normal_up_rows(pred.euler, i, n_up)
        omega_b = np.empty((len(idx), 3))
        body_rates_rows(euler, rates, omega_b)
        R = rotation_rows(euler)
        omega_w = np.array([Rk @ wk for Rk, wk in zip(R, omega_b, strict=True)])
        return pred.position[i], euler, pred.velocity[i], rates, n_up, omega_w


class PredictedDeck:
    """A `DeckMotion` whose `state(t)` is the predictor's current prediction: the drop-in for
    the true deck wherever a pilot or planner reads future deck states. `sigma(t)` is the
    predicted standard deviation of the six degrees of freedom (x, y, z, phi, theta, psi);
    `forecast(times)` a frozen prediction for a planner (the oracle's is the true deck
    itself); `latest` and `recent` the measurements received so far (from a `DeckFeed`)."""

    def __init__(self, predictor: DeckPredictor, feed: DeckFeed | None = None):
        self._predictor = predictor
        self.feed = feed
        truth = getattr(predictor, "deck", None)
        self.is_oracle = predictor.name == "oracle" and truth is not None
        self._truth = truth if self.is_oracle else None
        self.mean_position = getattr(truth, "mean_position", None) if self.is_oracle else None

    @property
    def predictor(self) -> DeckPredictor:
        """The predictor, fed every message arrived so far (the feed's, if any: what
        `DeckFeed.predictor` returns, its owed poll done here when one is owed)."""
        feed = self.feed
        if feed is None:
            return self._predictor
        if feed._t_owed is not None:
            feed._deliver_owed()
        return feed._predictor

    @property
    def ready(self) -> bool:
        # a lazy feed's oracle is ready without messages: none need delivering to say so
        if self.feed is not None and self.feed.lazy:
            return self._predictor.ready
        return self.predictor.ready

    @property
    def t_valid(self) -> float:
        return self.predictor.t_valid

    def state(self, t: float) -> DeckState:
        if self._truth is not None:  # the oracle's states are the truth's, whatever it read
            return self._truth.state(float(t))
        return self.predictor.predict(np.array([float(t)])).state(0)

    def states(self, times) -> list[DeckState]:
        return self.predictor.predict(times).states()

    def predict(self, times) -> DeckPrediction:
        """The predictor's `DeckPrediction` at `times` (raises NotReadyError before warm-up)."""
        return self.predictor.predict(times)

    def sigma(self, t: float) -> np.ndarray:
        """(6,) standard deviation of the predicted pose at t (zero for the oracle)."""
        return self.predictor.predict(np.array([float(t)])).pose_std[0]

    def forecast(self, times=None) -> DeckMotion:
        """A frozen prediction for a planner: the true deck for the oracle (bit for bit what
        the pilot read before predictors existed), else a `DeckForecast` on `times`."""
        if self._truth is not None:
            return self._truth
        t = np.array([], dtype=float) if times is None else np.atleast_1d(
            np.asarray(times, dtype=float))
        if not self.predictor.ready:
            raise NotReadyError(f"{self.predictor.name} predictor is not ready")
        if len(t) == 0:
            t = np.array([max(self.predictor.t_valid, 0.0)])
        return DeckForecast(self.predictor, self.predictor.predict(t))

    @property
    def latest(self) -> ShipLinkMessage | None:
        return None if self.feed is None else self.feed.latest

    def recent(self, since: float) -> list[ShipLinkMessage]:
        """Received messages valid at or after `since` (the newest `feed.keep_s` seconds
        kept)."""
        if self.feed is None:
            return []
        return [m for m in self.feed.recent if m.t_valid >= since]


class DeckFeed:
    """Block observer: polls the ship data link at the loop's clock after each tick and feeds
    the predictor (see the module docstring). `lazy` is True while the polls are deferred to
    the first reader (the oracle's feed before anything taps it)."""

    def __init__(self, deck: DeckMotion, predictor: DeckPredictor,
                 link: ShipLinkConfig | None = None, observe_s: float = 0.0,
                 t0: float = 0.0):
        if not (isinstance(observe_s, int | float) and math.isfinite(observe_s)
                and observe_s >= 0):
            raise ConfigError(f"observe_s={observe_s!r} must be a number >= 0 (s)")
        self.link_config = link if link is not None else ShipLinkConfig()
        self._link = ShipLink(deck, self.link_config, t_start=float(t0) - float(observe_s))
        self._predictor = predictor
        self.observe_s = float(observe_s)
        self._latest: ShipLinkMessage | None = None
        self._recent: deque[ShipLinkMessage] = deque()
        self._n_messages = 0
        self._keep_s = RECENT_S  # received messages kept this long (a pilot may ask for more)
        self._z_min = math.inf  # the highest the pad was measured (NED z is down), m
        self._taps: list[LinkTap] = []
        # the oracle's predictions read nothing of a message but its time of validity, which
        # `predictor` brings up to date: its messages may wait for their first reader
        self.lazy = type(predictor) is OraclePredictor
        self._t_owed: float | None = None  # lazy: the loop time the link is owed a poll at

    # the feed's state, every message owed delivered first
    @property
    def predictor(self) -> DeckPredictor:
        self._deliver_owed()
        return self._predictor

    @property
    def predictor_name(self) -> str:
        """The predictor's name (a reader that needs no message: none are delivered)."""
        return self._predictor.name

    @property
    def link(self) -> ShipLink:
        self._deliver_owed()
        return self._link

    @property
    def latest(self) -> ShipLinkMessage | None:
        """The newest message received."""
        self._deliver_owed()
        return self._latest

    @property
    def recent(self) -> deque[ShipLinkMessage]:
        """The messages received valid within `keep_s` of the newest, oldest first."""
        self._deliver_owed()
        return self._recent

    @property
    def n_messages(self) -> int:
        self._deliver_owed()
        return self._n_messages

    @property
    def z_min(self) -> float:
        """The highest the pad was measured (NED z is down), m; inf before any message."""
        self._deliver_owed()
        return self._z_min

    @z_min.setter
    def z_min(self, value: float) -> None:
        self._deliver_owed()  # the messages owed were measured before the value set
        self._z_min = float(value)

    @property
    def keep_s(self) -> float:
        """How long received messages are kept in `recent` (s)."""
        self._deliver_owed()
        return self._keep_s

    @keep_s.setter
    def keep_s(self, value: float) -> None:
        self._deliver_owed()  # the messages owed are trimmed to the window they arrived under
        self._keep_s = float(value)

    def needs_steps(self, sim, n: int) -> bool:
        return False

    def _deliver_owed(self) -> None:
        t = self._t_owed
        if t is not None:
            self._t_owed = None
            self._poll(t)

    def poll(self, t: float) -> int:
        """Feed the predictor every message that has arrived by t; returns how many."""
        self._deliver_owed()
        return self._poll(float(t))

    def _poll(self, t: float) -> int:
        msgs = self._link.poll(t)
        for m in msgs:
            self._predictor.update(m)
            self._recent.append(m)
        for tap in self._taps:
            tap.pending.extend(m for m in msgs if m.t_valid >= tap.since - 1e-9)
        if msgs:
            self._z_min = min(self._z_min, min(float(m.position[2]) for m in msgs))
            latest = self._latest = msgs[-1]
            self._n_messages += len(msgs)
            recent, horizon = self._recent, latest.t_valid - self._keep_s
            while recent and recent[0].t_valid < horizon:
                recent.popleft()
        return len(msgs)

    def warm_up(self, t0: float) -> None:
        """The observation before the flight: every message that arrived by t0."""
        self.poll(t0)

    def observe_block(self, sim, block) -> None:
        if self.lazy:
            self._t_owed = sim.t  # one poll at the newest time delivers every message owed
        else:
            self._poll(sim.t)

    def deck(self) -> PredictedDeck:
        return PredictedDeck(self._predictor, self)

    def tap(self, since: float = -math.inf) -> LinkTap:
        """A second reader of this same link (e.g. the pilot's observation): the messages the
        feed receives that are valid from `since` on (the observation before the run is the
        predictor's), not another seeded copy of the link. A tapped feed polls at every
        tick."""
        self._deliver_owed()
        self.lazy = False
        tap = LinkTap(self._link.config, since)
        self._taps.append(tap)
        return tap


class LinkTap:
    """The messages a `DeckFeed` received, for another reader of the same link: `poll(t)`
    returns those that arrived by t and were not returned before, oldest first (the feed
    polls after each control tick, so by a tick's start it holds every message arrived by
    then), valid at or after `since`. `config` is the link's."""

    def __init__(self, config: ShipLinkConfig, since: float = -math.inf):
        self.config = config
        self.since = float(since)
        self.pending: deque[ShipLinkMessage] = deque()

    def poll(self, t: float) -> list[ShipLinkMessage]:
        out = []
        while self.pending and self.pending[0].t_arrival <= t + 1e-9:
            out.append(self.pending.popleft())
        return out
