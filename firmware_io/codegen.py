"""Generate the Python codec and the C header from the one message table, ``messages.toml``.

Run ``python -m mhhtof.firmware_io.codegen`` after editing the table; ``--out-dir DIR`` writes elsewhere
(the sync test regenerates into a temporary folder and compares byte for byte with the committed files).
``--check`` exits 1 when the committed files are stale.

Outputs (SPEC §16, STYLE "Protocol as data"):
- ``messages_generated.py``: enums, one NamedTuple per message with ``pack()`` / ``unpack()``, ids,
  payload lengths and CRC_EXTRA, and ``MESSAGES`` (id -> :class:`MessageSpec`).
- ``c/mhhtof_messages.h``: C99, no dynamic memory: enums, structs, little-endian pack/unpack inline
  functions, ``mhhtof_msg_info()`` (payload length and CRC_EXTRA by id), and, behind
  ``MHHTOF_MESSAGES_WITH_PRINT``, a printf-based field dump the test driver uses.
- ``PROTOCOL.md``: the protocol reference for people (messages, offsets, units, enums).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from mhhtof.firmware_io.crc import crc_extra

PACKAGE_DIR = Path(__file__).resolve().parent
TABLE_PATH = PACKAGE_DIR / "messages.toml"
PY_OUT_NAME = "messages_generated.py"
C_OUT_NAME = "c/mhhtof_messages.h"
DOC_OUT_NAME = "PROTOCOL.md"

# type -> (struct code, size in bytes, C type, min, max)
_TYPES: dict[str, tuple[str, int, str, float, float]] = {
    "u8": ("B", 1, "uint8_t", 0, 0xFF),
    "u16": ("H", 2, "uint16_t", 0, 0xFFFF),
    "u32": ("I", 4, "uint32_t", 0, 0xFFFFFFFF),
    "i8": ("b", 1, "int8_t", -0x80, 0x7F),
    "i16": ("h", 2, "int16_t", -0x8000, 0x7FFF),
    "i32": ("i", 4, "int32_t", -0x80000000, 0x7FFFFFFF),
    "f32": ("f", 4, "float", float("-inf"), float("inf")),
}


@dataclass(frozen=True)
class FieldDef:
    name: str
    type: str
    count: int
    unit: str
    description: str
    enum: str | None


@dataclass(frozen=True)
class MessageDef:
    id: int
    name: str
    description: str
    fields: tuple[FieldDef, ...]

    @property
    def payload_len(self) -> int:
        return sum(_TYPES[f.type][1] * f.count for f in self.fields)

    @property
    def crc_extra(self) -> int:
        return crc_extra(self.name, [(f.name, f.type, f.count) for f in self.fields])

    @property
    def struct_format(self) -> str:
        return "<" + "".join((f"{f.count}" if f.count != 1 else "") + _TYPES[f.type][0] for f in self.fields)

    @property
    def class_name(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_"))


@dataclass(frozen=True)
class EnumDef:
    name: str
    description: str
    values: tuple[tuple[str, int], ...]
    is_flags: bool


@dataclass(frozen=True)
class Table:
    version: int
    max_frame_bytes: int
    header_bytes: int
    crc_bytes: int
    enums: tuple[EnumDef, ...]
    messages: tuple[MessageDef, ...]
    source_sha256: str

    @property
    def max_payload_bytes(self) -> int:
        # COBS adds one byte per started 254-byte block; every frame here is < 254 raw bytes, so the
        # encoded frame is raw + 1 bytes, plus the 0x00 delimiter.
        return self.max_frame_bytes - 2 - self.header_bytes - self.crc_bytes


def _ident(text: str, what: str) -> str:
    if not text or not text.replace("_", "").isalnum() or text[0].isdigit():
        raise ValueError(f"{what}: {text!r} is not an identifier")
    return text


def load_table(path: Path = TABLE_PATH) -> Table:
    """Parse and validate the message table; ValueError names the offending entry."""
    raw_bytes = path.read_bytes()
    data = tomllib.loads(raw_bytes.decode("utf-8"))
    proto = data.get("protocol", {})
    enums = []
    for enum_name, spec in sorted(data.get("enums", {}).items()):
        values = tuple(sorted(((k, int(v)) for k, v in spec["values"].items()), key=lambda kv: kv[1]))
        enums.append(EnumDef(_ident(enum_name, "enum"), spec.get("description", ""), values,
                             "bit set" in spec.get("description", "")))
    enum_names = {e.name for e in enums}
    messages = []
    ids: set[int] = set()
    names: set[str] = set()
    for m in data.get("messages", []):
        name = _ident(m["name"], "message name")
        mid = int(m["id"])
        if not 0 <= mid <= 255 or mid in ids:
            raise ValueError(f"message {name}: id {mid} is out of 0..255 or duplicated")
        if name in names:
            raise ValueError(f"message {name}: duplicated name")
        ids.add(mid)
        names.add(name)
        fields = []
        for f in m["fields"]:
            fname = _ident(f["name"], f"{name} field")
            if f["type"] not in _TYPES:
                raise ValueError(f"{name}.{fname}: unknown type {f['type']!r} (know {sorted(_TYPES)})")
            count = int(f.get("count", 1))
            if not 1 <= count <= 64:
                raise ValueError(f"{name}.{fname}: count {count} out of 1..64")
            enum = f.get("enum")
            if enum is not None and enum not in enum_names:
                raise ValueError(f"{name}.{fname}: unknown enum {enum!r}")
            fields.append(FieldDef(fname, f["type"], count, f.get("unit", ""), f.get("description", ""), enum))
        messages.append(MessageDef(mid, name, m.get("description", ""), tuple(fields)))
    table = Table(int(proto.get("version", 1)), int(proto.get("max_frame_bytes", 64)),
                  int(proto.get("header_bytes", 3)), int(proto.get("crc_bytes", 2)), tuple(enums),
                  tuple(sorted(messages, key=lambda m: m.id)), hashlib.sha256(raw_bytes).hexdigest())
    for m in table.messages:
        if m.payload_len > table.max_payload_bytes:
            raise ValueError(f"message {m.name}: payload {m.payload_len} B exceeds {table.max_payload_bytes} B "
                             f"(a frame is at most {table.max_frame_bytes} B)")
    return table


# ----------------------------------------------------------------------------------------------- Python
def _py_field_type(f: FieldDef) -> str:
    scalar = "float" if f.type == "f32" else "int"
    return f"tuple[{', '.join([scalar] * f.count)}]" if f.count != 1 else scalar


def generate_python(table: Table) -> str:
    out: list[str] = []
    w = out.append
    w('"""Python codec of the mhhtof serial protocol.\n\nGENERATED by ``python -m mhhtof.firmware_io.codegen`` '
      'from ``messages.toml``; do not edit.\n"""\n')
    w("from __future__ import annotations\n")
    w("import enum")
    w("import struct")
    w("from typing import NamedTuple\n")
    w(f"TABLE_SHA256 = {table.source_sha256!r}")
    w(f"PROTOCOL_VERSION = {table.version}")
    w(f"MAX_FRAME_BYTES = {table.max_frame_bytes}")
    w(f"HEADER_BYTES = {table.header_bytes}")
    w(f"CRC_BYTES = {table.crc_bytes}")
    w(f"MAX_PAYLOAD_BYTES = {table.max_payload_bytes}\n")
    for e in table.enums:
        base = "enum.IntFlag" if e.is_flags else "enum.IntEnum"
        w(f"\nclass {e.name}({base}):")
        w(f'    """{e.description}"""\n')
        for k, v in e.values:
            w(f"    {k} = {v}")
        w("")
    w("\nclass FieldInfo(NamedTuple):")
    w('    """One field of the table: name, type, element count, unit, description."""\n')
    w("    name: str\n    type: str\n    count: int\n    unit: str\n    description: str\n")
    for m in table.messages:
        w(f"\n_{m.name}_STRUCT = struct.Struct({m.struct_format!r})\n")
        w(f"\nclass {m.class_name}(NamedTuple):")
        w(f'    """{m.description}\n')
        for f in m.fields:
            unit = f" [{f.unit}]" if f.unit else ""
            w(f"    {f.name}: {f.type}{'[' + str(f.count) + ']' if f.count != 1 else ''}{unit} -- {f.description}")
        w('    """\n')
        for f in m.fields:
            w(f"    {f.name}: {_py_field_type(f)}")
        w("")
        w(f"    MSG_ID = {m.id}")
        w(f"    NAME = {m.name!r}")
        w(f"    PAYLOAD_LEN = {m.payload_len}")
        w(f"    CRC_EXTRA = {m.crc_extra}")
        w("    FIELDS = (")
        for f in m.fields:
            w(f"        FieldInfo({f.name!r}, {f.type!r}, {f.count}, {f.unit!r}, {f.description!r}),")
        w("    )\n")
        args = ", ".join(f"*self.{f.name}" if f.count != 1 else f"self.{f.name}" for f in m.fields)
        w("    def pack(self) -> bytes:")
        w('        """Payload bytes (little-endian); ValueError names a field that does not fit its type."""')
        w("        try:")
        w(f"            return _{m.name}_STRUCT.pack({args})")
        w("        except (struct.error, TypeError) as exc:")
        w(f"            raise ValueError(_explain(self, {m.name!r}, exc)) from None\n")
        w("    @classmethod")
        w(f"    def unpack(cls, payload: bytes | bytearray | memoryview) -> {m.class_name}:")
        w(f'        """Decode exactly {m.payload_len} payload bytes."""')
        w(f"        v = _{m.name}_STRUCT.unpack(payload)")
        parts = []
        i = 0
        for f in m.fields:
            parts.append(f"tuple(v[{i}:{i + f.count}])" if f.count != 1 else f"v[{i}]")
            i += f.count
        w(f"        return cls({', '.join(parts)})\n")
    w("\n_RANGES = {")
    for name, (_, _, _, lo, hi) in _TYPES.items():
        if name != "f32":
            w(f"    {name!r}: ({int(lo)}, {int(hi)}),")
    w("}\n")
    w("\ndef _explain(msg: NamedTuple, name: str, exc: Exception) -> str:")
    w("    for info, value in zip(msg.FIELDS, msg):  # type: ignore[attr-defined]")
    w("        values = value if info.count != 1 else (value,)")
    w("        if info.count != 1 and (not isinstance(value, (tuple, list)) or len(value) != info.count):")
    w("            return f'{name}.{info.name}: needs {info.count} values, got {value!r}'")
    w("        for v in values:")
    w("            if info.type == 'f32':")
    w("                if not isinstance(v, (int, float)):")
    w("                    return f'{name}.{info.name}: {v!r} is not a number'")
    w("                continue")
    w("            lo, hi = _RANGES[info.type]")
    w("            if not isinstance(v, int) or not lo <= v <= hi:")
    w("                return f'{name}.{info.name}: {v!r} is not an integer in {lo}..{hi} ({info.type})'")
    w("    return f'{name}: {exc}'\n")
    w("\nclass MessageSpec(NamedTuple):")
    w('    """What the framing layer needs to know about one message id."""\n')
    w("    msg_id: int\n    name: str\n    cls: type\n    payload_len: int\n    crc_extra: int\n")
    w("\nMESSAGES: dict[int, MessageSpec] = {")
    for m in table.messages:
        w(f"    {m.id}: MessageSpec({m.id}, {m.name!r}, {m.class_name}, {m.payload_len}, {m.crc_extra}),")
    w("}")
    w("MESSAGE_BY_NAME: dict[str, MessageSpec] = {spec.name: spec for spec in MESSAGES.values()}")
    w("")
    w("__all__ = [")
    for e in table.enums:
        w(f"    {e.name!r},")
    for m in table.messages:
        w(f"    {m.class_name!r},")
    w("    'FieldInfo', 'MessageSpec', 'MESSAGES', 'MESSAGE_BY_NAME', 'TABLE_SHA256', 'PROTOCOL_VERSION',")
    w("    'MAX_FRAME_BYTES', 'HEADER_BYTES', 'CRC_BYTES', 'MAX_PAYLOAD_BYTES',")
    w("]")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------- C
