"""Generated sections of the docs: the studies write their tables between markers.

A section of a markdown file is the text between ``<!-- begin:NAME -->`` and
``<!-- end:NAME -->``; a study replaces it and leaves the rest of the file as it is.
"""

from __future__ import annotations

import re


def fill(doc: str, section: str, body: str) -> str:
    """Replace the text between ``<!-- begin:SECTION -->`` and ``<!-- end:SECTION -->``."""
    pattern = re.compile(rf"(<!-- begin:{section} -->\n).*?(<!-- end:{section} -->)", re.S)
    if not pattern.search(doc):
        raise ValueError(f"no generated section {section!r} in the document")
    return pattern.sub(lambda m: m.group(1) + body + m.group(2), doc)
