"""Tools around the simulator: the benchmarks and LOWCTRL's tuning."""
