"""The one error type of a study: its message names the file, the line and the key."""


class StudyError(Exception):
    """A bad study file, base scenario or command line; the message says where and why."""


def line_of(text: str, table: tuple, key: str | None) -> int | None:
    """1-based line of `key` in `table` of a TOML text, or of the table's header when `key` is
    None. `table` is the path of headers, with an int after a name for the n-th (0-based)
    `[[name]]` array table: ("axis", 1) is the second [[axis]]. None when not found (the key
    sits in an inline table or a dotted key)."""
    want = ".".join(str(t) for t in table)
    counts: dict[str, int] = {}
    current = ""
    header_line = 1 if not table else None
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line.startswith("[[") and line.endswith("]]"):
            name = line[2:-2].strip().replace('"', "")
            i = counts.get(name, 0)
            counts[name] = i + 1
            current = f"{name}.{i}"
            if current == want:
                header_line = n
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1].strip().replace('"', "")
            if current == want:
                header_line = n
            continue
        if current == want and key is not None and "=" in line:
            k = line.split("=", 1)[0].strip().strip('"').strip("'")
            if k == key:
                return n
    return header_line if key is None else None


def where(path, text: str, table: tuple, key: str | None) -> str:
    """`FILE, line N, key K` for an error message."""
    n = line_of(text, table, key)
    if n is None and key is not None:
        # A key given as a table of its own ([key], [[key]]), else the enclosing table's header.
        n = line_of(text, (*table, key), None) or line_of(text, (*table, key, 0), None) or line_of(text, table, None)
    name = ".".join(str(t) for t in table if not isinstance(t, int))
    full = f"{name}.{key}" if name and key else (key or name or "(top level)")
    return f"{path}, line {n if n is not None else '?'}, key {full}"
