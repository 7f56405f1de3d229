"""report --videos: which solutions get a clip, and the page with real clips in headless Chromium."""

from __future__ import annotations

import pytest

from modgait.analysis.pareto import PickRequest, pick_index
from modgait.analysis.report import build_html, report_data
from modgait.analysis.videos import ClipSettings, named_picks, render_clips, video_picks
from modgait.core.errors import UserError
from modgait.gait.params import variable_names
from modgait.problem.config import ProblemConfig
from modgait.testing.browser import find_chromium, probe_videos
from modgait.testing.synthetic import synthetic_front

CHROMIUM = find_chromium()
TINY = ClipSettings(seconds=1.0, fps=10.0, size="96x72")


def test_video_picks_follow_the_named_rules_then_spread() -> None:
    df = synthetic_front(30, seed=3)
    want = [pick_index(df, PickRequest(prefer=p)) for p in ("knee", "speed", "load", "stability")]
    assert [p for p, _ in video_picks(df, 3)] == want[:3]
    assert [lbl for _, lbl in video_picks(df, 3)] == ["knee point", "fastest", "least load"]
    six = video_picks(df, 6)
    assert [p for p, _ in six][:4] == want and len({p for p, _ in six}) == 6
    assert [lbl for _, lbl in six][4:] == ["spread", "spread"]
    assert video_picks(df, 0) == [] and video_picks(df.iloc[:0], 3) == []
    one = df.iloc[:1]  # a single solution is the knee, the fastest and the least load at once
    assert video_picks(one, 3) == [(0, "knee point, fastest, least load, most stable")]
    with pytest.raises(UserError, match="--videos"):
        video_picks(df, 13)
    for bad, flag in ((ClipSettings(seconds=0), "--video-seconds"), (ClipSettings(size="95x72"), "--video-size"),
                      (ClipSettings(fps=500), "--video-fps")):
        with pytest.raises(UserError, match=flag):
            bad.check()


def test_video_picks_of_a_run_with_other_objectives() -> None:
    df = synthetic_front(30, seed=3)
    df["detach_risk"] = df["connector_utilisation"]
    objs = ("stability", "detach_risk")
    assert named_picks(objs) == [("knee", "knee point"), ("stability", "most stable"),
                                 ("detach_risk", "least detach risk")]
    want = [pick_index(df, PickRequest(prefer=p), objs) for p in ("knee", "stability", "detach_risk")]
    assert [p for p, _ in video_picks(df, 3, objs)][:len(set(want))] == list(dict.fromkeys(want))
    assert int(df["detach_risk"].to_numpy().argmin()) in [p for p, _ in video_picks(df, 3, objs)]


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None,
                    reason="needs /usr/bin/chromium (Debian package chromium, see scripts/system-deps.sh)")
def test_report_with_videos_plays_them_in_headless_chromium(tmp_path) -> None:
    df = synthetic_front(20, n_legs=4, seed=2)
    cfg = ProblemConfig.model_validate({"robot": "quadruped", "gait": {"pattern": "trot"}})
    clips = render_clips(cfg, df, variable_names(4), 3, TINY, "runs/x")
    assert [c["eval_id"] for c in clips] == [int(df.iloc[p]["eval_id"]) for p, _ in video_picks(df, 3)]
    assert all(c["frames"] == 10 and c["src"].startswith("data:video/mp4;base64,") for c in clips)
    data = report_data(df, variable_names(4), None, {"robot": "quadruped"}, [f"leg {i}" for i in range(1, 5)],
                       12.0, "runs/x")
    page = build_html(data, "videos", None, clips)
    import plotly.offline

    rest = page.replace(plotly.offline.get_plotlyjs(), "")
    assert "http://" not in rest and "https://" not in rest and "<script src" not in rest  # self-contained
    out = probe_videos(page, tmp_path, point=1)
    assert "error" not in out, out
    assert out["n_videos"] == 3 and out["data_uris"] == 3 and out["external"] == []
    assert out["video_points"] == 3  # each clip's point is ringed on the front
    assert all(t > 0.3 for t in out["times"]), out["times"]  # every clip plays (currentTime advances)
    # clicking a ringed point selects it and plays its clip, the others stay paused
    assert out["sel_id"] == str(out["clicked"]) and out["playing"] == [str(out["clicked"])]
    k = out["captions"].index(str(out["clicked"]))
    assert out["after_click"][k]["t"] > 0.3 and not out["after_click"][k]["paused"]
    assert all(a["paused"] for i, a in enumerate(out["after_click"]) if i != k)
