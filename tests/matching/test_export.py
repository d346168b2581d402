"""The match plots: GeoJSON, PNG and the interactive HTML map (opened in headless Chromium)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from navpdr.matching import MatchConfig, match_track
from navpdr.matching.export import plot
from navpdr.walk import Positions
from tests.browser import dump_dom, screenshot
from tests.matching.nets import grid_network, node, walk_path


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    net = grid_network()
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, net, config=MatchConfig(seed=0))
    lat, lon = net.to_latlon(tr.xy)
    truth = Positions(tr.track.t_s, lat, lon)
    out = tmp_path_factory.mktemp("plot") / "match.html"
    plot(res, net, out, truth)
    return out


def test_html_is_one_self_contained_file(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)  # nothing fetched: works offline
    assert "<script src" not in text and "<link" not in text
    for layer in ("graph", "raw", "truth", "matched", "decisions"):
        assert f'id="layer-{layer}"' in text
    dots = re.findall(r"<circle [^>]*>", text)
    assert len(dots) == 3  # straight, right, straight
    right = next(d for d in dots if 'data-turn="right"' in d)
    assert 'data-from="col 1"' in right and 'data-onto="row 2"' in right
    assert re.search(r'data-t="\d+\.\d"', right) and re.search(r'data-conf="[01]\.\d\d"', right)


def test_html_draws_the_path_and_decisions_in_a_browser(page: Path, tmp_path: Path) -> None:
    dom = dump_dom(page.as_uri())
    assert 'data-ready="1"' in dom  # the script ran
    status = re.search(r'id="status">([^<]*)<', dom)
    assert status is not None
    m = re.fullmatch(r"map (\d+) ways · matched path (\d+) points · decisions 3", status.group(1))
    assert m is not None, status.group(1)
    assert int(m.group(1)) >= 12 and int(m.group(2)) > 100
    assert re.search(r'<circle [^>]*r="[0-9.]+"', dom)  # dots sized for the screen by the script
    hidden = dump_dom(page.as_uri() + "#hide=raw,truth")
    assert re.search(r'id="layer-raw"[^>]*style="display: none;"', hidden)
    assert re.search(r'id="layer-truth"[^>]*style="display: none;"', hidden)
    assert not re.search(r'id="layer-matched"[^>]*display: none', hidden)

    import matplotlib.image

    def shot(hide: str) -> np.ndarray:  # type: ignore[type-arg]
        png = screenshot(f"{page.as_uri()}#hide={hide}", tmp_path / f"{hide}.png")
        return np.asarray(matplotlib.image.imread(str(png)))[..., :3]

    def share(rgb: np.ndarray, colour: str) -> float:  # type: ignore[type-arg]
        c = np.array([int(colour[i : i + 2], 16) / 255 for i in (1, 3, 5)])
        return float(np.mean(np.all(np.abs(rgb - c) < 0.08, axis=-1)))

    rgb = shot("truth")
    assert rgb.std() > 0.02  # not a blank page
    assert share(rgb, "#1f77b4") > 0.002  # the matched path, blue
    assert share(rgb, "#2ca02c") > 0.00004  # the turn decision, green
    rgb = shot("matched,truth,decisions")  # switched off: only the map and the raw PDR
    assert share(rgb, "#1f77b4") == 0.0 and share(rgb, "#2ca02c") == 0.0
    assert share(rgb, "#d62728") > 0.0005  # the raw PDR, red
