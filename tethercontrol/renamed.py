"""Old attribute names kept, for one minor release, as aliases that warn.

``renamed("old", "new")`` is a class attribute: reading ``obj.old`` (or assigning it, where the class
allows) warns with a ``DeprecationWarning`` naming the new attribute and acts on ``obj.new``. The
vocabulary the aliases lead to, and when they go, is in docs/conventions.md ("Names").
"""

import warnings

REMOVED_IN = "0.4.0"


def warn_renamed(owner: str, old: str, new: str) -> None:
    """Warn that ``owner.old`` is now ``owner.new`` (at the caller's caller)."""
    warnings.warn(
        f"{owner}.{old} is deprecated and will be removed in tethercontrol {REMOVED_IN}: use {owner}.{new}",
        DeprecationWarning,
        stacklevel=3,
    )


def renamed(old: str, new: str, *, settable: bool = False) -> property:
    """A property ``old`` that warns and reads (and, if ``settable``, writes) attribute ``new``."""

    def read(self):
        warn_renamed(type(self).__name__, old, new)
        return getattr(self, new)

    def write(self, value) -> None:
        warn_renamed(type(self).__name__, old, new)
        setattr(self, new, value)

    return property(read, write if settable else None, doc=f"Deprecated alias of ``{new}``.")
