"""Every table a page renders from a record says what the record says (tools/render_records.py),
and the check fails on a record that no longer matches its page."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import render_records  # noqa: E402


def test_every_rendered_table_equals_its_record():
    assert render_records.differences() == [], "run python tools/render_records.py"


def test_every_record_is_rendered_somewhere_and_every_mark_has_a_record():
    pages = render_records.PAGES
    marked = {m.group("name") for page in pages for m in render_records._BLOCK.finditer(page.read_text())}
    records = {p.stem for p in render_records.RECORDS.glob("*.json")}
    assert marked == records


@pytest.mark.skipif(not any(render_records.RECORDS.glob("seeds_*.json")), reason="no multi-seed record")
def test_an_edited_record_makes_the_check_fail(tmp_path, monkeypatch):
    name = sorted(render_records.RECORDS.glob("seeds_*.json"))[0]
    records = tmp_path / "records"
    shutil.copytree(render_records.RECORDS, records)
    monkeypatch.setattr(render_records, "RECORDS", records)
    pages = [p for p in render_records.PAGES if f"record:{name.stem}" in p.read_text()]
    assert pages and render_records.differences(pages) == []
    record = json.loads((records / name.name).read_text())
    record["aggregate"]["success"]["iqm"] += 0.001  # shown by every view of the record
    (records / name.name).write_text(json.dumps(record))
    assert render_records.differences(pages) == [f"{page.relative_to(ROOT)}: record {name.stem}" for page in pages]
