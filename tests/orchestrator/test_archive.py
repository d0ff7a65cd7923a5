"""Archives that would fill the disk are refused before anything is written, lying ones while
extracting; the extraction caches stay bounded and `drilltwin cache clean` empties them.

The bombs are built cheaply: a deflate stream of zeros is one flushed 1 MiB block (1 kB
compressed) repeated, so a 3 GiB entry is a 3 MB archive written in about two seconds (its CRC).
"""

import os
import struct
import time
import zipfile
import zlib
from pathlib import Path

import pytest

from fmus.errors import InputError
from orchestrator.cosim.archive import EVICTION_GRACE, MiB, Limits, check_expansion
from orchestrator.cosim.fmu import check_archive, extract_once, extraction_cache, load_fmu
from orchestrator.system.ssp_format import SSD_NAME
from orchestrator.system.ssp_read import read_ssp

GiB = 1 << 30
SSD = b'<?xml version="1.0"?><ssd:SystemStructureDescription/>'


def _zeros_stream(mib: int) -> tuple[bytes, int]:
    """(raw deflate stream, CRC-32) of ``mib`` MiB of zero bytes."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    zero = bytes(MiB)
    block = c.compress(zero) + c.flush(zlib.Z_FULL_FLUSH)  # byte-aligned, dictionary reset: repeatable
    crc = 0
    for _ in range(mib):
        crc = zlib.crc32(zero, crc)
    return block * mib + c.flush(zlib.Z_FINISH), crc


def write_zip(path: Path, entries) -> Path:
    """A zip of ``entries`` [(name, raw deflate data, CRC-32, declared size)], written by hand so
    that an entry can be huge (or lie about its size) without compressing anything."""
    out, central = bytearray(), bytearray()
    for name, data, crc, size in entries:
        n = name.encode()
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x5021, crc, len(data), size, len(n), 0) + n + data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x5021, crc, len(data), size,
                               len(n), 0, 0, 0, 0, 0o644 << 16, offset) + n
    cd_offset = len(out)
    out += central + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries), len(central), cd_offset, 0)
    path.write_bytes(bytes(out))
    return path


def small(name: str, data: bytes):
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return name, c.compress(data) + c.flush(), zlib.crc32(data), len(data)


@pytest.fixture(scope="module")
def zeros_3gib():
    return _zeros_stream(3 * 1024)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("DRILLTWIN_CACHE", str(root))
    for var in ("DRILLTWIN_MAX_EXTRACT", "DRILLTWIN_MAX_RATIO", "DRILLTWIN_CACHE_ENTRIES", "DRILLTWIN_CACHE_SIZE"):
        monkeypatch.delenv(var, raising=False)
    return root


def files_under(root: Path) -> list:
    return [p for p in root.rglob("*") if p.is_file()] if root.exists() else []


def test_a_3_gib_ssp_of_zeros_is_refused_before_anything_is_written(zeros_3gib, cache, tmp_path, capsys, monkeypatch):
    from orchestrator.cli import main

    data, crc = zeros_3gib
    bomb = write_zip(tmp_path / "bomb.ssp", [small(SSD_NAME, SSD), ("resources/zeros.bin", data, crc, 3 * GiB)])
    assert bomb.stat().st_size < 4 * MiB
    with zipfile.ZipFile(bomb) as z:  # a valid zip whose entry declares 3 GiB
        assert z.getinfo("resources/zeros.bin").file_size == 3 * GiB
    with pytest.raises(InputError, match=r"would expand to 3\.0 GiB, more than the limit of 2\.0 GiB"):
        read_ssp(bomb)
    assert main(["ssp", "show", str(bomb)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DRILLTWIN_MAX_EXTRACT" in err, err
    assert files_under(cache) == []
    # over the cap raised, the ratio still refuses it; both raised, the user's trust lets it through
    monkeypatch.setenv("DRILLTWIN_MAX_EXTRACT", "8G")
    with pytest.raises(InputError, match=r"would expand \d+ times its size .* more than the limit of 200"):
        read_ssp(bomb)
    with zipfile.ZipFile(bomb) as z:
        check_expansion(z, bomb, "SSP", Limits(max_bytes=8 * GiB, max_ratio=2000))
    assert files_under(cache) == []


def test_an_fmu_bomb_is_refused_too(zeros_3gib, cache, tmp_path):
    data, crc = zeros_3gib
    bomb = write_zip(tmp_path / "Vendor.fmu", [small("modelDescription.xml", b'<fmiModelDescription fmiVersion="2.0"/>'),
                                               ("resources/table.bin", data, crc, 3 * GiB)])
    with pytest.raises(InputError, match=r"Vendor\.fmu: this FMU would expand to 3\.0 GiB"):
        load_fmu(bomb)
    assert files_under(cache) == []


def test_a_lower_cap_from_the_environment_refuses_a_smaller_archive(cache, tmp_path, monkeypatch):
    data, crc = _zeros_stream(32)
    ssp = write_zip(tmp_path / "big.ssp", [small(SSD_NAME, SSD), ("resources/zeros.bin", data, crc, 32 * MiB)])
    monkeypatch.setenv("DRILLTWIN_MAX_EXTRACT", "16M")
    with pytest.raises(InputError, match=r"32\.0 MiB, more than the limit of 16\.0 MiB"):
        read_ssp(ssp)
    assert files_under(cache) == []
    monkeypatch.setenv("DRILLTWIN_MAX_EXTRACT", "plenty")
    with pytest.raises(InputError, match="DRILLTWIN_MAX_EXTRACT='plenty' is not a size"):
        read_ssp(ssp)


def test_an_archive_lying_about_its_sizes_is_stopped_while_extracting(cache, tmp_path, monkeypatch):
    """It declares 1 kB but its stream holds 64 MiB: no more than the declared size is written,
    the checksum fails, and nothing is left in the cache."""
    data, crc = _zeros_stream(64)
    liar = write_zip(tmp_path / "liar.ssp", [small(SSD_NAME, SSD), ("resources/zeros.bin", data, crc, 1024)])
    monkeypatch.setenv("DRILLTWIN_MAX_EXTRACT", "16M")
    with pytest.raises(InputError, match=r"entry 'resources/zeros\.bin' is corrupt .*not a valid SSP"):
        read_ssp(liar)
    assert files_under(cache) == []


def _tiny_ssp(tmp_path: Path, k: int, size: int = 0) -> Path:
    return write_zip(tmp_path / f"s{k}.ssp", [small(SSD_NAME, SSD), small("resources/data.bin", bytes([k]) * (size or k + 1))])


def _extract(ssp: Path) -> Path:
    with check_archive(ssp, "SSP") as z:
        return extract_once(z, ssp, extraction_cache("SSP") / ssp.stem, "SSP")


def _age(folder: Path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(folder / ".complete", (t, t))


def test_the_extraction_cache_evicts_the_least_recently_used(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLTWIN_CACHE_ENTRIES", "2")
    a, b = _extract(_tiny_ssp(tmp_path, 1)), _extract(_tiny_ssp(tmp_path, 2))
    _age(a, 3 * EVICTION_GRACE)
    _age(b, 2 * EVICTION_GRACE)
    c = _extract(_tiny_ssp(tmp_path, 3))
    assert sorted(p.name for p in extraction_cache("SSP").iterdir()) == ["s2", "s3"]
    assert _extract(_tiny_ssp(tmp_path, 2)) == b  # used again: now the most recent
    _age(c, 2 * EVICTION_GRACE)
    _extract(_tiny_ssp(tmp_path, 4))
    assert sorted(p.name for p in extraction_cache("SSP").iterdir()) == ["s2", "s4"]
    # one used within the grace period stays, even over the bound (a run may be loading it)
    _extract(_tiny_ssp(tmp_path, 5))
    assert sorted(p.name for p in extraction_cache("SSP").iterdir()) == ["s2", "s4", "s5"]


def test_the_extraction_cache_is_bounded_in_size(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLTWIN_CACHE_SIZE", "100K")
    first = _extract(_tiny_ssp(tmp_path, 1, size=60 * 1024))
    _age(first, 2 * EVICTION_GRACE)
    _extract(_tiny_ssp(tmp_path, 2, size=60 * 1024))
    assert [p.name for p in extraction_cache("SSP").iterdir()] == ["s2"]


def test_cache_clean_empties_the_extraction_caches(system, cache, tmp_path, capsys):
    from orchestrator.cli import main

    load_fmu(system.components["motor"])  # an FMU extraction
    _extract(_tiny_ssp(tmp_path, 1))  # an SSP extraction
    assert files_under(extraction_cache("FMU")) and files_under(extraction_cache("SSP"))
    assert main(["cache", "clean"]) == 0
    out = capsys.readouterr().out
    assert "removed 1 FMU extraction," in out and "removed 1 SSP extraction," in out, out
    assert files_under(extraction_cache("FMU")) == [] and files_under(extraction_cache("SSP")) == []
    assert main(["cache", "clean"]) == 0  # an empty cache is no error
