"""The identification methods and their defaults (no imports: the command line reads them at
start-up). When to use which: README, section Identification."""

METHODS = ("lsq", "quasi-newton", "output-error", "physical")
DEFAULT_METHOD = "lsq"
DEFAULT_MAX_DELAY = 0.5  # s: the issue reports 0.1-0.3 s of dead time on the platform channels
