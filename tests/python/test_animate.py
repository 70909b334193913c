"""`shoal simulate --animate`: flock.gif, decoded with Pillow.

The frame count, rate and size are the ones `shoal simulate --help` states; the pictures are
checked against the scenario files: the two planar sources 20 m apart across and 7 m up at one
scale, and the drifting source moving the same distance in the 3D run's top and side views.
"""

import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from PIL import Image

from conftest import fmu_binaries, shoal, shoal_binary
from test_simulate import read_csv
from test_simulate import SCENARIOS, scenario_copy

RED = (255, 0, 0)


@pytest.fixture(scope="module")
def stated():
    """What `shoal simulate --help` promises of flock.gif."""
    text = " ".join(shoal("simulate", "--help").stdout.split())
    frames, fps, seconds = map(int, re.search(r"(\d+) frames at (\d+) fps \((\d+) s", text).groups())
    assert frames == fps * seconds and 10 <= seconds <= 20, text
    size = {kind: tuple(map(int, re.search(kind + r" runs[^()]*\((\d+)x(\d+) px\)", text).groups()))
            for kind in ("planar", "3D")}
    return {"frames": frames, "duration_ms": 1000 // fps, "size": size}


def decode(path):
    """Every frame of the GIF as shown (RGB arrays), and each frame's duration (ms)."""
    frames, durations = [], []
    with Image.open(path) as im:
        assert im.format == "GIF" and im.info.get("loop") == 0  # loops forever
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
            frames.append(np.asarray(im.convert("RGB")))
    return frames, durations


def simulate(tmp_path, scenario, *args):
    out = tmp_path / "run"
    shoal("simulate", str(scenario), "--out", str(out), "--quiet", "--no-plots", "--animate", *args)
    return out


def check_animation(out, stated, kind):
    gif = out / "flock.gif"
    assert gif.stat().st_mode & 0o777 == 0o644
    # Written through a temporary file: none is left beside it.
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp")]
    frames, durations = decode(gif)
    assert len(frames) == stated["frames"]
    assert set(durations) == {stated["duration_ms"]}
    w, h = stated["size"][kind]
    assert all(f.shape == (h, w, 3) for f in frames)
    # It moves: the first and last frames differ, and most frames differ from the one before.
    assert not np.array_equal(frames[0], frames[-1])
    changed = sum(not np.array_equal(a, b) for a, b in zip(frames, frames[1:]))
    assert changed > len(frames) // 2, changed
    return frames


def red_marks(frame, x0=0, x1=None):
    """Centroids (x, y) in pixels of the red source crosses between columns x0 and x1, the
    crosses told apart by gaps of more than 20 px across."""
    ys, xs = np.nonzero(np.all(frame[:, x0:x1] == RED, axis=2))
    assert len(xs) > 0, "no source marked"
    order = np.argsort(xs)
    xs, ys = xs[order] + x0, ys[order]
    groups = np.split(np.arange(len(xs)), np.nonzero(np.diff(xs) > 20)[0] + 1)
    return [(xs[g].mean(), ys[g].mean()) for g in groups]


def test_3d_animation_short_run_top_and_side_views(tmp_path, stated, fmus20):
    # 5 s at 0.1 s: 51 rows for 150 frames (positions between rows are interpolated).
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {'model = "hippocampus"': 'model = "perfect"'})
    out = simulate(tmp_path, sc, "--fmus", str(fmus20), "--stop", "5")
    frames = check_animation(out, stated, "3D")
    # One source at (1, 8, 5) in both views, at the same x: the views share the x scale and
    # are the two halves of the frame.
    w = frames[0].shape[1]
    (top,) = red_marks(frames[0], 0, w // 2)
    (side,) = red_marks(frames[0], w // 2)
    assert side[0] - top[0] == pytest.approx(w / 2, abs=1.0)


def test_3d_animation_follows_the_drifting_source(tmp_path, stated):
    # The source drifts 0.1 m/s along x (north) for 60 s: 6 m to the right in both views, at
    # the same height.
    sc = scenario_copy(tmp_path, "time-varying.toml", {'model = "hippocampus"': 'model = "perfect"'})
    out = simulate(tmp_path, sc, "--stop", "60")
    frames = check_animation(out, stated, "3D")
    w = frames[0].shape[1]
    moves = []
    for x0, x1 in ((0, w // 2), (w // 2, None)):
        (a,), (b,) = red_marks(frames[0], x0, x1), red_marks(frames[-1], x0, x1)
        moves.append((b[0] - a[0], b[1] - a[1]))
    (top_dx, top_dy), (side_dx, side_dy) = moves
    assert top_dx > 30 and top_dx == pytest.approx(side_dx, abs=1.0)
    assert abs(top_dy) < 1.0 and abs(side_dy) < 1.0


def test_planar_animation_over_the_field(tmp_path, stated):
    out = simulate(tmp_path, SCENARIOS / "planar-two-sources.toml", "--stop", "30")
    frames = check_animation(out, stated, "planar")
    # Sources at (-3, 12) and (17, 5): the second 20 m to the right (x across) and 7 m lower
    # (y up, pixel rows down), at one scale for both axes.
    (x1, y1), (x2, y2) = red_marks(frames[0])
    assert (x2 - x1) / (y2 - y1) == pytest.approx(20 / 7, rel=0.01)
    # The field's shading of trajectories.png: bands of (s, s, 255), s from 255 down to 135.
    colours = {tuple(c) for c in np.unique(frames[0].reshape(-1, 3), axis=0)}
    bands = {c for c in colours if c[2] == 255 and c[0] == c[1] and 135 <= c[0] < 255}
    assert len(bands) >= 8, sorted(bands)


def test_a_failed_animation_leaves_no_partial_file_and_says_why(tmp_path, fmus20):
    # A folder in flock.gif's place: the finished GIF cannot be renamed onto it.
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {'model = "hippocampus"': 'model = "perfect"'})
    out = tmp_path / "run"
    (out / "flock.gif").mkdir(parents=True)
    r = shoal("simulate", str(sc), "--out", str(out), "--quiet", "--animate", "--fmus", str(fmus20),
              "--stop", "2", check=False)
    assert r.returncode == 1
    gif = out / "flock.gif"
    assert f"animation: {gif}: " in r.stderr, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["errors"][0].startswith(f"animation: {gif}: ")
    assert gif.is_dir() and not list(gif.iterdir())
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp")]
    # The run itself and its plots are whole.
    _, rows = read_csv(out / "results.csv")
    assert len(rows) == 21 and rows[-1][0] == 2.0
    assert (out / "trajectories.png").stat().st_size > 10_000


def test_ctrl_c_while_the_gif_is_written_stops_it_and_leaves_nothing_half_written(tmp_path, fmus20):
    """Ctrl-C while flock.gif was being written was ignored, and shoal exited 0. It stops the
    animation before its next frame, removes the temporary file, says so in the summary
    (status interrupted) and exits with 1, as an interrupted run does; the run's results stay."""
    sc = scenario_copy(tmp_path, "source-seeking-3d.toml", {'model = "hippocampus"': 'model = "perfect"'})
    out = tmp_path / "run"
    out.mkdir()
    p = subprocess.Popen([str(shoal_binary()), "simulate", str(sc), "--out", str(out), "--quiet", "--no-plots",
                          "--animate", "--fmus", str(fmus20), "--stop", "5"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "SHOAL_FMU_BINARIES": str(fmu_binaries())})
    # The GIF's temporary file appears once its frames are being encoded.
    deadline = time.monotonic() + 120
    while not [q for q in out.iterdir() if q.name.startswith(".tmp")]:
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.002)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1, err
    assert "interrupted (Ctrl-C) after the run: flock.gif not made (no partial file is left)" in err, err
    assert not (out / "flock.gif").exists()
    assert not [q.name for q in out.iterdir() if q.name.startswith(".tmp")]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "flock.gif not made" in summary["failure"], summary
    assert summary["simulated_time_s"] == 5.0 and "measured" in summary["sampled_loop"]
    _, rows = read_csv(out / "results.csv")
    assert len(rows) == 51 and rows[-1][0] == 5.0

