"""The limits of a ``.dpomdp`` file the reader accepts, checked before it allocates: the
file's size, the declared counts, the joint sizes and the numbers stored."""

MAX_FILE_BYTES = 256 * 2**20
"""The largest ``.dpomdp`` file read (256 MiB)."""
MAX_AGENTS = 32
MAX_NAMES = 1_000_000
"""The most states, or actions or observations of one agent, a file may declare."""
MAX_JOINT = 1_000_000
"""The most joint actions, and the most joint observations, a model may have."""
MAX_ENTRIES = 4_000_000
"""The most probabilities (or rewards) a model may hold in each of T, O and R: checked
before an entry is stored, so that ``T: * : * : *`` over a large model is refused, not
allocated (about 400 MB at this size)."""


def is_index(token: str) -> bool:
    """Whether ``token`` is an index: ASCII digits only (``int('²')`` fails, ``int('٣')``
    is 3; neither is an index here), at most 18 of them."""
    return token.isascii() and token.isdigit() and len(token) <= 18


def count_problem(keyword: str, tokens: list[str], what: str) -> str | None:
    """What is wrong with a header's declaration (``agents: 41``, ``states: ²``), if
    anything: a count is ASCII digits in 1..the limit; a list of names is at most it."""
    limit = MAX_AGENTS if keyword == "agents" else MAX_NAMES
    if len(tokens) == 1 and tokens[0].isdigit():
        if not is_index(tokens[0]):
            return f"'{keyword}:' {tokens[0]!r} is not a count (ASCII digits)"
        count = int(tokens[0])
        if not 1 <= count <= limit:
            return f"'{keyword}:' declares {count:,} {what}, not between 1 and {limit:,}"
    elif len(tokens) > limit:
        return f"'{keyword}:' names {len(tokens):,} {what}, more than {limit:,}"
    return None


def joint_problem(kind: str, count: int) -> str:
    return f"{count:,} joint {kind}, more than the {MAX_JOINT:,} a model may have"


def entries_problem(kind: str, count: int) -> str:
    return (f"the {kind} entries hold {count:,} numbers, more than the {MAX_ENTRIES:,} a "
            "model may have")
