

def test_landing_peak_load_does_not_depend_on_the_physics_step():
    """A flown landing (Table 7.1's dt_pf = 4 s, the compliant gear) at 1 ms and 0.5 ms: the
    peak load within 5 % (measured 3.7 %; the rigid gear's moved by 6.6 N here, by 287 N at
    dt_pf = 0)."""
    from heli_mj.missions.landing import LandingConfig, land

    f = [land(LandingConfig(dt_pf=4.0, timestep=ts, gear=COMPLIANT))["max_normal_force"]
         for ts in (0.001, 0.0005)]
    assert abs(f[0] - f[1]) < 0.05 * f[1], f
