"""Build ``templates/alm_sheet.xlsm``: the core template plus a VBA project and buttons.

The VBA project (``xl/vbaProject.bin``) is written from the module sources in
``templates/vba/`` as a *source-only* project: every module stream holds just its compressed
source (MS-OVBA 2.4.1) and ``_VBA_PROJECT`` has version 0xFFFF, so Excel compiles the code
when it opens the file (xlwings' own ``quickstart_standalone.xlsm`` is built the same way).
The workbook itself comes from :func:`alm_sheet.workbook.build_template` (the single source of
the layout); this module only adds code names, a status cell, the buttons (a VML drawing whose
``x:FmlaMacro`` binds each button to its macro) and the VBA project, then saves through the
same reproducible writer as every other workbook. Same inputs give the same bytes.
"""

from __future__ import annotations

import io
import re
import struct
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

from .errors import InputError
from .xl import add_status_cells

VBA_DIR = Path(__file__).resolve().parent.parent / "templates" / "vba"
VML_PATH = "xl/drawings/vmlDrawing1.vml"

# (macro in templates/vba/AlmSheet.bas, caption)
BUTTONS = (
    ("Optimize", "Optimize"),
    ("FetchPrices", "Fetch prices"),
    ("PushToBoard", "Push to board"),
    ("RunMPC", "Run MPC"),
)
_WORKBOOK_BASE = "0{00020819-0000-0000-C000-000000000046}"
_SHEET_BASE = "0{00020820-0000-0000-C000-000000000046}"


# --------------------------------------------------------------------------- MS-OVBA compression

def compress(data: bytes) -> bytes:
    """MS-OVBA 2.4.1 CompressedContainer of ``data`` (what VBA stores for source and ``dir``)."""
    out = bytearray(b"\x01")
    for start in range(0, len(data), 4096):
        out += _compress_chunk(data[start:start + 4096])
    return bytes(out)


def _compress_chunk(chunk: bytes) -> bytes:
    body = bytearray()
    heads = {}  # 3-byte prefix -> positions seen, most recent last
    pos, n = 0, len(chunk)
    while pos < n:
        flag_at = len(body)
        body.append(0)
        flags = 0
        for bit in range(8):
            if pos >= n:
                break
            bit_count = max((pos - 1).bit_length(), 4) if pos > 1 else 4
            max_len = (0xFFFF >> bit_count) + 3
            best_len, best_off = 0, 0
            for cand in reversed(heads.get(chunk[pos:pos + 3], ())):
                length = 0
                limit = min(max_len, n - pos)
                while length < limit and chunk[cand + length] == chunk[pos + length]:
                    length += 1
                if length > best_len:
                    best_len, best_off = length, pos - cand
                    if length == limit:
                        break
            if best_len >= 3:
                token = ((best_off - 1) << (16 - bit_count)) | (best_len - 3)
                body += struct.pack("<H", token)
                flags |= 1 << bit
                step = best_len
            else:
                body.append(chunk[pos])
                step = 1
            for p in range(pos, pos + step):
                if p + 3 <= n:
                    heads.setdefault(chunk[p:p + 3], []).append(p)
            pos += step
        body[flag_at] = flags
    if len(body) > 4096:
        # Incompressible full chunk: stored raw (flag bit 0), which must be exactly 4096 bytes.
        if len(chunk) != 4096:
            raise ValueError("a short final chunk did not compress")
        return struct.pack("<H", 0x3000 | 4095) + chunk
    return struct.pack("<H", 0xB000 | (len(body) + 2 - 3)) + bytes(body)


# --------------------------------------------------------------------------- compound file (MS-CFB v3)

_FREE, _END, _FATSECT, _NOSTREAM = 0xFFFFFFFF, 0xFFFFFFFE, 0xFFFFFFFD, 0xFFFFFFFF
_SECTOR, _MINI, _CUTOFF = 512, 64, 4096