def _c_put(f: FieldDef, src: str, off: int) -> str:
    size = _TYPES[f.type][1]
    if f.type == "f32":
        return f"mhhtof_put_f32(buf + {off}, {src});"
    if f.type.startswith("i"):
        return f"mhhtof_put_u{size * 8}(buf + {off}, (uint{size * 8}_t){src});"
    return f"mhhtof_put_u{size * 8}(buf + {off}, {src});"


def _c_get(f: FieldDef, dst: str, off: int) -> str:
    size = _TYPES[f.type][1]
    if f.type == "f32":
        return f"{dst} = mhhtof_get_f32(buf + {off});"
    if f.type.startswith("i"):
        return f"{dst} = mhhtof_u{size * 8}_to_{f.type}(mhhtof_get_u{size * 8}(buf + {off}));"
    return f"{dst} = mhhtof_get_u{size * 8}(buf + {off});"


def generate_c_header(table: Table) -> str:
    out: list[str] = []
    w = out.append
    w("/* mhhtof serial protocol: messages (C99, no dynamic memory).")
    w(" * GENERATED by `python -m mhhtof.firmware_io.codegen` from messages.toml; do not edit.")
    w(f" * table sha256: {table.source_sha256} */")
    w("#ifndef MHHTOF_MESSAGES_H\n#define MHHTOF_MESSAGES_H\n")
    w("#include <stdint.h>\n#include <string.h>\n")
    w(f"#define MHHTOF_PROTOCOL_VERSION {table.version}")
    w(f"#define MHHTOF_MAX_FRAME_BYTES {table.max_frame_bytes}")
    w(f"#define MHHTOF_HEADER_BYTES {table.header_bytes}")
    w(f"#define MHHTOF_CRC_BYTES {table.crc_bytes}")
    w(f"#define MHHTOF_MAX_PAYLOAD_BYTES {table.max_payload_bytes}\n")
    w("/* Little-endian helpers: byte by byte, so alignment and host endianness never matter. */")
    for bits in (8, 16, 32):
        n = bits // 8
        t = f"uint{bits}_t"
        puts = " ".join(f"p[{i}] = (uint8_t)(v >> {8 * i});" for i in range(n))
        w(f"static inline void mhhtof_put_u{bits}(uint8_t *p, {t} v) {{ {puts} }}")
        gets = " | ".join(f"(({t})p[{i}] << {8 * i})" for i in range(n))
        w(f"static inline {t} mhhtof_get_u{bits}(const uint8_t *p) {{ return ({t})({gets}); }}")
        w(f"static inline int{bits}_t mhhtof_u{bits}_to_i{bits}({t} v) {{ int{bits}_t s; memcpy(&s, &v, {n}); return s; }}")
    w("static inline void mhhtof_put_f32(uint8_t *p, float v) { uint32_t u; memcpy(&u, &v, 4); mhhtof_put_u32(p, u); }")
    w("static inline float mhhtof_get_f32(const uint8_t *p) { uint32_t u = mhhtof_get_u32(p); float v; memcpy(&v, &u, 4); return v; }\n")
    for e in table.enums:
        w(f"/* {e.description} */")
        w(f"enum mhhtof_{_upper(e.name).lower()} {{")
        for k, v in e.values:
            w(f"    MHHTOF_{_upper(e.name)}_{k} = {v},")
        w("};\n")
    for m in table.messages:
        lname = m.name.lower()
        w(f"/* {m.name} (id {m.id}): {m.description} */")
        w(f"#define MHHTOF_MSG_ID_{m.name} {m.id}")
        w(f"#define MHHTOF_MSG_{m.name}_LEN {m.payload_len}")
        w(f"#define MHHTOF_MSG_{m.name}_CRC_EXTRA {m.crc_extra}")
        w("typedef struct {")
        for f in m.fields:
            arr = f"[{f.count}]" if f.count != 1 else ""
            unit = f" [{f.unit}]" if f.unit else ""
            w(f"    {_TYPES[f.type][2]} {f.name}{arr}; /* {f.description}{unit} */")
        w(f"}} mhhtof_{lname}_t;")
        w(f"static inline void mhhtof_{lname}_pack(const mhhtof_{lname}_t *m, uint8_t *buf) {{")
        off = 0
        for f in m.fields:
            size = _TYPES[f.type][1]
            if f.count == 1:
                w(f"    {_c_put(f, 'm->' + f.name, off)}")
            else:
                w(f"    for (int i = 0; i < {f.count}; ++i) {{ {_c_put(f, 'm->' + f.name + '[i]', off).replace('buf + ' + str(off), f'buf + {off} + {size} * i')} }}")
            off += size * f.count
        if off == 0:
            w("    (void)m; (void)buf;")
        w("}")
        w(f"static inline void mhhtof_{lname}_unpack(const uint8_t *buf, mhhtof_{lname}_t *m) {{")
        off = 0
        for f in m.fields:
            size = _TYPES[f.type][1]
            if f.count == 1:
                w(f"    {_c_get(f, 'm->' + f.name, off)}")
            else:
                w(f"    for (int i = 0; i < {f.count}; ++i) {{ {_c_get(f, 'm->' + f.name + '[i]', off).replace('buf + ' + str(off), f'buf + {off} + {size} * i')} }}")
            off += size * f.count
        w("}\n")
    w("/* Payload length and CRC_EXTRA of a message id: 1 for a known id, 0 otherwise. */")
    w("static inline int mhhtof_msg_info(uint8_t msg_id, uint8_t *payload_len, uint8_t *crc_extra) {")
    w("    switch (msg_id) {")
    for m in table.messages:
        w(f"    case {m.id}: *payload_len = {m.payload_len}; *crc_extra = {m.crc_extra}; return 1;")
    w("    default: return 0;\n    }\n}\n")
    w("#ifdef MHHTOF_MESSAGES_WITH_PRINT")
    w("#include <stdio.h>")
    w("/* One line `NAME field=value ...` (the same text the Python tests build), for test drivers only. */")
    w("static inline void mhhtof_print_message(uint8_t msg_id, const uint8_t *buf, FILE *out) {")
    w("    switch (msg_id) {")
    for m in table.messages:
        lname = m.name.lower()
        w(f"    case {m.id}: {{")
        w(f"        mhhtof_{lname}_t m; mhhtof_{lname}_unpack(buf, &m);")
        w(f'        fputs("{m.name}", out);')
        for f in m.fields:
            fmt, cast = _c_printf(f)
            if f.count == 1:
                w(f'        fprintf(out, " {f.name}={fmt}", {cast}m.{f.name});')
            else:
                w(f'        fprintf(out, " {f.name}=");')
                w(f'        for (int i = 0; i < {f.count}; ++i) fprintf(out, i ? ",{fmt}" : "{fmt}", {cast}m.{f.name}[i]);')
        w("        break;\n    }")
    w('    default: fputs("UNKNOWN", out); break;\n    }\n}')
    w("#endif /* MHHTOF_MESSAGES_WITH_PRINT */\n")
    w("#endif /* MHHTOF_MESSAGES_H */")
    return "\n".join(out) + "\n"


