"""Co-simulation with Eclipse SUMO: the facade over libsumo (the only module importing it)."""
