"""Words for generated sentences, in one place: counts with their nouns, and lists in prose.

    plural(1, "run") == "1 run"; plural(2, "run") == "2 runs"; plural(3, "is", "are") == "3 are"
    listing(["a", "b", "c"]) == "a, b and c"
"""

from __future__ import annotations

from collections.abc import Iterable


def plural(n: int, word: str, plural_form: str | None = None) -> str:
    """`n` and `word`, the noun in its plural when `n` is not 1: "1 run", "2 runs", "0 runs".
    `plural_form` for a noun whose plural is not `word` + "s" ("1 entry", "2 entries")."""
    noun = word if n == 1 else (plural_form if plural_form is not None else word + "s")
    return f"{n:,} {noun}"


def listing(items: Iterable[object]) -> str:
    """The items as prose: "", "a", "a and b", "a, b and c" (no serial comma)."""
    words = [str(item) for item in items]
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " and " + words[-1]
