"""Text that goes into the study's Markdown: names as literal text, paths as link targets."""

from __future__ import annotations

import re
import urllib.parse


def markdown_text(text: str) -> str:
    """``text`` (e.g. a file name) as literal Markdown: its Markdown punctuation backslash-escaped.
    Raw HTML never renders in the HTML report whatever the text (:func:`robopain.study.report.study_html`)."""
    return re.sub(r"([\\`*_\[\]()!|])", r"\\\1", text)


def link_target(relative_path: str) -> str:
    """A path relative to the run directory as a Markdown link target (percent-encoded)."""
    return urllib.parse.quote(relative_path)
