"""The guide (README.md and docs/*.md) shows what works (issue 22 item 6).

- Every shell block (```sh, ```bash, ```console) is run, or is preceded by
  `<!-- not run: REASON -->` that gives a reason. A page's blocks run in order, in one scratch
  folder that holds this build's shoal and FMU binaries where a checkout has them
  (`target/release/shoal`, `target/fmu/release`) and the repository's read-only folders beside
  them, so a page is what a user types from the repository's root, top to bottom. A console
  block's `$ ` lines are the commands and the lines under each are output it must print.
- Every relative link points at a file that exists, and an anchor at a heading of that page.
- Every repository path a page names exists, and every `FILE::test_name` is a test in FILE: a
  figure the guide quotes next to a test's name is that test's bound.
- README.md stays short, and the two commands of a fresh machine are `make demo` and
  `make test`.
"""

import os
import pathlib
import re
import subprocess
import sys
import time

import pytest

from conftest import ROOT, fmu_binaries, shoal_binary

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL = ("sh", "bash", "console")
NOT_RUN = re.compile(r"^<!-- not run: (.*\S) -->$")
FENCE = re.compile(r"^```([\w-]*)\n(.*?)^```$", re.M | re.S)
# Read-only folders of the repository the blocks may use, linked into the scratch folder.
LINKED = ("examples", "controllers", "python", "docs")
# A block may take this long: the guide's run blocks are meant to take seconds.
BLOCK_SECONDS = 120


def rel(page: pathlib.Path) -> str:
    return str(page.relative_to(ROOT))


def blocks(page: pathlib.Path) -> list[tuple[str, str, int, str | None]]:
    """(language, code, line number, the not-run reason or None) of each fenced block."""
    text = page.read_text()
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        reason = NOT_RUN.match(before)
        out.append((m.group(1), m.group(2), text.count("\n", 0, m.start()) + 1,
                    reason.group(1) if reason else None))
    return out


def shell_blocks(page):
    return [b for b in blocks(page) if b[0] in SHELL]


def test_the_pages_have_shell_blocks_and_markers_stand_before_one():
    assert sum(len(shell_blocks(p)) for p in PAGES) >= 10
    for page in PAGES:
        text = page.read_text()
        marked = {b[2] for b in shell_blocks(page) if b[3] is not None}
        lines = text.split("\n")
        for i, line in enumerate(lines):
            if "not run" in line and line.startswith("<!--"):
                assert NOT_RUN.match(line), f"{rel(page)}:{i + 1}: write `<!-- not run: REASON -->`"
                assert i + 2 in marked, f"{rel(page)}:{i + 1}: a not-run marker must stand right before a shell block"


@pytest.mark.parametrize("page", PAGES, ids=rel)
def test_every_not_run_block_says_why(page):
    for lang, _, line, reason in shell_blocks(page):
        if reason is not None:
            assert len(reason.split()) >= 3, f"{rel(page)}:{line}: give the reason the block is not run"


def scratch(tmp_path: pathlib.Path) -> dict:
    (tmp_path / "target" / "release").mkdir(parents=True)
    (tmp_path / "target" / "release" / "shoal").symlink_to(shoal_binary())
    (tmp_path / "target" / "fmu").mkdir()
    (tmp_path / "target" / "fmu" / "release").symlink_to(fmu_binaries())
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / ".venv").symlink_to(pathlib.Path(sys.executable).parent.parent)
    return dict(os.environ, SHOAL_FMU_BINARIES=str(fmu_binaries()), OPENBLAS_NUM_THREADS="1")


def console_parts(code: str) -> list[tuple[str, list[str]]]:
    """A console block as (command, the output lines shown under it)."""
    parts: list[tuple[str, list[str]]] = []
    for line in code.splitlines():
        if line.startswith("$ "):
            parts.append((line[2:], []))
        else:
            assert parts, f"a console block starts with a `$ ` command: {line!r}"
            if line.strip():
                parts[-1][1].append(line.strip())
    return parts


def run(command: str, cwd: pathlib.Path, env: dict, where: str) -> str:
    t = time.monotonic()
    r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", command], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=BLOCK_SECONDS)
    took = time.monotonic() - t
    print(f"{where}: {took:.1f} s")
    assert r.returncode == 0, f"{where}: exit {r.returncode}\n{command}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    return r.stdout + r.stderr


RUN_PAGES = [p for p in PAGES if any(b[3] is None for b in shell_blocks(p))]


