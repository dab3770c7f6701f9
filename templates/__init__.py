"""amgen's templates/ folder, installed as package data (see amgen.resources)."""
