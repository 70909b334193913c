"""The hippocampus-design examples the Python tests run (crosscheck, judge): through cargo, or a
prebuilt binary named by an environment variable (LPV_SYNTH_CROSSCHECK, LPV_SYNTH_JUDGE)."""

import os


def command(example: str, variable: str) -> list[str]:
    """The command line that runs `example`; its arguments follow."""
    exe = os.environ.get(variable)
    if exe:
        return [exe]
    return ["cargo", "run", "--quiet", "--release", "-p", "hippocampus-design", "--example", example, "--"]
