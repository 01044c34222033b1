"""The Gymnasium environment `heli_mj/DeckLanding-v0`: Gymnasium's own checker, vector
environments, seeding, the thesis landing through both action modes, the baseline against a
random policy, rendering, bad input and the README's example."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from heli_mj.envs import ENV_ID  # importing it registers the environment
from heli_mj.envs.deck_landing import DeckLandingEnv
from heli_mj.envs.observation import PHASES
from heli_mj.envs.policies import LandingPilotPolicy, RandomPolicy, evaluate
from heli_mj.errors import ConfigError
from heli_mj.missions.landing import fly_sim, land
from heli_mj.missions.presets import preset
from heli_mj.model.state import POS

README = Path(__file__).resolve().parent.parent / "README.md"
FIGURES = ("v_norm", "v_par", "s_e", "alpha_e_deg", "t_touchdown", "safe")


def _fly(env, policy, seed=0, max_steps=None):
    obs, info = env.reset(seed=seed)
    rewards, observations = [], [obs]
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs, info))
        rewards.append(r)
        observations.append(obs)
        if terminated or truncated or (max_steps and len(rewards) >= max_steps):
            return np.array(observations), np.array(rewards), info


def test_registered_on_import():
    assert ENV_ID in gymnasium.registry
    env = gymnasium.make(ENV_ID)
    assert isinstance(env.unwrapped, DeckLandingEnv)
    env.close()


@pytest.mark.parametrize("mode", ["reference", "rotor"])
def test_gymnasium_env_checker_passes_without_warnings(mode):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID, action_mode=mode, render_mode="rgb_array",
                         render_size=(160, 128))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker reports through warnings
        check_env(env.unwrapped)
    env.close()


def test_async_vector_env_runs_and_resets_ended_episodes():
    venv = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="async",
                              action_mode="rotor")
    try:
        obs, info = venv.reset(seed=3)
        assert obs.shape == (2, venv.single_observation_space.shape[0])
        assert not np.array_equal(obs[0], obs[1])  # different deck phases
        for _ in range(5):
            obs, r, term, trunc, info = venv.step(np.zeros((2, 4), dtype=np.float32))
        assert np.all(np.isfinite(r)) and not term.any()
        np.testing.assert_allclose(info["t"], 5 * 0.004, atol=1e-12)
        assert all(venv.single_observation_space.contains(o) for o in obs)
        rng = np.random.default_rng(0)  # random rotor inputs crash within a few seconds
        for _ in range(1500):
            obs, r, term, trunc, info = venv.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
            if term.any():
                break
        i = int(np.argmax(term))
        assert info["outcome"][i] == "crash" and r[i] < -99.0
        obs, r, term, trunc, info = venv.step(np.zeros((2, 4), dtype=np.float32))
        assert info["t"][i] == 0.0  # the ended episode was reset
    finally:
        venv.close()


def test_spaces_are_finite_and_documented():
    env = DeckLandingEnv()
    box = env.observation_space
    assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))
    lay = env.layout
    assert lay.size == box.shape[0] == 13 + 9 * len(lay.horizons_s) + len(PHASES) + 2
    assert env.action_space.shape == (6,)
    assert DeckLandingEnv(action_mode="rotor").action_space.shape == (4,)


def test_first_observation_is_the_start_relative_to_the_deck():
    env = DeckLandingEnv(landing=preset("thesis", dt_pf=1.0), randomize=False)
    obs, info = env.reset(seed=0)
    ds = env.episode.deck.state(0.0)
    sl = env.layout.slices
    np.testing.assert_allclose(obs[sl["rel_position"]], np.array([3.0, 3.0, -8.0]) - ds.position,
                               atol=1e-5)
    np.testing.assert_allclose(obs[sl["deck_0s"]][0:3], ds.position, atol=1e-6)
    np.testing.assert_allclose(obs[sl["deck_2s"]][3:6], env.episode.deck.state(2.0).euler,
                               atol=1e-6)
    assert obs[sl["phase"]][PHASES.index("approach")] == 1.0
    assert obs[sl["on_deck"]][0] == 0.0 and obs[sl["time"]][0] == 0.0
    assert info["t"] == 0.0 and info["t_contact"] is None


def test_same_seed_same_episode_other_seed_another():
    def run(seed):
        env = DeckLandingEnv(preset="realistic", action_mode="rotor")
        return _fly(env, RandomPolicy(env, seed=1), seed=seed, max_steps=150)

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][0], c[0][0])


def test_reference_mode_zero_offsets_is_the_thesis_landing():
    cfg = preset("thesis", dt_pf=2.5)
    want = land(cfg)
    env = DeckLandingEnv(landing=cfg, randomize=False)
    _, rewards, info = _fly(env, LandingPilotPolicy(env))
    assert info["outcome"] == "safe"
    for k in FIGURES:
        assert info["verdict"][k] == want[k], k  # to the bit
    assert rewards[-1] > 90.0  # the terminal term


def test_realistic_reference_mode_flies_the_same_estimate_as_fly_sim():
    # the estimate the policy sees is made once per tick, before the tick, as in the loop:
    # over the first 3 s the flight is fly_sim's to the bit
    cfg = preset("realistic", dt_pf=0.5, max_time=3.0, seed=4)
    _, _, sim = fly_sim(cfg)
    env = DeckLandingEnv(landing=cfg, randomize=False)
    _, _, info = _fly(env, LandingPilotPolicy(env))
    assert info["outcome"] == "time_limit" and info["t"] == pytest.approx(sim.t)
    np.testing.assert_array_equal(env.episode.scene.heli_state(), sim.scene.heli_state())
    # every tick's estimation error (truth minus estimate); the environment has made one
    # more estimate, the next tick's, for the last observation
    want, got = sim.perception.errors, env.episode.onboard.errors
    assert len(got) == len(want) + 1 and got[-1][0] == pytest.approx(cfg.max_time)
    np.testing.assert_array_equal([t for t, _ in got[:-1]], [t for t, _ in want])
    np.testing.assert_array_equal(np.array([e for _, e in got[:-1]]),
                                  np.array([e for _, e in want]))
    assert not np.array_equal(info["x"], env.episode.scene.heli_state())  # an estimate


def test_rotor_mode_with_the_cascade_output_lands_as_the_thesis():
    cfg = preset("thesis", dt_pf=2.5)
    want = land(cfg)
    env = DeckLandingEnv(landing=cfg, randomize=False, action_mode="rotor")
    _, _, info = _fly(env, LandingPilotPolicy(env))
    assert info["outcome"] == "safe"
    got = info["verdict"]
    # the same inputs but for their float32 normalisation
    for k, tol in (("v_norm", 1e-4), ("v_par", 1e-4), ("s_e", 1e-4), ("alpha_e_deg", 1e-3)):
        assert got[k] == pytest.approx(want[k], abs=tol), k


def test_landing_pilot_scores_clearly_above_random():
    env = DeckLandingEnv(action_mode="rotor")
    seeds = range(3)
    pilot = evaluate(env, LandingPilotPolicy(env), seeds)
    rand = evaluate(env, RandomPolicy(env, seed=0), seeds)
    assert all(e["outcome"] == "safe" for e in pilot), [e["outcome"] for e in pilot]
    assert all(e["outcome"] == "crash" for e in rand), [e["outcome"] for e in rand]
    assert min(e["return"] for e in pilot) > max(e["return"] for e in rand) + 100.0


def test_frame_skip_holds_the_action_over_ticks():
    env = DeckLandingEnv(frame_skip=5)
    assert env.metadata["render_fps"] == 250  # the class default, until a reset
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert info["t"] == pytest.approx(5 * 0.004)
    assert env.metadata["render_fps"] == pytest.approx(50.0)


def test_reference_offset_moves_the_helicopter_by_it():
    # 1 m up (NED z is down) on the reference: after the cascade's step response (31 %
    # overshoot at 1.5 s) the helicopter flies 1 m above the unoffset flight
    def fly(dz):
        env = DeckLandingEnv(landing=preset("thesis"), randomize=False)
        env.reset(seed=0)
        act = np.array([0, 0, dz, 0, 0, 0], dtype=np.float32)
        for _ in range(1250):  # 5 s, the approach plan
            env.step(act)
        return env.episode.scene.heli_state()[POS]

    d = fly(-1.0) - fly(0.0)
    np.testing.assert_allclose(d, [0.0, 0.0, -1.0], atol=0.01)


def test_crash_ends_the_episode_with_the_crash_term():
    env = DeckLandingEnv(action_mode="rotor")
    env.reset(seed=0)
    act = np.array([1.0, 1.0, 0.0, 0.0], dtype=np.float32)  # full flapping: it rolls over
    for _ in range(2000):
        _, r, terminated, truncated, info = env.step(act)
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == "crash" and r < -99.0
    assert "tilt" in info["why"]
    with pytest.raises(ConfigError, match="reset"):
        env.step(act)


def test_a_wave_off_ends_the_episode():
    # 0.3 s to come down 10 m cannot be planned (tests/test_landing.py): the pilot waves off,
    # holds the hover 3 s and ends the run
    cfg = preset("thesis", touchdown_s=0.3, timing="fixed", hover_height=10.0, approach_s=0.3)
    env = DeckLandingEnv(landing=cfg, randomize=False)
    _, rewards, info = _fly(env, LandingPilotPolicy(env))
    assert info["outcome"] == "waved_off" and info["verdict"]["waved_off"]
    assert not info["verdict"]["touched_down"]
    assert rewards[-1] > -1.0  # no terminal penalty by default


def test_render_rgb_array_shows_the_scene():
    env = DeckLandingEnv(render_mode="rgb_array", render_size=(320, 240))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # not a blank image
    env.step(np.zeros(6, dtype=np.float32))
    assert env.render().shape == (240, 320, 3)
    env.reset(seed=1)  # a new scene: a new context
    assert env.render().shape == (240, 320, 3)
    env.close()
    env.close()
    assert DeckLandingEnv().render() is None


def test_options_take_a_preset_or_a_landing_config():
    env = DeckLandingEnv()
    env.reset(seed=0, options={"preset": "realistic"})
    assert env.episode.onboard is not None
    env.reset(seed=0, options={"landing": preset("thesis", start=(1.0, -2.0, -6.0))})
    assert env.episode.onboard is None
    assert tuple(env.episode.cfg.start) == (1.0, -2.0, -6.0)
    with pytest.raises(ConfigError, match="allowed: preset, landing"):
        env.reset(options={"deck_scale": 2})
    with pytest.raises(ConfigError, match="not one of"):
        env.reset(options={"preset": "stormy"})
    with pytest.raises(ConfigError, match="give one"):
        env.reset(options={"preset": "thesis", "landing": preset("thesis")})
    with pytest.raises(ConfigError, match="not within max_distance_m=40"):
        env.reset(options={"landing": preset("thesis", start=(30.0, 30.0, -8.0))})


def test_a_scenario_file_is_an_option():
    """examples/realistic_ss4.toml: its preset, landing and sea-state deck are the episode's;
    arguments the file sets are refused rather than ignored."""
    from heli_mj.io.scenario_file import load

    path = Path(__file__).resolve().parent.parent / "examples" / "realistic_ss4.toml"
    sc = load(path)
    env = gymnasium.make(ENV_ID, scenario=path, randomize=False)
    env.reset(seed=0)
    run = env.unwrapped.episode
    assert run.cfg == sc.landing and run.onboard is not None
    assert type(run.deck) is type(sc.deck.build(sc.landing.dt_pf))
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    env.close()
    with pytest.raises(ConfigError, match="landing would be ignored"):
        DeckLandingEnv(scenario=path, landing=preset("thesis"))


@pytest.mark.parametrize("kwargs, match", [
    ({"preset": "stormy"}, "preset='stormy' is not one of"),
    ({"action_mode": "thrust"}, "action_mode='thrust'"),
    ({"render_mode": "human"}, "render_mode='human'"),
    ({"frame_skip": 0}, "frame_skip=0"),
    ({"horizons_s": (0.0, 20.0)}, r"horizons_s=\(0.0, 20.0\) must be numbers in \[0, 10\]"),
    ({"rotor_scale": (0.1, 0.1, 80.0)}, "rotor_scale"),
    ({"landing": {"dt_pf": 1.0}}, "must be a LandingConfig"),
])
def test_bad_arguments_are_one_line_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match) as e:
        DeckLandingEnv(**kwargs)
    assert "\n" not in str(e.value)


def test_bad_actions_are_refused():
    env = DeckLandingEnv()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="shape"):
        env.step(np.zeros(4))
    with pytest.raises(ConfigError, match="not finite"):
        env.step(np.full(6, np.nan))


def _readme_block() -> str:
    text = README.read_text()
    sec = text[text.index("## Gymnasium environment"):]
    sec = sec[:sec.index("\n## ", 3)]
    return re.findall(r"```python\n(.*?)```", sec, flags=re.S)[0]


def test_readme_example_runs(capsys):
    exec(compile(_readme_block(), "README.md[Gymnasium environment]", "exec"),
         {"__name__": "readme"})
    out = capsys.readouterr().out
    assert "observation (65,)" in out and "return" in out


def test_reward_terms_follow_the_documented_formula():
    from heli_mj.envs.reward import RewardConfig, step_reward
    from heli_mj.model.geometry import SKID_BOTTOM, skid_clearance
    from heli_mj.sim.touchdown_config import TouchdownConfig
    from heli_mj.world.deck import SinusoidDeck

    ds = SinusoidDeck(scale=0.0).state(0.0)  # a still, level deck at the origin
    lim, cfg = TouchdownConfig(), RewardConfig()
    x = np.zeros(12)
    x[2] = -SKID_BOTTOM  # sitting on the pad, level, at rest
    zero = np.zeros(6)
    assert step_reward(cfg, lim, x, ds, np.zeros(3), zero, 0.004) == pytest.approx(0.0, abs=1e-12)
    x[5] = lim.v_norm_max  # closing at the limit, on the deck: one unit of the criteria
    assert step_reward(cfg, lim, x, ds, np.zeros(3), zero, 0.5) == pytest.approx(-0.5 * 1.0)
    x[5] = -1.0  # climbing 2 m above its seat: only the distance, 0.1 per m and s
    x[2] = -SKID_BOTTOM - 2.0
    assert step_reward(cfg, lim, x, ds, np.zeros(3), zero, 1.0) == pytest.approx(-0.2)
    x[5] = 0.0
    x[6] = np.radians(lim.alpha_max_deg)  # hovering rolled to the tilt limit: one unit, weighed
    h = skid_clearance(x[POS], x[6:9], ds.position, ds.normal_up)  # by the skids' height
    assert 1.5 < h < 2.0
    got = step_reward(cfg, lim, x, ds, np.zeros(3), zero, 1.0)
    assert got == pytest.approx(-(0.2 + np.exp(-h / 1.0)))


def test_observe_truth_shows_the_truth_and_the_estimate_otherwise():
    cfg = preset("realistic", dt_pf=1.0)
    seen = {}
    for truth in (False, True):
        env = DeckLandingEnv(landing=cfg, randomize=False, observe_truth=truth)
        env.reset(seed=0)
        for _ in range(100):
            obs, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
        sl = env.layout.slices["rel_position"]
        pad = env.episode.deck.state(info["t"]).position
        seen[truth] = (obs[sl], (env.episode.scene.heli_state()[POS] - pad), info["x"][POS] - pad)
    np.testing.assert_allclose(seen[True][0], seen[True][1], atol=1e-5)  # float32
    np.testing.assert_allclose(seen[False][0], seen[False][2], atol=1e-5)
    assert np.abs(seen[False][0] - seen[False][1]).max() > 1e-4  # the estimate is not exact


def test_sea_state_deck_and_gust_are_flown():
    from heli_mj.missions.scenario import DeckSpec, GustSpec

    def fly(gust, seed):
        env = DeckLandingEnv(action_mode="rotor", deck=DeckSpec(model="seastate", sea_state=4),
                             gust=gust)
        obs0, _ = env.reset(seed=seed)
        for _ in range(250):
            obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        return obs0, env.episode.scene.heli_state()

    calm, x_calm = fly(None, 0)
    other, _ = fly(None, 1)
    _, x_gust = fly(GustSpec(kind="step", t0=0.0), 0)
    sl = DeckLandingEnv().layout.slices["deck_1s"]
    assert not np.allclose(calm[sl], other[sl])  # another wave seed, another deck motion
    assert np.linalg.norm(x_gust[POS] - x_calm[POS]) > 0.05  # the gust pushed it


def test_sinks_log_each_episode_and_change_no_number(tmp_path):
    from mcap.reader import make_reader

    from heli_mj.io import McapSink

    cfg = preset("thesis", dt_pf=1.0, max_time=2.0)

    def fly(sinks):
        env = DeckLandingEnv(landing=cfg, randomize=False, sinks=sinks)
        obs, rewards, info = _fly(env, LandingPilotPolicy(env))
        env.reset(seed=0)  # episode 1: left unfinished, its sinks closed by close()
        env.step(np.zeros(6, dtype=np.float32))
        env.close()
        return obs, rewards, info

    logged = fly(lambda n: [McapSink(tmp_path / f"ep{n}.mcap")])
    plain = fly(None)
    np.testing.assert_array_equal(logged[0], plain[0])
    np.testing.assert_array_equal(logged[1], plain[1])
    assert logged[2]["outcome"] == "time_limit"
    for n, t_end, n_min in ((0, 2.0, 190), (1, 0.004, 1)):  # /state at 100 Hz
        with open(tmp_path / f"ep{n}.mcap", "rb") as f:
            times = [m.log_time for _, ch, m in make_reader(f).iter_messages()
                     if ch.topic == "/state"]
        assert len(times) >= n_min and max(times) / 1e9 <= t_end + 1e-9
    with pytest.raises(ConfigError, match="sinks=.*function of the episode number"):
        DeckLandingEnv(sinks=[McapSink(tmp_path / "x.mcap")])
