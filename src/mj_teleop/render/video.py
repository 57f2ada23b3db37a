"""Encoding: the frames of a run to an H.264 MP4 with PyAV (imported when a video is written).

libx264, yuv420p, a fixed thread count and no wall-clock metadata, so
identical input gives identical bytes on a given machine and library build;
the file is written to a temporary name in the target folder and renamed at
the end, so an error leaves no partial video.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterator
from fractions import Fraction
from pathlib import Path

import numpy as np

from mj_teleop.files import atomic_output
from mj_teleop.render.frames import FrameRenderer
from mj_teleop.render.playback import fps_fraction, frame_times
from mj_teleop.render.settings import VideoSettings, check_fps, check_video_settings
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

__all__ = ["X264_OPTIONS", "X264_THREADS", "check_jointed_settings", "write_video"]

#: libx264 settings: speed over size (the scene is simple), fixed threads for determinism.
X264_OPTIONS = {"preset": "superfast", "crf": "20"}
X264_THREADS = 2


def write_video(traj: Trajectory, scene: Scene, path: str | Path,
                settings: VideoSettings = VideoSettings(),  # noqa: B008 - frozen, immutable
                progress: Callable[[int, int], None] | None = None) -> Path:
    """Render ``traj`` and write an H.264 MP4 to ``path`` (temp file, then rename).

    Rendering (this thread, plus Mesa's) and encoding (a worker thread, libx264's
    own threads) overlap through a short queue of frame copies.

    A scene of arms with many joints draws both whole arms in 3D (``render.jointed``),
    in either layout.  Returns the path.  Raises ``RenderError`` if GL is
    unavailable, ``SceneError`` for settings the renderer, the encoder or a jointed
    video does not take (``check_video_settings``), before anything is written.
    """
    path = Path(path)
    check_video_settings(settings.width, settings.height, settings.fps, settings.camera,
                         layout=settings.layout, jointed=scene.arms.jointed)
    if len(traj) > 1:
        check_fps(settings.fps, float(traj.t[1] - traj.t[0]))
    times = frame_times(traj, settings.fps)
    total = len(times)
    if scene.arms.jointed:  # both whole arms in 3D (render.jointed)
        check_jointed_settings(scene, settings)
        from mj_teleop.render.jointed import JointedView

        with atomic_output(path, suffix=".mp4") as tmp, \
                JointedView(scene, settings.width, settings.height, traj,
                            settings.camera, settings.layout) as view:
            _encode(tmp, settings, view.frames(traj, settings.fps), total, progress)
        return path
    with atomic_output(path, suffix=".mp4") as tmp:
        with FrameRenderer(scene, settings.width, settings.height, settings.camera,
                           layout=settings.layout, traj=traj) as fr:
            _encode(tmp, settings, fr.frames(traj, settings.fps), total, progress)
    return path


def check_jointed_settings(scene: Scene, settings: VideoSettings) -> None:
    """A video of arms with many joints is drawn through a camera framed on the run
    (``render.jointed.CAMERAS``): any other camera is refused (``SceneError``)."""
    from mj_teleop.errors import SceneError
    from mj_teleop.render.jointed import CAMERAS

    where = f"{scene.path or scene.name}: arms.model = {scene.arms.model!r}"

    if settings.camera not in CAMERAS:
        raise SceneError(f"{where}: --camera {settings.camera}: a video of arms with many "
                         "joints frames its own cameras on the run: "
                         + ", ".join(f"{k!r} ({v})" for k, v in CAMERAS.items()))


def _encode(tmp: Path, settings: VideoSettings, frames: Iterator[np.ndarray], total: int,
            progress: Callable[[int, int], None] | None) -> None:
    """``frames`` to an H.264 MP4 at ``tmp``: libx264, yuv420p, fixed threads."""
    import av

    rate = fps_fraction(settings.fps)
    container = av.open(str(tmp), mode="w", format="mp4")
    try:
        stream = container.add_stream("libx264", rate=rate)
        stream.width, stream.height = settings.width, settings.height
        stream.pix_fmt = "yuv420p"
        stream.time_base = Fraction(rate.denominator, rate.numerator)
        stream.options = dict(X264_OPTIONS)
        stream.codec_context.thread_count = X264_THREADS
        _encode_all(container, stream, frames, total, progress)
    finally:
        container.close()


_DONE = object()


def _encode_all(container, stream, frames: Iterator[np.ndarray], total: int,
                progress: Callable[[int, int], None] | None) -> None:
    """Encode ``frames`` on a worker thread while this one renders the next; the first
    failure on either side is raised here."""
    import av

    q: queue.Queue = queue.Queue(maxsize=4)
    failure: list[BaseException] = []
    done = threading.Event()  # the producer's _DONE was taken

    def encoder() -> None:
        try:
            while True:
                item = q.get()
                if item is _DONE:
                    done.set()
                    break
                k, rgb = item
                frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                frame.pts = k
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
            failure.append(exc)
            # Drain so the producer never blocks; not after its _DONE (a failure in the
            # flush), which no other item follows.
            while not done.is_set() and q.get() is not _DONE:
                pass

    worker = threading.Thread(target=encoder, name="mj-teleop-encoder", daemon=True)
    worker.start()
    try:
        for k, rgb in enumerate(frames):
            if failure:
                break
            q.put((k, np.ascontiguousarray(rgb)))
            if progress is not None and ((k + 1) % 10 == 0 or k + 1 == total):
                progress(k + 1, total)
    finally:
        q.put(_DONE)
        worker.join()
    if failure:
        raise failure[0]
