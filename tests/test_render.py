"""Renders and the viewer: real pixels, a moving arm, the line drawn, the right frame count."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from agrosim.errors import AgrosimError
from agrosim.outputs.render import RenderSettings


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    return {**env, **extra}


def _render(out, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    """``agrosim render --variant III ARGS --out OUT`` in a fresh process."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "agrosim.cli",
            "render",
            "--variant",
            "III",
            *args,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        env=_env(**env),
        check=False,
    )


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "r"
    r = _render(out, "--magnify", "20", "--width", "320", "--height", "180", "--fps", "10")
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def _frame(out, name):
    return np.asarray(Image.open(out / f"frame_{name}.png").convert("RGB")).astype(float)


def test_render_writes_video_gif_and_frames_of_the_asked_size(rendered):
    import imageio_ffmpeg

    out, stdout = rendered
    assert sorted(p.name for p in out.iterdir()) == [
        ".agrosim-run.json",
        "frame_end.png",
        "frame_middle.png",
        "frame_start.png",
        "render.gif",
        "render.mp4",
    ]
    for name in ("start", "middle", "end"):
        assert _frame(out, name).shape == (180, 320, 3)
    reader = imageio_ffmpeg.read_frames(str(out / "render.mp4"))
    meta = next(reader)
    assert tuple(meta["size"]) == (320, 180) and meta["fps"] == 10
    first = np.frombuffer(next(reader), dtype=np.uint8).reshape(180, 320, 3).astype(float)
    reader.close()
    # The video's first frame is the start PNG (up to the codec's loss).
    assert np.abs(first - _frame(out, "start")).mean() < 8
    assert Image.open(out / "render.gif").size == (160, 90)
    assert "OpenGL: egl" in stdout or "OpenGL: osmesa" in stdout


def test_frames_are_not_blank_and_the_arm_moves(rendered):
    out, _ = rendered
    start, end = _frame(out, "start"), _frame(out, "end")
    assert start.std() > 10 and end.std() > 10  # a picture, not a flat colour
    assert np.abs(start - end).mean() > 1.0  # the arm is elsewhere at the end


_FRAME_WITHOUT_PATH = """
import sys
import numpy as np
from PIL import Image
from agrosim import engines
from agrosim.outputs.render import RenderSettings, frames
from agrosim.plan import build_plan
from agrosim.scenario import variant

plan = build_plan(variant("III"))
r = engines.get("mujoco").simulate(plan)
settings = RenderSettings(320, 180, 10, 20.0, draw_path=False)
imgs = list(frames(plan, r, settings))
Image.fromarray(imgs[len(imgs) // 2]).save(sys.argv[1])
"""


def _green(img):
    # Bright green (G > 170; the gripper's green peaks at 153) with little red and blue.
    return (
        (img[..., 1] > 170) & (img[..., 0] < 0.5 * img[..., 1]) & (img[..., 2] < 0.6 * img[..., 1])
    )


def test_commanded_line_is_drawn(rendered, tmp_path):
    out, _ = rendered
    with_line = _green(_frame(out, "middle"))
    # At 320×180 the line is ~2 px wide and ~60 px long.
    assert with_line.sum() > 40, with_line.sum()
    # The same frame rendered without the path overlay has none of those pixels.
    bare = tmp_path / "bare.png"
    r = subprocess.run(
        [sys.executable, "-c", _FRAME_WITHOUT_PATH, str(bare)],
        capture_output=True,
        text=True,
        env=_env(MUJOCO_GL="egl"),
        check=False,
    )
    assert r.returncode == 0, r.stderr
    without = _green(np.asarray(Image.open(bare).convert("RGB")).astype(float))
    assert without.sum() == 0, without.sum()


def test_video_has_the_frames_its_duration_and_rate_imply(rendered):
    import imageio_ffmpeg

    out, _ = rendered
    frames, _secs = imageio_ffmpeg.count_frames_and_secs(str(out / "render.mp4"))
    assert frames == int(1.1 * 10) + 1  # T + tail = 0.6 + 0.5 s at 10 fps, both ends included
    gif = Image.open(out / "render.gif")
    assert gif.n_frames == frames


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Debian's xvfb")
def test_osmesa_fallback_renders(tmp_path):
    r = _render(
        tmp_path / "o", "--width", "160", "--height", "90", "--fps", "5", MUJOCO_GL="osmesa"
    )
    assert r.returncode == 0, r.stderr
    assert _frame(tmp_path / "o", "end").std() > 10


def test_no_backend_is_one_clear_line(monkeypatch):
    import agrosim.outputs.gl as render

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render, "backend_works", lambda name: False)
    with pytest.raises(AgrosimError, match="install Debian's libegl1"):
        render.choose_backend()


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [({"width": 333}, "width = 333"), ({"fps": 0}, "fps = 0"), ({"magnify": 0.5}, "magnify = 0.5")],
)
def test_bad_render_settings(kwargs, needle):
    with pytest.raises(AgrosimError, match=needle):
        RenderSettings(**kwargs)


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Debian's xvfb")
def test_passive_viewer_opens_steps_and_closes():
    r = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1024x768x24",
            sys.executable,
            "-m",
            "agrosim.cli",
            "view",
            "--variant",
            "II",
            "--seconds",
            "3",
        ],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert "viewer closed" in r.stdout
    steps = int(r.stdout.split("stepped ")[1].split()[0])
    assert steps > 1000  # it really stepped (real time: ~4 steps per ms of wall time)


def test_viewer_without_display_is_one_clear_line():
    env = {k: v for k, v in _env().items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run(
        [sys.executable, "-m", "agrosim.cli", "view", "--variant", "II"],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert r.returncode == 2
    assert "no display" in r.stderr and "xvfb-run" in r.stderr
