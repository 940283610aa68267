"""The message table is the single source of truth; the generated codecs must match it."""

from __future__ import annotations

from pathlib import Path

import pytest

from mhhtof.firmware_io import codegen
from mhhtof.firmware_io.messages_generated import MAX_PAYLOAD_BYTES, MESSAGES, TABLE_SHA256


# The repository's copy (what gets committed) and the imported package's (the same folder in an editable
# install; site-packages in a non-editable one, where PROTOCOL.md must be package data).
SOURCE_DIR = Path(__file__).resolve().parents[2] / "firmware_io"
_DIRS = sorted({codegen.PACKAGE_DIR, *([SOURCE_DIR] if (SOURCE_DIR / "messages.toml").is_file() else [])})


@pytest.mark.parametrize("package_dir", _DIRS, ids=lambda d: "source" if d == SOURCE_DIR else "installed")
def test_generated_files_are_up_to_date(tmp_path: Path, package_dir: Path) -> None:
    codegen.generate(tmp_path, package_dir / "messages.toml")
    for rel in (codegen.PY_OUT_NAME, codegen.C_OUT_NAME, codegen.DOC_OUT_NAME):
        fresh = (tmp_path / rel).read_bytes()
        committed = (package_dir / rel).read_bytes()
        assert fresh == committed, f"{package_dir / rel} is stale: run python -m mhhtof.firmware_io.codegen"


def test_check_mode_reports_fresh() -> None:
    assert codegen.main(["--check"]) == 0


def test_table_hash_matches_committed_table() -> None:
    assert codegen.load_table().source_sha256 == TABLE_SHA256


def test_every_message_of_the_issue_is_in_the_table() -> None:
    names = {spec.name for spec in MESSAGES.values()}
    assert names == {"HEARTBEAT", "GUIDANCE", "ACK", "DEVICE_STATUS", "CONFIG"}
    for spec in MESSAGES.values():
        assert spec.payload_len <= MAX_PAYLOAD_BYTES
        for info in spec.cls.FIELDS:
            assert info.description, f"{spec.name}.{info.name} has no description"


def test_crc_extra_distinct_per_message() -> None:
    extras = [spec.crc_extra for spec in MESSAGES.values()]
    assert len(set(extras)) == len(extras)


def _edited_table(tmp_path: Path, old: str, new: str) -> Path:
    text = codegen.TABLE_PATH.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "messages.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def test_crc_extra_changes_with_field_type_and_name_but_not_description(tmp_path: Path) -> None:
    base = {m.name: m.crc_extra for m in codegen.load_table().messages}
    retyped = codegen.load_table(_edited_table(tmp_path, '{ name = "validity_ms", type = "u16"',
                                               '{ name = "validity_ms", type = "u32"'))
    assert {m.name: m.crc_extra for m in retyped.messages}["GUIDANCE"] != base["GUIDANCE"]
    renamed = codegen.load_table(_edited_table(tmp_path, '"hazard"', '"hazard_level"'))
    assert {m.name: m.crc_extra for m in renamed.messages}["GUIDANCE"] != base["GUIDANCE"]
    redescribed = codegen.load_table(_edited_table(tmp_path, "hazard level 0..3", "danger level 0..3"))
    assert {m.name: m.crc_extra for m in redescribed.messages} == base


@pytest.mark.parametrize(("old", "new", "match"), [
    ('type = "u16", unit = "ms", description = "upper', 'type = "u17", unit = "ms", description = "upper',
     "unknown type"),
    ("id = 4\n", "id = 3\n", "duplicated"),
    ('type = "u8", count = 4', 'type = "u32", count = 14', "exceeds"),
    ('enum = "SpeedCue"', 'enum = "Nope"', "unknown enum"),
])
def test_bad_tables_are_rejected_with_a_clear_error(tmp_path: Path, old: str, new: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        codegen.load_table(_edited_table(tmp_path, old, new))