def compound_file(streams: dict) -> bytes:
    """An OLE compound file holding ``streams`` ({"VBA/dir": bytes, ...}); storages are implied."""
    # Tree of storages: node = {"name", "kind", "children" | "data"}
    root = {"name": "Root Entry", "kind": 5, "children": {}}
    for path, data in streams.items():
        node = root
        parts = path.split("/")
        for part in parts[:-1]:
            node = node["children"].setdefault(part, {"name": part, "kind": 1, "children": {}})
        node["children"][parts[-1]] = {"name": parts[-1], "kind": 2, "data": bytes(data)}

    entries = []

    def number(node):
        node["id"] = len(entries)
        entries.append(node)
        for child in node.get("children", {}).values():
            number(child)

    number(root)

    fat = []
    sectors = bytearray()

    def add_chain(data, size_unit=_SECTOR):
        count = max(1, -(-len(data) // _SECTOR))
        first = len(fat)
        for i in range(count):
            fat.append(first + i + 1 if i < count - 1 else _END)
        sectors.extend(data.ljust(count * _SECTOR, b"\0"))
        return first

    mini = bytearray()
    minifat = []
    for node in entries:
        if node["kind"] != 2:
            continue
        data = node["data"]
        if len(data) >= _CUTOFF:
            node["start"] = add_chain(data)
        elif data:
            count = -(-len(data) // _MINI)
            node["start"] = len(minifat)
            for i in range(count):
                minifat.append(len(minifat) + 1 if i < count - 1 else _END)
            mini.extend(data.ljust(count * _MINI, b"\0"))
        else:
            node["start"] = _END
    root["start"] = add_chain(bytes(mini)) if mini else _END
    root["size"] = len(mini)
    minifat_start = add_chain(b"".join(struct.pack("<I", v) for v in minifat)) if minifat else _END
    minifat_sectors = -(-len(minifat) * 4 // _SECTOR) if minifat else 0

    def sort_key(node):
        return (len(node["name"]), node["name"].upper())

    def tree(nodes):
        """Balanced binary tree of siblings (all black); returns the root id."""
        if not nodes:
            return _NOSTREAM
        mid = len(nodes) // 2
        node = nodes[mid]
        node["left"] = tree(nodes[:mid])
        node["right"] = tree(nodes[mid + 1:])
        return node["id"]

    for node in entries:
        if node["kind"] in (1, 5):
            node["child"] = tree(sorted(node["children"].values(), key=sort_key))
    root["left"] = root["right"] = _NOSTREAM

    directory = bytearray()
    for node in entries:
        name = node["name"].encode("utf-16-le")
        if len(name) > 62:
            raise ValueError(f"stream name too long: {node['name']}")
        size = node.get("size", len(node.get("data", b"")))
        directory += name.ljust(64, b"\0")
        directory += struct.pack("<HBB", len(name) + 2, node["kind"], 1)
        directory += struct.pack("<III", node.get("left", _NOSTREAM), node.get("right", _NOSTREAM),
                                 node.get("child", _NOSTREAM))
        directory += b"\0" * 16 + b"\0" * 4 + b"\0" * 16  # CLSID, state bits, times
        directory += struct.pack("<IQ", node.get("start", _END) if node["kind"] != 1 else 0, size)
    while len(directory) % _SECTOR:
        directory += b"\0" * 64 + struct.pack("<HBB", 0, 0, 0) + struct.pack("<III", _NOSTREAM, _NOSTREAM,
                                                                             _NOSTREAM) + b"\0" * 52
    dir_start = add_chain(bytes(directory))

    # FAT sectors describe themselves too: grow until they fit.
    n_fat = 1
    while len(fat) + n_fat > n_fat * (_SECTOR // 4):
        n_fat += 1
    if n_fat > 109:
        raise ValueError("VBA project too large for a header-only DIFAT")
    fat_start = len(fat)
    fat.extend([_FATSECT] * n_fat)
    fat.extend([_FREE] * (n_fat * (_SECTOR // 4) - len(fat)))
    sectors.extend(b"".join(struct.pack("<I", v) for v in fat))

    header = bytearray()
    header += bytes.fromhex("D0CF11E0A1B11AE1") + b"\0" * 16
    header += struct.pack("<HHHHH", 0x003E, 0x0003, 0xFFFE, 9, 6) + b"\0" * 6
    header += struct.pack("<IIIIIIIII", 0, n_fat, dir_start, 0, _CUTOFF, minifat_start, minifat_sectors, _END, 0)
    difat = [fat_start + i for i in range(n_fat)] + [_FREE] * (109 - n_fat)
    header += b"".join(struct.pack("<I", v) for v in difat)
    assert len(header) == _SECTOR
    return bytes(header) + bytes(sectors)


# --------------------------------------------------------------------------- VBA project

@dataclass(frozen=True)
class Module:
    name: str
    source: str  # as in templates/vba (LF line ends)
    kind: str  # "module", "class" or "document"

    @property
    def vba_text(self) -> bytes:
        return self.source.replace("\r\n", "\n").replace("\n", "\r\n").encode("cp1252")


def load_modules(folder=VBA_DIR) -> list[Module]:
    """The modules of ``templates/vba`` (``*.bas`` standard, ``*.cls`` class or document)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("VBA source folder not found (alm-sheet must run from its source tree for the .xlsm)",
                         where=str(folder))
    modules = []
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() not in (".bas", ".cls"):
            continue
        text = path.read_text(encoding="cp1252")
        first = text.splitlines()[0] if text else ""
        expected = f'Attribute VB_Name = "{path.stem}"'
        if first != expected:
            raise InputError(f"first line must be {expected!r}", where=f"{path}:1")
        if path.suffix.lower() == ".bas":
            kind = "module"
        elif _WORKBOOK_BASE in text or _SHEET_BASE in text:
            kind = "document"
        else:
            kind = "class"
        modules.append(Module(path.stem, text, kind))
    # Document modules first (ThisWorkbook, then sheets), as Excel writes them.
    order = {"document": 0, "module": 1, "class": 2}
    modules.sort(key=lambda m: (order[m.kind], m.name != "ThisWorkbook", m.name))
    return modules


def _record(rid, data=b""):
    return struct.pack("<HI", rid, len(data)) + data


def _dir_stream(modules, codepage=1252) -> bytes:
    def text(s):
        return s.encode("cp1252")

    def utf16(s):
        return s.encode("utf-16-le")

    out = bytearray()
    out += _record(0x01, struct.pack("<I", 1))  # SysKind: Win32 (Excel accepts it on 64-bit and Mac)
    out += _record(0x02, struct.pack("<I", 0x409))
    out += _record(0x14, struct.pack("<I", 0x409))
    out += _record(0x03, struct.pack("<H", codepage))
    out += _record(0x04, text("VBAProject"))
    out += _record(0x05) + _record(0x40)  # docstring (+ unicode)
    out += _record(0x06) + _record(0x3D)  # help file (+ 2)
    out += _record(0x07, struct.pack("<I", 0))
    out += _record(0x08, struct.pack("<I", 0))
    out += struct.pack("<HIIH", 0x09, 4, 1, 0)  # PROJECTVERSION (its size field is fixed at 4)
    out += _record(0x0C) + _record(0x3C)  # constants
    for name, libid in (
        ("stdole", "*\\G{00020430-0000-0000-C000-000000000046}#2.0#0#C:\\Windows\\System32\\stdole2.tlb#OLE Automation"),
        ("Office", "*\\G{2DF8D04C-5BFA-101B-BDE5-00AA0044DE52}#2.0#0#C:\\Program Files\\Common Files\\Microsoft "
                   "Shared\\OFFICE16\\MSO.DLL#Microsoft Office 16.0 Object Library"),
    ):
        out += _record(0x16, text(name)) + _record(0x3E, utf16(name))
        lib = text(libid)
        out += _record(0x0D, struct.pack("<I", len(lib)) + lib + struct.pack("<IH", 0, 0))
    out += _record(0x0F, struct.pack("<H", len(modules)))
    out += _record(0x13, struct.pack("<H", 0xFFFF))
    for m in modules:
        out += _record(0x19, text(m.name)) + _record(0x47, utf16(m.name))
        out += _record(0x1A, text(m.name)) + _record(0x32, utf16(m.name))
        out += _record(0x1C) + _record(0x48)
        out += _record(0x31, struct.pack("<I", 0))  # source starts at offset 0: no p-code cache
        out += _record(0x1E, struct.pack("<I", 0))
        out += _record(0x2C, struct.pack("<H", 0xFFFF))
        out += _record(0x21 if m.kind == "module" else 0x22)
        out += _record(0x2B)
    out += _record(0x10)
    return bytes(out)


def encrypt(project_id: str, data: bytes, seed: int) -> str:
    """MS-OVBA 2.4.3.2 "data encryption" (used for the CMG, DPB and GC lines), as hex."""
    version = 2
    proj_key = sum(project_id.encode("ascii")) & 0xFF
    out = bytearray([seed, seed ^ version, seed ^ proj_key])
    unencrypted1, encrypted1, encrypted2 = proj_key, seed ^ proj_key, seed ^ version

    def put(byte):
        nonlocal unencrypted1, encrypted1, encrypted2
        enc = byte ^ ((encrypted2 + unencrypted1) & 0xFF)
        out.append(enc)
        encrypted2, encrypted1, unencrypted1 = encrypted1, enc, byte

    for _ in range((seed & 6) // 2):
        put(0)
    for byte in struct.pack("<I", len(data)) + data:
        put(byte)
    return out.hex().upper()


def decrypt(project_id: str, hex_text: str) -> bytes:
    """Inverse of :func:`encrypt` (checks the version and project key)."""
    raw = bytes.fromhex(hex_text)
    seed, version_enc, key_enc = raw[0], raw[1], raw[2]
    if seed ^ version_enc != 2 or seed ^ key_enc != sum(project_id.encode("ascii")) & 0xFF:
        raise ValueError("not encrypted for this project")
    unencrypted1, encrypted1, encrypted2 = seed ^ key_enc, key_enc, version_enc
    plain = []
    for enc in raw[3:]:
        byte = enc ^ ((encrypted2 + unencrypted1) & 0xFF)
        plain.append(byte)
        encrypted2, encrypted1, unencrypted1 = encrypted1, enc, byte
    skip = (seed & 6) // 2
    length = struct.unpack("<I", bytes(plain[skip:skip + 4]))[0]
    return bytes(plain[skip + 4:skip + 4 + length])


def _project_stream(modules, project_id) -> bytes:
    lines = [f'ID="{project_id}"']
    for m in modules:
        lines.append({"document": f"Document={m.name}/&H00000000", "module": f"Module={m.name}",
                      "class": f"Class={m.name}"}[m.kind])
    lines += ['Name="VBAProject"', 'HelpContextID="0"', 'VersionCompatible32="393222000"',
              f'CMG="{encrypt(project_id, bytes(4), 0x8D)}"',  # protection state: none
              f'DPB="{encrypt(project_id, bytes(1), 0x8F)}"',  # password: none
              f'GC="{encrypt(project_id, bytes([0xFF]), 0x91)}"',  # visible
              "", "[Host Extender Info]", "&H00000001={3832D640-CF90-11CF-8E43-00A0C911005A};VBE;&H00000000",
              "", "[Workspace]"]
    lines += [f"{m.name}=0, 0, 0, 0, C" for m in modules]
    return ("\r\n".join(lines) + "\r\n").encode("cp1252")


def vba_project_bin(modules) -> bytes:
    """``xl/vbaProject.bin`` for ``modules`` (deterministic: no times, fixed IDs)."""
    project_id = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "alm-sheet/vbaProject")).upper() + "}"
    wm = b"".join(m.name.encode("cp1252") + b"\0" + m.name.encode("utf-16-le") + b"\0\0" for m in modules) + b"\0\0"
    streams = {
        "PROJECT": _project_stream(modules, project_id),
        "PROJECTwm": wm,
        "VBA/_VBA_PROJECT": bytes([0xCC, 0x61, 0xFF, 0xFF, 0x00, 0x00, 0x00]),
        "VBA/dir": compress(_dir_stream(modules)),
    }
    for m in modules:
        streams[f"VBA/{m.name}"] = compress(m.vba_text)
    return compound_file(streams)


# --------------------------------------------------------------------------- buttons and workbook

def buttons_vml(buttons, row0: int) -> str:
    """Legacy VML drawing with one form button per (macro, caption), on row ``row0`` (0-based)."""
    shapes = []
    for i, (macro, caption) in enumerate(buttons):
        col = i  # one button per column A, B, C, ...
        shapes.append(f"""\
 <v:shape id="_x0000_s{1025 + i}" type="#_x0000_t201" style="position:absolute;z-index:{i + 1};mso-wrap-style:tight" \
o:button="t" fillcolor="buttonFace [67]" strokecolor="windowText [64]" o:insetmode="auto">
  <v:fill color2="buttonFace [67]" o:detectmouseclick="t"/>
  <o:lock v:ext="edit" rotation="t"/>
  <v:textbox style="mso-direction-alt:auto" o:singleclick="f">
   <div style="text-align:center"><font face="Calibri" size="220" color="#000000">{escape(caption)}</font></div>
  </v:textbox>
  <x:ClientData ObjectType="Button">
   <x:Anchor>{col}, 4, {row0}, 2, {col + 1}, -4, {row0 + 2}, -2</x:Anchor>
   <x:PrintObject>False</x:PrintObject>
   <x:AutoFill>False</x:AutoFill>
   <x:FmlaMacro>[0]!{escape(macro)}</x:FmlaMacro>
   <x:TextHAlign>Center</x:TextHAlign>
   <x:TextVAlign>Center</x:TextVAlign>
  </x:ClientData>
 </v:shape>
""")
    return f"""<xml xmlns:v="urn:schemas-microsoft-com:vml" xmlns:o="urn:schemas-microsoft-com:office:office" \
xmlns:x="urn:schemas-microsoft-com:office:excel">
 <o:shapelayout v:ext="edit"><o:idmap v:ext="edit" data="1"/></o:shapelayout>
 <v:shapetype id="_x0000_t201" coordsize="21600,21600" o:spt="201" path="m,l,21600r21600,l21600,xe">
  <v:stroke joinstyle="miter"/>
  <v:path shadowok="f" o:extrusionok="f" strokeok="f" fillok="f" o:connecttype="rect"/>
  <o:lock v:ext="edit" shapetype="t"/>
 </v:shapetype>
{''.join(shapes)}</xml>
"""


_CONTENT_TYPES = """<?xml version="1.0" encoding="UTF-8" standalone="yes"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">\
<Default Extension="bin" ContentType="application/vnd.ms-office.vbaProject"/>\
<Default Extension="vml" ContentType="application/vnd.openxmlformats-officedocument.vmlDrawing"/>\
<Override PartName="/xl/vbaProject.bin" ContentType="application/vnd.ms-office.vbaProject"/></Types>"""


_ROOT_RELS = """<?xml version="1.0" encoding="UTF-8" standalone="yes"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships"/>"""


def build_xlsm_workbook(modules=None, buttons=None, **template_kwargs):
    """The core template (openpyxl Workbook) with code names, status cell, buttons and VBA."""
    from openpyxl.styles import Font

    from . import contract as C
    from .workbook import OpenpyxlStore, build_template, inputs_print_layout

    modules = load_modules() if modules is None else modules
    buttons = BUTTONS if buttons is None else buttons
    wb = build_template(**template_kwargs)
    documents = [m.name for m in modules if m.kind == "document" and m.name != "ThisWorkbook"]
    if "ThisWorkbook" not in [m.name for m in modules] or len(documents) != len(wb.worksheets):
        raise InputError(f"needs ThisWorkbook.cls and one SheetN.cls per sheet ({len(wb.worksheets)}), "
                         f"found {documents}", where=str(VBA_DIR))
    wb.code_name = "ThisWorkbook"
    for ws, code_name in zip(wb.worksheets, sorted(documents)):
        ws.sheet_properties.codeName = code_name

    ws = wb[C.INPUTS_SHEET]
    button_row = ws.max_row + 2  # below everything the template put there (1-based)
    status_row = button_row + 3
    add_status_cells(OpenpyxlStore(wb, "template"), status_row)
    for row in (status_row, status_row + 1):
        ws.cell(row=row, column=1).font = Font(bold=True)
    inputs_print_layout(ws)  # the print area takes in the buttons and these cells (the port is an input)

    archive = zipfile.ZipFile(io.BytesIO(), "a", zipfile.ZIP_DEFLATED)
    archive.writestr("[Content_Types].xml", _CONTENT_TYPES)
    archive.writestr("_rels/.rels", _ROOT_RELS)  # openpyxl looks here for a customUI part
    archive.writestr("xl/vbaProject.bin", vba_project_bin(modules))
    archive.writestr(VML_PATH, buttons_vml(buttons, button_row - 1))
    wb.vba_archive = archive
    ws.legacy_drawing = VML_PATH
    return wb


def xlsm_bytes(**kwargs) -> bytes:
    from .workbook import normalize_zip

    buffer = io.BytesIO()
    build_xlsm_workbook(**kwargs).save(buffer)
    # openpyxl adds the VBA parts in set order (varies between runs): put them last, sorted.
    out = io.BytesIO()
    with zipfile.ZipFile(buffer) as src, zipfile.ZipFile(out, "w") as dst:
        names = src.namelist()
        late = sorted(n for n in names if n in ("xl/vbaProject.bin", VML_PATH))
        for name in [n for n in names if n not in late] + late:
            data = src.read(name)
            if name == "[Content_Types].xml":  # openpyxl writes the Defaults in set order too
                text = data.decode("utf-8")
                defaults = re.findall(r"<Default [^>]*/>", text)
                text = re.sub(r"<Default [^>]*/>", "\0", text)
                for d in sorted(defaults):
                    text = text.replace("\0", d, 1)
                data = text.encode("utf-8")
            elif name == "docProps/core.xml":  # openpyxl stamps the save time
                data = re.sub(rb"(<dcterms:modified[^>]*>)[^<]*", rb"\g<1>2024-01-01T00:00:00Z", data)
            dst.writestr(name, data)
    return normalize_zip(out.getvalue())


def write_xlsm(target, overwrite=True, **kwargs):
    """Write the macro-enabled template to ``target`` (atomically)."""
    from .atomic import check_output, write_bytes_atomic

    target = check_output(target, suffixes=(".xlsm",), what="macro-enabled workbook")
    if target.exists() and not overwrite:
        raise InputError("already exists; use --force to overwrite it", where=str(target))
    write_bytes_atomic(target, xlsm_bytes(**kwargs))
    return target
