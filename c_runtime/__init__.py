"""amgen's c_runtime/ folder, installed as package data (see amgen.resources)."""
