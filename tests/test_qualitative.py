import numpy as np

from tae.data import Sequence, write_frame
from tae.reporting.qualitative import pick_frames, qualitative_strip, tracks_for


def test_strip_draws_each_tracker_solid_with_and_dashed_without(tmp_path):
    frames = []
    for i in range(6):
        p = tmp_path / f"{i:03d}.png"
        write_frame(p, np.full((40, 60, 3), 10 * i, np.uint8))
        frames.append(p)
    gt = np.tile([5.0, 5.0, 10.0, 8.0], (6, 1))
    seq = Sequence("car_1", tuple(frames), gt)
    predictions = {"kcf/tae": gt + 1, "kcf/none": gt + 3}
    tracks = tracks_for(predictions, ["kcf", "csrt"], "tae", "none", ["red", "blue"], {"kcf": "KCF", "tae": "TAE"})
    assert [(t.label, t.dashed) for t in tracks] == [("KCF (+TAE)", False), ("KCF", True)]
    out = qualitative_strip([(seq, tracks)], tmp_path / "strip.png", frames_per_row=3)
    assert out.stat().st_size > 1000
    assert pick_frames(6, 3) == [1, 3, 5] and pick_frames(1, 4) == [0]
