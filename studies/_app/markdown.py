"""Markdown for the generated docs pages: a table from a header and rows of text."""

from __future__ import annotations


def cell(text: str) -> str:
    """Text in a Markdown table cell."""
    return text.replace("|", "\\|")


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table's lines; the cells are written as given."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *["| " + " | ".join(r) + " |" for r in rows]]
