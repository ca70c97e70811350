"""What ``study=validate`` concludes about a compared set, in one plain sentence: the
two-sample test's answer at level ``data.alpha``, where the sets differ, and what the
test could not have seen on this source."""

from __future__ import annotations

from hmmskill.two_sample import MIN_RECORDINGS, TwoSampleResult

#: How ``verdict`` reads a compared set, as ``docs/own_data.md`` states it.
VERDICT_RULE = ("differs when the two-sample test's p-value is at most data.alpha "
                "(whole recordings permuted between the sets, HMMs fitted on other "
                "recordings); otherwise indistinguishable at that level, with the "
                "changes the test had too little power to see on this source")
#: the power under which a standard change counts as a blind spot of the test
BLIND_POWER = 0.9


def too_few(n: int) -> tuple[str, str]:
    """The verdict of a set with fewer recordings than the test needs."""
    return "too few to judge", (
        f"too few recordings to judge: {n}, where the test needs at least "
        f"{MIN_RECORDINGS} (half to fit its HMMs, half to score) and many more for "
        "power")


def judge(result: TwoSampleResult, alpha: float, power: dict[str, tuple[str, float]],
          word=str, halves: str = "") -> tuple[str, str]:
    """(the figure's short label, the sentence) of a compared set. ``power``: standard
    change -> (its description, the test's measured power against it on this source);
    ``word``: a stream's name as the report says it; ``halves``: the sizes the power
    was measured at ("5 against 5")."""
    p = result.p_value
    if result.differs(alpha):
        where = [word(s) for s in result.differing_streams(alpha)]
        place = f"; it differs most in {', '.join(where)}" if where else ""
        return "differs", (f"differs from the source (p = {p:.3g} <= alpha {alpha:g})"
                           f"{place}")
    blind = [f"{text} (power {value:.2f})" for text, value in power.values()
             if value < BLIND_POWER]
    where = f"on this source ({halves} of its recordings)" if halves else "on this source"
    miss = (f"; {where} it would miss " + "; ".join(blind)) if blind else (
        f"; {where} it sees every standard change with power >= {BLIND_POWER:g}"
        if power else "")
    return "indistinguishable", (
        f"indistinguishable from the source at alpha {alpha:g} (p = {p:.3g}){miss}")
