"""Generated sections of docs/results.md: each generator owns the text from its marker line to the next
generator's marker (or the end), so `make reproduce`, `make reproduce-n` and the beyond-the-paper study rewrite
their own section and keep the others."""
from __future__ import annotations

import os

PREFIX = "<!-- section written by "


def marker(script: str) -> str:
    return f"{PREFIX}{script} -->"


def split(text: str):
    """(head before the first generated section, {marker: section text including its marker line})."""
    i = text.find(PREFIX)
    if i < 0:
        return text, {}
    head, rest, out = text[:i], text[i:], {}
    while rest:
        end = rest.find("\n", 0) if "\n" in rest else len(rest)
        mark = rest[:end]
        nxt = rest.find(PREFIX, end)
        body, rest = (rest, "") if nxt < 0 else (rest[:nxt], rest[nxt:])
        out[mark] = body.rstrip("\n") + "\n"
    return head, out


def write(path: str, mark: str | None, text: str):
    """Replace the section `mark` (None: the head, i.e. the paper reproduction) with `text`, keep the others."""
    old = open(path).read() if os.path.exists(path) else ""
    head, secs = split(old)
    if mark is None:
        head = text.rstrip("\n") + "\n\n"
    else:
        secs[mark] = (text if text.startswith(mark) else mark + "\n" + text).rstrip("\n") + "\n"
    open(path, "w").write(head.rstrip("\n") + "\n\n" + "\n".join(secs.values()))