def _upper(camel: str) -> str:
    return "".join(("_" + c if c.isupper() and i else c) for i, c in enumerate(camel)).upper()


def _c_printf(f: FieldDef) -> tuple[str, str]:
    if f.type == "f32":
        return "%.9g", "(double)"
    if f.type.startswith("i"):
        return "%ld", "(long)"
    return "%lu", "(unsigned long)"


def format_message(msg: tuple) -> str:
    """The Python twin of the C ``mhhtof_print_message`` line (used by the decoder parity tests)."""
    parts = [msg.NAME]  # type: ignore[attr-defined]
    for info, value in zip(msg.FIELDS, msg):  # type: ignore[attr-defined]
        values = value if info.count != 1 else (value,)
        text = ",".join(format(v, ".9g") if info.type == "f32" else str(int(v)) for v in values)
        parts.append(f"{info.name}={text}")
    return " ".join(parts)


def generate_markdown(table: Table) -> str:
    """The protocol reference for people: every message, field, unit and enum, from the same table."""
    out = ["# mhhtof serial guidance protocol", "",
           "GENERATED by `python -m mhhtof.firmware_io.codegen` from `messages.toml`; do not edit.", "",
           f"Protocol version {table.version}. Frame (SPEC §16): `COBS(seq u8 | msg_id u8 | len u8 | payload | "
           f"crc16 u16 LE) 0x00`, at most {table.max_frame_bytes} bytes, payload at most "
           f"{table.max_payload_bytes} bytes, little-endian. CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over "
           "seq..payload, then over the message's CRC_EXTRA byte (a hash of its name and field types, names and "
           "counts), so peers built from different tables reject each other's frames. Both ends write one 0x00 "
           "before each frame (idle fill: an empty frame is never an error), so a frame whose delimiter is lost "
           "never takes the next frame with it.", "",
           "| id | message | payload bytes | CRC_EXTRA | frame bytes |", "|---:|---|---:|---:|---:|"]
    for m in table.messages:
        frame = m.payload_len + table.header_bytes + table.crc_bytes + 2  # + COBS byte + delimiter
        out.append(f"| {m.id} | {m.name} | {m.payload_len} | {m.crc_extra} | {frame} |")
    for m in table.messages:
        out += ["", f"## {m.name} (id {m.id})", "", m.description, "",
                "| offset | field | type | unit | description |", "|---:|---|---|---|---|"]
        off = 0
        for f in m.fields:
            typ = f"{f.type}[{f.count}]" if f.count != 1 else f.type
            enum = f" (enum {f.enum})" if f.enum else ""
            out.append(f"| {off} | `{f.name}` | {typ} | {f.unit} | {f.description}{enum} |")
            off += _TYPES[f.type][1] * f.count
    out += ["", "## Enums", ""]
    for e in table.enums:
        out.append(f"- **{e.name}** ({e.description}): " + ", ".join(f"{k} = {v}" for k, v in e.values))
    return "\n".join(out) + "\n"


def _outputs(table: Table) -> tuple[tuple[str, str], ...]:
    return ((PY_OUT_NAME, generate_python(table)), (C_OUT_NAME, generate_c_header(table)),
            (DOC_OUT_NAME, generate_markdown(table)))


def generate(out_dir: Path = PACKAGE_DIR, table_path: Path = TABLE_PATH) -> list[Path]:
    """Write every generated file under ``out_dir``; returns their paths."""
    table = load_table(table_path)
    paths = []
    for rel, text in _outputs(table):
        path = out_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8", newline="\n")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=PACKAGE_DIR, help="where to write (default: the package)")
    parser.add_argument("--check", action="store_true", help="exit 1 if the committed files are stale")
    args = parser.parse_args(argv)
    if args.check:
        table = load_table()
        stale = [rel for rel, text in _outputs(table)
                 if not (PACKAGE_DIR / rel).exists() or (PACKAGE_DIR / rel).read_text(encoding="utf-8") != text]
        for rel in stale:
            print(f"stale: {rel} (run python -m mhhtof.firmware_io.codegen)", file=sys.stderr)
        return 1 if stale else 0
    for path in generate(args.out_dir):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
