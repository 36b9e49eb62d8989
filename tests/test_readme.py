"""The README's config reference is the one the schemas generate."""

from __future__ import annotations

from ccgp_torch.docs import END, START, reference_markdown
from tests.helpers import REPO


def test_config_reference_is_in_sync():
    text = (REPO / "README.md").read_text()
    inside = text[text.index(START) + len(START) : text.index(END)]
    assert inside.strip() == reference_markdown().strip(), "run `make docs` to regenerate"
