"""The command line's presets when none is named: `land`, `campaign` and `config` take the
realistic one, `sweep` flies the thesis and the realistic presets side by side beside the
thesis's own Table 7.1, `hover` stays in the thesis's still air; a preset named by
`--preset` or by the scenario file is the one flown. The Python API keeps the thesis."""

from __future__ import annotations

import json

import pytest
from _robust_helpers import run_main

from heli_mj.errors import HeliMjError
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.missions.presets import CLI_DEFAULT_PRESET, preset


def _fake_sweep(monkeypatch):
    """The sweep's landings replaced by a record of the config each was asked to fly (the
    table and JSON are the CLI's; the landings are tested elsewhere)."""
    from heli_mj.missions import sweep as sweep_mod

    flown = []

    def land(cfg):
        flown.append(cfg)
        realistic = cfg.sensing.mode == "realistic"
        unsafe = realistic and cfg.dt_pf == 2.0
        return {"dt_pf": cfg.dt_pf, "v_norm": 0.3 if realistic else 0.1, "v_par": 0.05,
                "s_e": 0.01, "alpha_e_deg": 1.5, "safe": not unsafe, "success": True}

    monkeypatch.setattr(sweep_mod, "land", land)
    return flown


def test_the_python_api_keeps_the_thesis():
    from heli_mj.io.scenario_file import load

    assert preset() == LandingConfig() and load().landing == LandingConfig()
    assert CLI_DEFAULT_PRESET == "realistic"


def test_sweep_without_a_preset_flies_both_beside_the_thesis(monkeypatch):
    flown = _fake_sweep(monkeypatch)
    rc, out, err = run_main(["sweep", "--workers", "1", "--json"])
    assert rc == 0, err
    r = json.loads(out)
    assert list(r["presets"]) == ["thesis", "realistic"]
    assert [c for c in flown if c.sensing.mode == "perfect"] == [
        LandingConfig(dt_pf=row["dt_pf"]) for row in r["presets"]["thesis"]["rows"]]
    assert [c for c in flown if c.sensing.mode == "realistic"] == [
        preset("realistic", dt_pf=row["dt_pf"]) for row in r["presets"]["realistic"]["rows"]]
    assert len(flown) == 28
    th, real = r["presets"]["thesis"], r["presets"]["realistic"]
    assert th["preset"] == "thesis" and th["all_safe"] and not real["all_safe"]
    assert real["worst"]["v_norm"] == 0.3
    # the thesis's own figures: Table 7.1 as printed (v_norm 0.3944 at dt_pf = 0, s_e in m)
    t = r["thesis_table_7_1"]
    assert len(t["rows"]) == 14 and t["rows"][0] == {
        "dt_pf": 0.0, "v_norm": 0.3944, "v_par": 0.1484, "s_e": 0.049745, "alpha_e_deg": 1.648}
    assert t["worst"]["alpha_e_deg"] == 9.4012
    # the human table: one line per dt_pf with both presets and the thesis, then the worst
    rc, out, _ = run_main(["sweep", "--workers", "1"])
    lines = out.splitlines()
    assert "thesis preset" in lines[0] and "realistic preset" in lines[0] \
        and "the thesis (Table 7.1)" in lines[0]
    row = lines[2].split("|")
    assert row[0].strip() == "0.0" and row[1].split()[0] == "safe"
    assert row[1].split()[1] == "0.100" and row[2].split()[1] == "0.300"
    assert row[3].split() == ["0.394", "0.148", "4.97", "1.65"]
    assert lines[6].split("|")[2].split()[0] == "success"  # dt_pf = 2.0, realistic
    worst = lines[16].split("|")
    assert worst[0].strip() == "worst" and worst[1].split()[0] == "14/14"
    assert worst[2].split()[0] == "13/14" and worst[3].split() == [
        "0.422", "0.396", "4.97", "9.40"]
    assert "all safe: thesis True, realistic False" in lines[17]


