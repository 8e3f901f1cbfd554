"""Figures made but not drawn, for the tests that read what a command prints and tabulates.

A command's figures are built as ever (their data, axes and layout), and each file they are saved
to holds only the PNG signature: ``matplotlib.figure.Figure.savefig``, where the drawing and the
PNG encoding happen, writes those 8 bytes instead. The tests of each command's figures draw them
(the ``undrawn_figures`` fixture of tests/conftest.py names none of them).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

#: The first bytes of every PNG file.
PNG = b"\x89PNG\r\n\x1a\n"


def _signature_only(self, fname, *args, **kwargs) -> None:
    if hasattr(fname, "write"):
        fname.write(PNG)
    else:
        Path(fname).write_bytes(PNG)


@contextlib.contextmanager
def undrawn_figures():
    """Within the block, a saved figure is the PNG signature alone (the module's docstring)."""
    from matplotlib.figure import Figure

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", _signature_only)
        yield
