"""amgen's robots/ folder, installed as package data (see amgen.resources)."""
