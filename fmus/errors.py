"""One exception hierarchy for the whole product.

Every error a user can act on derives from :class:`DrillTwinError`; the CLI prints its message
on one line and exits with a non-zero code (2 for bad input), never with a traceback.
"""


class DrillTwinError(Exception):
    """Base class of every error drilltwin raises on purpose."""

    exit_code = 1


class InputError(DrillTwinError, ValueError):
    """Bad input from the user: a file, a parameter, a command-line value. Exit code 2."""

    exit_code = 2


class SimulationError(DrillTwinError):
    """A simulation failed: an FMU returned an error, the state diverged."""

    exit_code = 3


def a_or_an(word: str) -> str:
    """``word`` with its indefinite article, for messages: "an input", "a parameter"."""
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


def close_names(name: str, names) -> str:
    """" (did you mean A, B?)" naming up to three of ``names`` close to ``name``, else ""."""
    import difflib

    near = difflib.get_close_matches(name, list(names), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(near)}?)" if near else ""
