"""The FMU binaries link nothing beyond the C runtime and stay mapped after dlclose
(-z nodelete), as docs/design.md §2 requires of every FMU."""

import re
import subprocess
import zipfile

import pytest

from conftest import registry

ALLOWED = {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "ld-linux-x86-64.so.2"}


@pytest.mark.parametrize("name", registry())
def test_needed_libraries_and_nodelete(fmus20, tmp_path, name):
    so = tmp_path / f"{name}.so"
    so.write_bytes(zipfile.ZipFile(fmus20 / f"{name}.fmu").read(f"binaries/linux64/{name}.so"))
    dynamic = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic))
    assert needed and needed <= ALLOWED, needed
    assert re.search(r"FLAGS_1.*NODELETE", dynamic), dynamic
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                             check=True).stdout
    assert len(set(re.findall(r" T (fmi2\w+)", symbols))) == 34
    # The same binary serves FMI 3.0: all 75 functions of fmi3Functions.h.
    assert len(set(re.findall(r" T (fmi3\w+)", symbols))) == 75
