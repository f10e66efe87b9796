"""rl.eval's videos: H.264 in an mp4 that browsers play, checked by decoding with ffmpeg (not PyAV)."""

import imageio_ffmpeg
import numpy as np

from rl.eval import _write_video


def test_videos_are_h264_and_decode_to_the_frames_written(tmp_path):
    h, w, n = 45, 63, 6  # odd sides: the writer pads to even ones for yuv420p
    yy, xx = np.mgrid[:h, :w]
    frames = []
    for k in range(n):  # smooth gradients and a square that moves: each frame differs from the others
        f = np.stack([xx * 4, yy * 5, np.full_like(xx, 40 * k)], -1).astype(np.uint8)
        f[10:25, 5 + 8 * k : 20 + 8 * k] = (255, 255, 255)
        frames.append(f)
    path = tmp_path / "videos" / "episode.mp4"
    _write_video(path, frames, fps=4)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    assert meta["codec"].startswith("h264") and meta["pix_fmt"].startswith("yuv420p"), meta
    W, H = meta["size"]
    assert (W, H) == (w + 1, h + 1)
    decoded = [np.frombuffer(b, np.uint8).reshape(H, W, 3)[:h, :w] for b in reader]
    assert len(decoded) == n
    for k, f in enumerate(decoded):
        errors = [np.abs(f.astype(int) - g).mean() for g in frames]
        assert errors[k] < 4.0, (k, errors[k])  # lossy, but close
        assert int(np.argmin(errors)) == k  # and in the order written
    data = path.read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")  # the index first: browsers start playing at once
    assert not list(path.parent.glob(".*.tmp"))  # the temporary name is gone
