"""The 3-D replay page (apps/replay.py), checked in a real headless browser where one is installed."""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.apps.cli import main
from projctl.apps.replay import find_browser, replay_page, screenshot, view

BROWSER = find_browser()
needs_browser = pytest.mark.skipif(BROWSER is None, reason="no Chromium-family browser installed "
                                                          "(on Debian: apt-get install chromium)")


@pytest.fixture(scope="module")
def stewart_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("stewart")
    assert main(["simulate", "stewart", "--duration", "1.0", "--html", "--out", str(out), "--quiet"]) == 0
    return out


def test_page_is_self_contained_and_small(stewart_run):
    page = (stewart_run / "replay.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    # Every script is inline: no src= or href= pointing anywhere, no stylesheet links.
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)=["']https?:""", page)
    assert "MeshCat.Viewer" in page and "handle_command_bytearray" in page
    # play, pause and the time slider in sight: the controls and their Animations folder opened,
    # on the viewer (not over the side panel)
    assert "viewer.gui.open();" in page and "viewer.animator.folder.open()" in page
    assert "body > .dg.main { right: 38vw !important; }" in page
    assert (stewart_run / "replay.html").stat().st_size < 3_000_000
    for text in ("Verdicts", "near-singular", "Metrics", "tracking_error_max_m"):
        assert text in page


def test_the_paper_run_page_meets_its_limits(tmp_path):
    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    from projctl.apps.experiments.paper import desired_path

    res = projctl.simulate(mech, projctl.TrackingController(mech, desired_path(), 480, 45), 3.0, q0=q0, qdot0=qd0)
    start = time.perf_counter()
    page = replay_page(mech, res.arrays(), res.metrics())
    elapsed = time.perf_counter() - start
    assert len(page.encode()) <= 3_000_000
    assert elapsed <= 3.0
    assert "3001 logged samples shown as 91 frames" in page


def test_long_runs_are_subsampled_and_say_so():
    mech = projctl.mechanisms.load("five-bar")
    res = projctl.simulate(mech, projctl.SetpointController(mech, mech.task_value(mech.home)), 40.0, rate=100.0)
    page = replay_page(mech, res.arrays())
    assert "subsampled" in page and "900 frames" in page


def test_view_refuses_a_folder_without_a_run(tmp_path, capsys):
    with pytest.raises(InputError, match="metrics.json"):
        view(tmp_path)
    assert main(["view", str(tmp_path)]) == 2
    assert "metrics.json" in capsys.readouterr().err
    (tmp_path / "metrics.json").write_text(json.dumps({"mechanism": "stewart"}))
    with pytest.raises(InputError, match="log.npz"):
        view(tmp_path)
    wrong = projctl.mechanisms.load("five-bar")
    with pytest.raises(InputError, match="does not belong"):
        replay_page(wrong, {"t": np.zeros(3), "q": np.zeros((3, 21))})


def _viewer_pixels(png, width_share=0.62):
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    return img[:, : int(img.shape[1] * width_share)]


@needs_browser
def test_the_replay_renders_and_moves_in_a_real_browser(stewart_run, tmp_path):
    page = stewart_run / "replay.html"
    first = screenshot(page, tmp_path / "a.png", after_ms=300, net_log=tmp_path / "net.json")
    later = screenshot(page, tmp_path / "b.png", after_ms=900)
    a, b = _viewer_pixels(first), _viewer_pixels(later)
    # Not blank: the mechanism's pixels (orange motors, grey links) differ from meshcat's blue
    # background, which has B > R everywhere.
    r, g_, bl = a[..., 0], a[..., 1], a[..., 2]
    drawn = (r > bl + 30) | ((np.abs(r - g_) < 14) & (np.abs(g_ - bl) < 14) & (r > 90))
    assert drawn.sum() > 2000, drawn.sum()
    # Later in the animation the platform has moved.
    assert (np.abs(a - b).sum(axis=2) > 40).sum() > 100
    # No request of the page's left the machine. Chromium's network log marks each request's
    # initiator; the browser's own background requests are "not an origin", the page's are not.
    log = json.loads((tmp_path / "net.json").read_text())
    kinds = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    starts = [e["params"] for e in log["events"] if kinds.get(e["type"]) == "URL_REQUEST_START_JOB"]
    assert log["events"], "Chromium wrote an empty network log"
    from_page = [p["url"] for p in starts if "url" in p and p.get("initiator") != "not an origin"]
    assert all(u.startswith(("file:", "data:", "blob:")) for u in from_page), from_page
    assert not any(u.startswith(("http:", "https:", "ws:", "wss:")) for u in from_page)


def test_reproduce_writes_a_page_per_run_and_an_index(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--duration", "0.2", "--no-animation", "--html", "--quiet"]) == 0
    index = (out / "index.html").read_text()
    metrics = json.loads((out / "metrics.json").read_text())
    for name in metrics["runs"]:
        assert f'href="{name}.html"' in index
        page = (out / f"{name}.html").read_text()
        assert "MeshCat.Viewer" in page and f"run {name}" in page
    # the metrics table, with its units, the paper run's rms error in mm, and every figure
    assert "<th>rms error [mm]</th>" in index
    assert f"<td>{metrics['runs']['paper']['tracking_error_rms_m'] * 1e3:.4g}</td>" in index
    for png in out.glob("*.png"):
        assert f'<img src="{png.name}"' in index
    # A second run into the same folder leaves no page of the first behind.
    assert main(["reproduce", "--out", str(out), "--duration", "0.2", "--no-animation", "--quiet"]) == 0
    assert not (out / "index.html").exists()


def test_a_robot_file_with_visual_geometry_is_drawn_from_it(tmp_path, slider_robot_files):
    """The paper's mechanism as URDF + YAML, its links given box and cylinder visuals: the page
    draws those (and says so), and `projctl view` finds the robot folder again from the log."""
    import base64 as b64

    import umsgpack

    robot = slider_robot_files(tmp_path / "slider", visuals=True)
    out = tmp_path / "run"
    assert main(["simulate", str(robot), "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    (page_path,) = view(out)  # the folder is found from the log's metrics
    page = page_path.read_text()
    assert "bodies from the URDF&#x27;s visual geometry" in page
    blobs = re.search(r"var commands = \[(.*?)\];", page, re.S).group(1)
    kinds = set()
    for blob in re.findall(r'"([A-Za-z0-9+/=]+)"', blobs):
        command = umsgpack.unpackb(b64.b64decode(blob))
        if command.get("type") == "set_object":
            kinds |= {g.get("type") for g in command["object"].get("geometries", [])}
    assert {"BoxGeometry", "CylinderGeometry"} <= kinds
