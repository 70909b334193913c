"""The guide's "Using shoal from other tools" (docs/tools.md): its fmpy and libcosim blocks run as
they stand (shell lines with `target/release/shoal` taken as this build's binary, Python blocks in
this venv's interpreter), in a scratch folder holding only `examples/` beside them, so what the
guide shows a user is what works. (tests/python/test_guide.py runs every shell block of every
page; this test adds the Python blocks of these two sections.)"""

import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

from conftest import ROOT, fmu_binaries, shoal_binary

RUN = ("fmpy, FMI 2.0 and FMI 3.0", "OSP libcosim")


def section(title: str) -> str:
    body = (ROOT / "docs" / "tools.md").read_text()
    sub = body.index(f"\n## {title}\n")
    nxt = body.find("\n## ", sub + 4)
    return body[sub : nxt if nxt >= 0 else len(body)]


def blocks(text: str) -> list[tuple[str, str]]:
    return re.findall(r"```(sh|python)\n(.*?)```", text, flags=re.S)


@pytest.mark.parametrize("title", RUN)
def test_the_blocks_run_as_written(tmp_path, title):
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = dict(os.environ, SHOAL_FMU_BINARIES=str(fmu_binaries()))
    found = blocks(section(title))
    assert [k for k, _ in found] == ["sh", "python"], found
    for kind, code in found:
        if kind == "sh":
            for line in code.splitlines():
                words = shlex.split(line, comments=True)
                if not words:
                    continue
                assert words[0] == "target/release/shoal", line
                subprocess.run([str(shoal_binary()), *words[1:]], cwd=tmp_path, env=env,
                               check=True, capture_output=True, text=True, timeout=300)
        else:
            r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                               capture_output=True, text=True, timeout=300)
            assert r.returncode == 0, r.stderr
            print(r.stdout)
            assert "after" in r.stdout
