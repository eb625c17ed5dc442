"""Headless renders of a run: the arm, the commanded straight line, the realised trace of P.

Frames come from ``mujoco.Renderer`` (offscreen OpenGL: EGL on a machine without a GPU through
Mesa, else OSMesa), the overlay text from Pillow, the MP4 from the ffmpeg binary that the
``imageio-ffmpeg`` wheel ships; a GIF and key-frame PNGs serve places that cannot play video.
``magnify`` scales the drives' deflection θ − θ_ref by N before drawing, so that the millimetre
errors become visible; the trace follows the drawn (magnified) P.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import AgrosimError

if TYPE_CHECKING:
    from agrosim.engines.base import SimulationResult
    from agrosim.plan import Plan

SAMPLE_BYTES = 1200
"""Memory per sample of the run for the drawn angles and trace [bytes] (IK and FK of each)."""
FRAME_BUFFERS = 8
"""Full frames alive at once while one is drawn, overlaid and encoded."""


def memory_bytes(settings: RenderSettings, end_time_s: float, sample_period_s: float) -> float:
    """Estimated memory of drawing a run of ``end_time_s`` [bytes], besides its simulation.

    The GIF keeps every ``fps // 10``-th frame at half size until it is written; a few full
    frames are alive at any time; the drawn angles and trace take a few hundred bytes a sample.
    """
    frames = int(np.floor(end_time_s * settings.fps + 1e-9)) + 1
    kept = -(-frames // max(1, settings.fps // 10))
    gif = kept * (settings.width // 2) * (settings.height // 2) * 3
    full = FRAME_BUFFERS * settings.width * settings.height * 4
    return gif + full + (end_time_s / sample_period_s + 1) * SAMPLE_BYTES


def frame_count(settings: RenderSettings, end_time_s: float) -> int:
    """Frames of a render of a run of ``end_time_s`` [s], both ends included."""
    return int(np.floor(end_time_s * settings.fps + 1e-9)) + 1


class _Abort(BaseException):
    """Thrown into the encoder so that it kills ffmpeg at once instead of letting it finish."""


LINE_RGBA = np.array([0.1, 0.85, 0.2, 1.0], dtype=np.float32)
"""Colour of the commanded line (bright green)."""
TRACE_RGBA = np.array([0.9, 0.1, 0.6, 1.0], dtype=np.float32)
"""Colour of the realised trace of P (magenta)."""
MAX_TRACE_SEGMENTS = 400


@dataclass(frozen=True)
class RenderSettings:
    """What a render looks like."""

    width: int = 960
    """Frame width [px] (even, for the video encoder)."""
    height: int = 540
    """Frame height [px] (even)."""
    fps: int = 30
    """Frames per second of simulated time."""
    magnify: float = 1.0
    """Factor on the drives' deflection θ − θ_ref in the picture (1: true scale)."""
    draw_path: bool = True
    """Draw the commanded line and the realised trace of P."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 16 <= v <= 4096 and v % 2 == 0):
                raise AgrosimError(
                    f"{name} = {v!r} px is not allowed; use an even number from 16 to 4096"
                )
        if not (isinstance(self.fps, int) and 1 <= self.fps <= 240):
            raise AgrosimError(f"fps = {self.fps!r} is not allowed; use a whole number 1 to 240")
        if not (np.isfinite(self.magnify) and self.magnify >= 1):
            raise AgrosimError(f"magnify = {self.magnify!r} is not allowed; it must be ≥ 1")


def _camera(commanded: NDArray[np.float64] | None = None):
    """The free camera: on Table 1's workspace, or framing a longer commanded path and the arm."""
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.15, 0.55, 0.75)  # the middle of Table 1's workspace
    cam.distance, cam.azimuth, cam.elevation = 3.6, -125.0, -18.0
    if commanded is not None and len(commanded) > 2:
        # The path's points, the base and the highest the elbow can be (2 m up): all in view.
        pts = np.vstack([commanded, [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        cam.lookat[:] = 0.5 * (lo + hi)
        cam.distance = 1.4 * float(np.linalg.norm(hi - lo)) + 0.8
    return cam


def shown_angles(plan: Plan, r: SimulationResult, magnify: float) -> NDArray[np.float64]:
    """Joint angles to draw: the reference plus ``magnify`` × the drives' deflection [rad]."""
    _, q_ref, _, _ = plan.reference.at(plan.nominal, r.t)
    return q_ref + magnify * (r.q - q_ref)


def commanded_polyline(plan: Plan, r: SimulationResult) -> NDArray[np.float64]:
    """The commanded path of P as a polyline (≤ :data:`MAX_TRACE_SEGMENTS` + 1 points) [m].

    A straight line is its two ends; any other reference (a pick cycle) is sampled.
    """
    from agrosim.scenario.path import Reference

    if isinstance(plan.reference, Reference):
        return np.array([plan.path.start_m, plan.path.end_m], dtype=float)
    idx = np.unique(np.linspace(0, r.t.size - 1, MAX_TRACE_SEGMENTS + 1).astype(int))
    return r.p_cmd[idx]


def scene_model(plan: Plan) -> Any:
    """The plan's arm on a floor, with light and sky: the model file included in a scene.

    The scene of the shipped model is ``scene.xml``; for any other model file the same scene is
    built around it, so a render always shows the arm that was simulated.
    """
    import mujoco

    from agrosim.model import SCENE_FILE, model_path

    scene = model_path(SCENE_FILE)
    text = scene.read_text(encoding="utf-8").replace(
        'file="agrorobot.xml"', f'file="{plan.model_file.resolve()}"'
    )
    spec = mujoco.MjSpec.from_string(text)
    return spec.compile()


def frames(
    plan: Plan, r: SimulationResult, settings: RenderSettings
) -> Iterator[NDArray[np.uint8]]:
    """RGB frames (height, width, 3) of the run at ``settings.fps``, overlay included."""
    import mujoco
    from PIL import Image, ImageDraw

    from agrosim.physics.kinematics import forward

    m = scene_model(plan)
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, settings.width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, settings.height)
    d = mujoco.MjData(m)
    arm = plan.nominal
    q_show = shown_angles(plan, r, settings.magnify)
    p_show = forward(arm, q_show)
    dist_mm = 1e3 * np.linalg.norm(r.error, axis=1)
    commanded = commanded_polyline(plan, r)
    n_frames = frame_count(settings, float(r.t[-1]))
    dt = r.t[1] - r.t[0] if r.t.size > 1 else 1.0  # a run shorter than one sample has one frame
    cam = _camera(commanded)
    font = _font(max(12, settings.height // 30))
    with mujoco.Renderer(m, settings.height, settings.width, max_geom=2000) as renderer:
        for f in range(n_frames):
            i = min(round(f / settings.fps / dt), r.t.size - 1)
            d.qpos[:] = q_show[i]
            mujoco.mj_kinematics(m, d)  # frames of the bodies: all the renderer needs
            renderer.update_scene(d, cam)
            scn = renderer.scene
            if settings.draw_path:
                for a, b in itertools.pairwise(commanded):
                    add_segment(scn, a, b, 0.012, LINE_RGBA)
                idx = np.unique(np.linspace(0, i, min(i, MAX_TRACE_SEGMENTS) + 1).astype(int))
                for a, b in itertools.pairwise(idx):
                    add_segment(scn, p_show[a], p_show[b], 0.008, TRACE_RGBA)
            img = Image.fromarray(renderer.render())
            draw = ImageDraw.Draw(img)
            text = f"t = {r.t[i]:6.3f} s   |Δp| = {dist_mm[i]:7.3f} mm" + (
                f"   (deflection ×{settings.magnify:g})" if settings.magnify != 1 else ""
            )
            box = draw.textbbox((12, 10), text, font=font)
            draw.rectangle((box[0] - 6, box[1] - 4, box[2] + 6, box[3] + 4), fill=(0, 0, 0))
            draw.text((12, 10), text, fill=(255, 255, 255), font=font)
            yield np.asarray(img)


def _font(size: int):
    """DejaVu Sans (shipped with matplotlib, so Δ and × render everywhere)."""
    from matplotlib import font_manager
    from PIL import ImageFont

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def add_segment(
    scn,
    a: ArrayLike,
    b: ArrayLike,
    width: float,
    rgba: NDArray[np.float32],
) -> None:
    """Append a capsule from ``a`` to ``b`` [m] to an ``MjvScene`` (if it has room)."""
    import mujoco

    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
    )
    mujoco.mjv_connector(
        g,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        width,
        np.asarray(a, dtype=float),
        np.asarray(b, dtype=float),
    )
    scn.ngeom += 1


def render_run(plan: Plan, r: SimulationResult, out: Path, settings: RenderSettings) -> list[str]:
    """Write ``render.mp4``, ``render.gif`` and ``frame_start/middle/end.png`` into ``out``."""
    import imageio_ffmpeg
    from PIL import Image

    writer = imageio_ffmpeg.write_frames(
        str(out / "render.mp4"),
        (settings.width, settings.height),
        fps=settings.fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=7,
        macro_block_size=2,
    )
    writer.send(None)  # start the encoder
    gif, keep = [], max(1, settings.fps // 10)
    n = frame_count(settings, float(r.t[-1]))
    key: dict[int, list[str]] = {}
    for f, name in ((0, "start"), (n // 2, "middle"), (n - 1, "end")):
        key.setdefault(f, []).append(name)  # one frame may be several (a run of one or two)
    try:
        for f, img in enumerate(frames(plan, r, settings)):
            writer.send(img)
            if f % keep == 0:
                gif.append(Image.fromarray(img).resize((settings.width // 2, settings.height // 2)))
            for name in key.get(f, []):
                Image.fromarray(img).save(out / f"frame_{name}.png")
    except BaseException:  # an error or an interrupt: no video, and no ffmpeg left running
        try:
            writer.throw(_Abort)
        except (_Abort, StopIteration):
            pass
        raise
    writer.close()
    gif[0].save(
        out / "render.gif",
        save_all=True,
        append_images=gif[1:],
        duration=int(1000 * keep / settings.fps),
        loop=0,
    )
    return ["render.mp4", "render.gif", "frame_start.png", "frame_middle.png", "frame_end.png"]
