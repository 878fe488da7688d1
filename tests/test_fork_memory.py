"""The report's figures are drawn by forked children: the parent first hands Arrow's
allocator back the pages it no longer uses, which each child would otherwise count."""
from __future__ import annotations

import multiprocessing as mp

import pytest

from spart_uq.studies import sections


class _Pool:
    def __init__(self):
        self.released = 0

    def release_unused(self):
        self.released += 1


def _line(ax):
    ax.plot([0, 1], [0, 1])


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_the_arrow_pool_is_released_before_the_figures_are_forked(tmp_path, monkeypatch):
    pool = _Pool()
    monkeypatch.setattr(sections.pa, "default_memory_pool", lambda: pool)
    with sections.drawn_together(2):
        sections.figure(tmp_path, "a.png", "A", _line)
        sections.figure(tmp_path, "b.png", "B", _line)
    assert pool.released == 1
    assert (tmp_path / "a.png").stat().st_size > 0 and (tmp_path / "b.png").stat().st_size > 0


def test_one_process_draws_without_releasing(tmp_path, monkeypatch):
    pool = _Pool()
    monkeypatch.setattr(sections.pa, "default_memory_pool", lambda: pool)
    with sections.drawn_together(1):
        sections.figure(tmp_path, "a.png", "A", _line)
    assert pool.released == 0 and (tmp_path / "a.png").is_file()
