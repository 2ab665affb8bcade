"""The shipped scenarios (TOML data files); ``sim.scenario.scenarios_dir()`` finds them."""
