"""The commands {delta, P} of every drive as symbols and subsequences, and the
validating HMMs trained on them."""

from __future__ import annotations

import logging

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.pipeline import cut
from hmmskill.worlds.driving import (
    DriveLog,
)

from .._app.run import RunContext
from .._app.symbols import encode, train_hmm
from .settings import DRIVERS, DrivingSettings

log = logging.getLogger(__name__)


def command_symbols(settings: DrivingSettings, drives: dict[str, DriveLog],
                    ctx: RunContext) -> tuple[SymbolEncoder, dict, dict]:
    """The commands {delta, P} of every drive as symbols, and as HMM subsequences.

    One codebook from both subjects' source drives (paper 000, section 4.1: so that the
    results are "not the consequence of biased preprocessing").
    """
    encoder, per_drive = encode(settings.encoder, {name: [d.commands] for name, d in
                                                   drives.items()}, DRIVERS,
                                ctx.seed_for("encoder"))
    symbols = {name: s for name, (s,) in per_drive.items()}
    pieces = {name: cut([sym], settings.subsequence) for name, sym in symbols.items()}
    return encoder, symbols, pieces


def validating_hmm(settings: DrivingSettings, encoder: SymbolEncoder, symbols: list,
                   name: str, ctx: RunContext) -> DiscreteHMM:
    """The left-right HMM trained on the subsequences of ``symbols`` (one drive's, or a
    driver's on each validation road), seeded by their name."""
    return train_hmm(settings.hmm, encoder, symbols, ctx.seed_for(f"hmm/{name}"),
                     settings.subsequence).hmm_