@pytest.mark.parametrize("page", RUN_PAGES, ids=rel)
def test_the_shell_blocks_run(page, tmp_path):
    env = scratch(tmp_path)
    for lang, code, line, reason in shell_blocks(page):
        if reason is not None:
            continue
        where = f"{rel(page)}:{line}"
        if lang == "console":
            for command, shown in console_parts(code):
                out = run(command, tmp_path, env, where)
                for expected in shown:
                    assert expected in out, f"{where}: `{command}` did not print {expected!r}:\n{out}"
        else:
            run(code, tmp_path, env, where)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: pathlib.Path) -> set[str]:
    text = FENCE.sub("", page.read_text())
    return {slug(m.group(1)) for m in re.finditer(r"^#+ (.*)$", text, re.M)}


LINK = re.compile(r"\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", PAGES, ids=rel)
def test_links_resolve(page):
    text = FENCE.sub("", page.read_text())
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{rel(page)}: link to {target}, which does not exist"
        if anchor:
            assert dest.suffix == ".md", f"{rel(page)}: anchor into {target}"
            assert anchor in anchors(dest), f"{rel(page)}: no heading #{anchor} in {path or rel(page)}"


ROOTS = ("tests", "src", "examples", "python", "controllers", "benches", "docs", "scripts",
         "fmu-core", "fmu-field", "fmu-flock", "fmu-auv", "lpv-file", "lpv-synth",
         "hippocampus-design", "modelDescription")
PATH = re.compile(r"(?<![\w./-])((?:%s)/[\w./*-]*[\w*])(?:::(\w+))?" % "|".join(map(re.escape, ROOTS)))


@pytest.mark.parametrize("page", PAGES, ids=rel)
def test_named_files_and_tests_exist(page):
    if page.name == "interface.md":
        return  # generated, and checked by tests/interface.rs
    text = FENCE.sub("", page.read_text())  # the run blocks are run; these are the prose's
    for m in PATH.finditer(text):
        path, name = m.group(1), m.group(2)
        if any(c in path for c in "*<>"):
            continue
        f = ROOT / path
        assert f.exists(), f"{rel(page)}: names {path}, which does not exist"
        if name:
            body = f.read_text()
            assert re.search(rf"\b(?:def|fn) {name}\b", body), f"{rel(page)}: no test {name} in {path}"


def test_the_readme_is_short_and_a_fresh_machine_needs_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    section = text[text.index("## On a fresh machine"):]
    section = section[: section.index("\n## ", 4)]
    commands = [line.split("#")[0].strip() for _, code, _, _ in
                [b for b in blocks(ROOT / "README.md") if b[1] in section] for line in code.splitlines()]
    assert [c for c in commands if c] == ["make demo", "make test"]
    assert (ROOT / "docs" / "flock.png").stat().st_size < 100_000


def test_the_design_notes_derived_figures():
    """docs/design.md's figures that are derived rather than measured, computed again from the
    formulas it gives and the files it names (§5, §7)."""
    import json
    import math
    import tomllib

    text = (ROOT / "docs" / "design.md").read_text()
    ref = json.loads((ROOT / "controllers" / "reference" / "hippocampus-lpvtools-controllers.json").read_text())
    assert (len(ref["inner"]["points"]), len(ref["outer"]["points"])) == (16, 675)
    assert "inner: 16 points" in text and "outer: 675 points" in text
    # §7: two agents s = 0.5 d apart, a = b, eps = 0.1, d = 7: a |sigma1(||s||_s - d_alpha)| s / sqrt(1 + eps s^2).
    eps, d = 0.1, 7.0
    sigma = lambda z: (math.sqrt(1 + eps * z * z) - 1) / eps  # noqa: E731
    s = 0.5 * d
    z = sigma(s) - sigma(d)
    push = abs(z / math.sqrt(1 + z * z)) * s / math.sqrt(1 + eps * s * s)
    assert f"{push:.2f} a m/s^2" in text
    tv = tomllib.loads((ROOT / "examples" / "scenarios" / "time-varying.toml").read_text())
    w = tv["field"]["sources"][0]["width"][0]
    pull = tv["flock"]["k2"] * math.sqrt(2 * w / math.e)
    assert f"{pull:.2f} m/s^2" in text
    assert f"holds {tv['flock']['a'] * push / pull:.1f}" in text
    planar = tomllib.loads((ROOT / "examples" / "scenarios" / "planar-two-sources.toml").read_text())
    w1, w2 = (src["width"][0] for src in planar["field"]["sources"])
    assert f"1 / sqrt(2 w1) = {1 / math.sqrt(2 * w1):.1f} m" in text
    assert f"1 / sqrt(2 w2) = {1 / math.sqrt(2 * w2):.0f} m" in text
