"""Settings changed for the length of a ``with`` block and put back after it."""
import contextlib


@contextlib.contextmanager
def temporarily(pairs):
    """Set ``(owner, attribute, value)`` triples, and put the old values back afterwards."""
    old = [(owner, name, getattr(owner, name)) for owner, name, _ in pairs]
    try:
        for owner, name, value in pairs:
            setattr(owner, name, value)
        yield
    finally:
        # Forward order: the file format must go back before its colour depth can.
        for owner, name, value in old:
            setattr(owner, name, value)