@pytest.mark.parametrize("how", ["option", "file"])
def test_sweep_of_a_named_preset_flies_just_it(monkeypatch, tmp_path, how):
    flown = _fake_sweep(monkeypatch)
    if how == "option":
        argv = ["--preset", "realistic"]
    else:
        f = tmp_path / "s.toml"
        f.write_text('preset = "realistic"\n[landing]\nhover_height = 2.5\n')
        argv = ["--config", str(f)]
    rc, out, err = run_main(["sweep", "--workers", "1", "--json", *argv])
    assert rc == 0, err
    r = json.loads(out)
    assert r["preset"] == "realistic" and len(r["rows"]) == 14 and len(flown) == 14
    want = preset("realistic", **({"hover_height": 2.5} if how == "file" else {}))
    assert all((c.sensing, c.hover_height) == (want.sensing, want.hover_height) for c in flown)
    assert flown[0] == want  # dt_pf = 0
    # the human table of one preset is the one it always was
    rc, out, _ = run_main(["sweep", "--workers", "1", *argv])
    assert out.splitlines()[0].startswith("dt_pf  verdict   v_norm")


def test_switches_apply_to_both_presets_of_the_sweep(monkeypatch):
    flown = _fake_sweep(monkeypatch)
    rc, _, err = run_main(["sweep", "--workers", "1", "--json", "--predictor", "oracle",
                           "--planner", "receding"])
    assert rc == 0, err
    assert {(c.sensing.mode, c.prediction.predictor, c.planner) for c in flown} == {
        ("perfect", "oracle", "receding"), ("realistic", "oracle", "receding")}


def test_help_says_each_commands_default(capsys):
    from heli_mj.cli.main import build_parser

    p = build_parser()
    for cmd, words in (("land", "else realistic)"), ("campaign", "else realistic)"),
                       ("sweep", "else thesis and realistic side by side)"),
                       ("hover", "else thesis: still air, ideal actuators)"),
                       ("config", "else realistic, as `land` and `campaign`)")):
        with pytest.raises(SystemExit):
            p.parse_args([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert words in text, (cmd, text)


def test_a_thesis_campaign_folder_says_to_name_the_thesis_preset(tmp_path):
    """A campaign flown when `campaign` defaulted to the thesis preset, resumed without a
    preset: refused (another config) with the option that resumes it; nothing is flown."""
    from heli_mj.campaign.config import CampaignConfig
    from heli_mj.campaign.results import open_campaign
    from heli_mj.model.params import HeliParams

    out = tmp_path / "old"
    open_campaign(out, CampaignConfig(base=LandingConfig(), params=HeliParams()), 4)
    rc, stdout, err = run_main(["campaign", "-n", "4", "--out", out, "--workers", "1"])
    assert rc == 2 and stdout == "" and len(err.strip().splitlines()) == 1, err
    assert "another config" in err and "add --preset thesis to resume it" in err, err
    assert not (out / "results.jsonl").exists() or not (out / "results.jsonl").read_text()
    # another folder's mismatch gets no such hint
    other = tmp_path / "other"
    open_campaign(other, CampaignConfig(base=LandingConfig(dt_pf=1.0), params=HeliParams()), 4)
    rc, _, err = run_main(["campaign", "-n", "4", "--out", other, "--workers", "1"])
    assert rc == 2 and "another config" in err and "--preset thesis" not in err, err
    with pytest.raises(HeliMjError):  # the Python API refuses it the same way
        from heli_mj.campaign.runners import run_campaign

        run_campaign(4, out_dir=other, base=preset("realistic"), progress=False)


def test_sweep_seed_reaches_every_landing_and_bad_seeds_are_refused(monkeypatch):
    flown = _fake_sweep(monkeypatch)
    rc, out, err = run_main(["sweep", "--workers", "1", "--json", "--preset", "realistic_air",
                             "--seed", "3"])
    assert rc == 0, err
    assert len(flown) == 14 and {c.seed for c in flown} == {3}
    assert flown[0] == preset("realistic_air", seed=3)
    for bad in ("-1", "x"):
        rc, out, err = run_main(["sweep", "--workers", "1", "--seed", bad])
        assert rc == 2 and "--seed" in err and len(err.strip().splitlines()) == 1, err
