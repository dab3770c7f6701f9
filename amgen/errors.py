"""Errors that the command line reports as one clear message and exit code 2."""


class AmgenInputError(Exception):
    """Bad user input: a robot description, a JSON/CSV/TOML file or a command-line value.

    The message is complete on its own (it names the file and the offending key); the CLI prints
    it as ``error: <message>`` and exits with status 2 without writing anything.
    """

    exit_code = 2


class FileError(AmgenInputError):
    """An invalid input file: the message is ``<path>: <key>: <problem>``."""

    def __init__(self, path, key, problem):
        self.path, self.key, self.problem = str(path), key, problem
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {problem}")


class DescriptionError(FileError):
    """An invalid robot description file."""


class DerivationTooLarge(AmgenInputError):
    """A robot whose symbolic derivation outgrows :func:`amgen.limits.polynomial_terms` or the
    memory budget (:func:`amgen.limits.memory_budget`, :mod:`amgen.memory`), typically by
    rotations that are almost, but not exactly, right angles: refused before it exhausts the
    memory."""
