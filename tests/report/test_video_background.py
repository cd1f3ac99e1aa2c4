"""The run video encoded off the loop's thread (report.video.BackgroundVideo)."""

from __future__ import annotations

import signal
import threading
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from markerservo.errors import OutputError
from markerservo.report.recorder import RunRecorder
from markerservo.report.video import BackgroundVideo, VideoWriter, read_video


def _frame(i: int) -> np.ndarray:
    img = np.full((96, 128, 3), 40, dtype=np.uint8)
    img[20:60, 4 + 3 * i : 20 + 3 * i] = 255  # a bar that moves 3 px a frame
    return img


def _bar_x(img: np.ndarray) -> int:
    return int(np.argmax(img[40, :, 1] > 128))


def test_every_frame_is_written_in_order(tmp_path: Path) -> None:
    video = BackgroundVideo(VideoWriter(tmp_path / "v.mp4", 30, preset="ultrafast"), 2)
    buf = _frame(0)
    for i in range(30):
        buf[:] = _frame(i)  # the caller reuses its buffer: write() copies
        video.write(buf)
    video.submit(lambda: _frame(30))  # a job that draws its frame on the worker
    video.close()
    video.close()  # twice is fine
    codec, frames = read_video(tmp_path / "v.mp4")
    assert codec == "h264" and len(frames) == 31 == video.frames
    assert [_bar_x(f) for f in frames] == pytest.approx([4 + 3 * i for i in range(31)], abs=1)


def test_a_full_queue_blocks_the_caller_until_the_worker_catches_up(tmp_path: Path) -> None:
    gate = threading.Event()
    video = BackgroundVideo(VideoWriter(tmp_path / "v.mp4", 30, preset="ultrafast"), 1)

    def slow() -> np.ndarray:
        gate.wait()
        return _frame(0)

    video.submit(slow)  # the worker takes it and waits at the gate
    video.submit(lambda: _frame(1))  # ... and this one fills the queue
    third = threading.Thread(target=video.submit, args=(lambda: _frame(2),))
    third.start()
    third.join(timeout=0.5)
    blocked = third.is_alive()
    gate.set()
    third.join()
    video.close()
    assert blocked  # back-pressure: nothing is dropped, the caller waits
    assert len(read_video(tmp_path / "v.mp4")[1]) == 3


def test_a_full_disk_in_the_worker_is_an_output_error_in_the_caller(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    path.symlink_to("/dev/full")  # every write fails with ENOSPC
    video = BackgroundVideo(VideoWriter(path, 30, preset="ultrafast"), 2)
    with pytest.raises(OutputError, match="No space left"):
        for i in range(200):  # the worker's error surfaces at a later submit...
            video.write(_frame(i % 20))
        video.close()  # ... or at the latest here
    video.discard()
    assert not path.is_symlink()  # the unfinished file is removed (here: the link)


def test_a_failing_overlay_job_surfaces_at_close(tmp_path: Path) -> None:
    video = BackgroundVideo(VideoWriter(tmp_path / "v.mp4", 30, preset="ultrafast"), 4)

    def broken() -> np.ndarray:
        raise OutputError("cannot draw")

    video.write(_frame(0))
    video.submit(broken)
    with pytest.raises(OutputError, match="cannot draw"):
        video.close()
    assert not (tmp_path / "v.mp4").exists()


def test_the_worker_never_takes_ctrl_c_or_sigterm(tmp_path: Path) -> None:
    masks: list[set[int]] = []

    def probe() -> np.ndarray:
        masks.append(set(signal.pthread_sigmask(signal.SIG_BLOCK, [])))
        return _frame(0)

    video = BackgroundVideo(VideoWriter(tmp_path / "v.mp4", 30, preset="ultrafast"))
    video.submit(probe)
    video.close()
    assert {signal.SIGINT, signal.SIGTERM, signal.SIGHUP} <= masks[0]


def _recorder(out: Path) -> RunRecorder:
    return RunRecorder(out, behavior="chase", scene="unit", seed=0, fps=30, figures=False,
                       background_video=True)  # fmt: skip


def test_recorder_draws_and_encodes_on_the_worker(tmp_path: Path) -> None:
    rec = _recorder(tmp_path)
    for i in range(40):
        rec.sample(i / 30, state="CHASE", command=(0.1, 0.0), detected=True)
        rec.frame_later(i / 30, partial(_frame, i), (128, 96))
    m = rec.close(success=True, reason="done")
    assert m["video_frames"] == 40 and "video.mp4" in m["files"]
    _, frames = read_video(tmp_path / "video.mp4")
    assert [_bar_x(f) for f in frames] == pytest.approx([4 + 3 * i for i in range(40)], abs=1)


def test_recorder_interrupted_mid_run_still_has_a_complete_video(tmp_path: Path) -> None:
    rec = _recorder(tmp_path)
    try:
        for i in range(60):
            if i == 25:
                raise KeyboardInterrupt
            rec.sample(i / 30, state="CHASE", command=(0.1, 0.0))
            rec.frame(i / 30, _frame(i))
    except KeyboardInterrupt:
        m = rec.close(success=False, reason="", interrupted=True)
    assert m["interrupted"] and m["video_frames"] == 25
    assert len(read_video(tmp_path / "video.mp4")[1]) == 25


def test_recorder_on_a_full_disk_drops_the_video_and_says_so(tmp_path: Path) -> None:
    rec = _recorder(tmp_path)
    (tmp_path / "video.mp4").symlink_to("/dev/full")  # the video opens at its first frame
    for i in range(200):
        rec.sample(i / 30, state="CHASE", command=(0.1, 0.0))
        try:
            rec.frame(i / 30, _frame(i % 20))
        except OutputError:  # the worker's error, at a later frame ...
            break
    with pytest.raises(OutputError, match=r"could not write video\.mp4.*No space left"):
        rec.close(success=False, reason="disk full")  # ... or at the latest here
    assert not (tmp_path / "video.mp4").is_symlink()  # no unplayable video is left
    assert (tmp_path / "metrics.json").is_file()


def test_a_run_video_has_every_kept_frame_at_its_stated_rate(tmp_path: Path) -> None:
    import av

    from markerservo import runner

    r = runner.run(runner.RunConfig("chase", "chase", duration=1.0, out_dir=tmp_path,
                                    settle_s=None))  # fmt: skip
    kept = -(-r.metrics["camera_frames"] // runner.VIDEO_EVERY)
    _, frames = read_video(tmp_path / "video.mp4")
    assert len(frames) == r.metrics["video_frames"] == kept > 0
    with av.open(str(tmp_path / "video.mp4")) as c:
        rate = c.streams.video[0].average_rate
        assert rate is not None and float(rate) == pytest.approx(30 / runner.VIDEO_EVERY)
