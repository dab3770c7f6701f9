"""amgen's scenarios/ folder, installed as package data (see amgen.resources)."""
