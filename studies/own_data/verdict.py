"""What ``study=validate`` concludes about a compared set, in one plain sentence: its two
forms of sigma against the source's own held-out level."""

from __future__ import annotations

#: How ``verdict`` reads a compared set, as ``docs/own_data.md`` states it.
VERDICT_RULE = ("a form reaches the source when its interval's top is at or above the "
                "bottom of the source's held-out interval; where the two forms disagree, "
                "trust the symmetric one")


def verdict(sigma: tuple, symmetric: tuple | None, floor: dict[str, tuple]) -> str:
    """One plain sentence on a compared set: ``sigma`` and ``symmetric`` are (value,
    low, high) of the two forms (``symmetric`` None where the set had too few symbols
    for an HMM of its own), ``floor`` the source's held-out ones (``validate._heldout``)."""
    return judge(sigma, symmetric, floor)[1]


def judge(sigma, symmetric, floor) -> tuple[str, str]:
    """(the figure's short label, the sentence) of ``verdict``."""
    if "sigma" not in floor:
        both = "" if symmetric is None else f", symmetric {symmetric[0]:.3f}"
        return "no noise floor", (
            f"no held-out level to compare with (it needs 2 or more source "
            f"trajectories and study.heldout): one-sided sigma {sigma[0]:.3f}{both}; "
            "read them against 1 with care")
    one = sigma[2] >= floor["sigma"][1]
    if symmetric is None:
        return "one-sided only", (
            f"one-sided form only (too few symbols for an HMM of its own): it "
            f"{'reaches' if one else 'falls below'} the source's held-out level, but "
            "alone it can call a different style similar")
    both = symmetric[2] >= floor["symmetric"][1]
    if one and both:
        return "similar", ("indistinguishable from the source: both forms reach its "
                           "held-out level")
    if not one and not both:
        return "differs", "differs from the source: both forms fall below its held-out level"
    if one:
        return "trust symmetric:\ndiffers", (
            "the one-sided form says similar but the symmetric form disagrees: trust the "
            "symmetric (differs from the source)")
    return "trust symmetric:\nsimilar", (
        "the symmetric form says similar but the one-sided form disagrees: trust the "
        "symmetric (indistinguishable from the source)")
