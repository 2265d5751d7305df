"""A whole participant session in a real browser: Debian's Chromium, headless, driven by Playwright.

Consent, the instructions, every trial (play, a reload in the middle, a replay, answers), the completion
code; then the judgments file holds exactly those answers, and a screenshot of a trial page shows the grid
and the controls. `make test` installs the browser where it is missing (Debian's `chromium` package).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import random
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette", reason="study mode needs the study extra (pip install -e '.[study]')")
playwright = pytest.importorskip("playwright.sync_api", reason="the browser test needs playwright (the test extra)")

from support.study_support import StudyServer, make_study, start_server  # noqa: E402

from pedirl_ros.core.demonstrations import read_demonstrations  # noqa: E402
from pedirl_ros.core.judgments import read_judgments  # noqa: E402
from pedirl_ros.core.world import load_world  # noqa: E402

CHROMIUM = os.environ.get("PEDIRL_CHROMIUM", "/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.skipif(
    not (Path(CHROMIUM).is_file() or shutil.which(CHROMIUM)),
    reason=f"no Chromium at {CHROMIUM}: install Debian's chromium package (make test does, as root)")


@pytest.fixture
def server(tmp_path: Path):
    s = start_server(make_study(tmp_path, step_ms=40), tmp_path / "data", tmp_path / "server.log")
    yield s
    s.stop()


def _hex_rgb(color: str) -> np.ndarray:
    return np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)


def _check_screenshot(png: Path, grid_box: dict, play_box: dict, submit_box: dict) -> None:
    """The grid region shows every feature colour of exp2 in whole tiles; the buttons are drawn."""
    import matplotlib.image as mpimg

    image = mpimg.imread(png)[..., :3] * 255.0
    world = load_world("exp2")

    def region(box: dict) -> np.ndarray:
        x0, y0 = int(box["x"]), int(box["y"])
        return image[y0:y0 + int(box["height"]), x0:x0 + int(box["width"])]

    grid = region(grid_box)
    assert grid.shape[0] > 100 and grid.shape[1] > 100, grid.shape
    tile_area = grid.shape[0] * grid.shape[1] / (world.width * world.height)
    counts = {}
    for f, color in zip(world.features, world.feature_colors, strict=True):
        n_cells = int(np.sum(world.state_feature == world.features.index(f)))
        close = np.all(np.abs(grid - _hex_rgb(color)) < 12, axis=-1)
        counts[f] = int(close.sum())
        # at least a third of the feature's tiles' area is its colour (borders, trail and agent cover some)
        assert close.sum() > 0.33 * n_cells * tile_area, (f, close.sum(), n_cells * tile_area)
    button = _hex_rgb("#4a7fb5")
    for box in (play_box, submit_box):
        pixels = region(box)
        assert np.mean(np.all(np.abs(pixels - button) < 12, axis=-1)) > 0.3, box


def test_whole_participant_session(server: StudyServer, tmp_path: Path) -> None:
    rng = random.Random(11)
    sync_playwright = playwright.sync_playwright
    expected: dict[str, dict[str, tuple[str, int]]] = {}
    plays_of: dict[str, int] = {}
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": 900, "height": 1100})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(server.url + "/")
            assert "Replace this text with your institution" in page.inner_text("#consent")
            page.click("#start")  # without consent: the browser refuses to submit (required)
            assert page.url.endswith("/")
            page.check("#consent-box")
            page.click("#start")
            page.wait_for_url("**/instructions")
            text = page.inner_text("#instructions")
            assert "You will see 4 demonstrations." in text
            told = ("showing you which colours" in text, "just doing the task" in text)
            assert told in ((True, False), (False, True))
            page.click("#begin")
            for i in range(4):
                page.wait_for_url("**/trial")
                page.wait_for_selector("#grid rect.tile")
                assert page.inner_text("#progress") == f"Demonstration {i + 1} of 4"
                demo = page.get_attribute("input[name=demo]", "value")
                n_cells = 5 * 6
                assert page.locator("#grid rect.tile").count() + page.locator("#grid rect.wall").count() == n_cells
                assert page.locator("#grid rect.absorbing").count() == 1
                assert page.locator("#grid circle.start").count() == 1
                assert page.is_disabled("#submit")  # nothing to answer before watching
                page.click("#play")
                page.wait_for_selector("body[data-plays='1']", timeout=30_000)
                assert page.is_enabled("#submit") and page.inner_text("#play") == "Replay"
                trail = page.get_attribute("#grid polyline.trail", "points").split()
                path = next(d for d in read_demonstrations(server.data / "demonstrations.jsonl") if d.demo == demo)
                assert len(trail) == len(path.states)  # the whole demonstration was drawn
                plays = 1
                if i == 0:
                    page.screenshot(path=str(tmp_path / "trial.png"))
                    shutil.copy(tmp_path / "trial.png", Path(os.environ.get("PEDIRL_SCREENSHOT", tmp_path / "s.png")))
                    _check_screenshot(tmp_path / "trial.png", page.locator("#grid").bounding_box(),
                                      page.locator("#play").bounding_box(), page.locator("#submit").bounding_box())
                if i == 1:  # a reload shows the same trial, plays so far kept; then a replay
                    page.reload()
                    assert page.inner_text("#progress") == "Demonstration 2 of 4"
                    assert page.get_attribute("input[name=demo]", "value") == demo
                    page.wait_for_selector("body[data-plays='1']")
                    page.click("#play")
                    page.wait_for_selector("body[data-plays='2']", timeout=30_000)
                    plays = 2
                answers = {}
                for f in ("orange", "purple", "cyan"):
                    judgment = rng.choice(("safe", "dangerous"))
                    confidence = rng.randint(0, 100)
                    page.check(f"input[name=judgment_{f}][value={judgment}]")
                    page.locator(f"input[name=confidence_{f}]").fill(str(confidence))
                    assert page.inner_text(f"#q-{f} output") == str(confidence)
                    answers[f] = (judgment, confidence)
                expected[demo] = answers
                plays_of[demo] = plays
                with page.expect_navigation():  # the next page has the same URL (/trial): wait for it
                    page.click("#submit")
            page.wait_for_url("**/done")
            code = page.inner_text("#completion-code").strip()
            page.goto(server.url + "/trial")  # nothing left to answer: back to the code
            page.wait_for_url("**/done")
            assert page.inner_text("#completion-code").strip() == code
        finally:
            browser.close()
    assert not errors, errors
    demos = read_demonstrations(server.data / "demonstrations.jsonl")
    judgments = read_judgments(server.data / "judgments.jsonl", demos)
    assert len(judgments) == 12
    got: dict[str, dict[str, tuple[str, int]]] = {}
    participant = {j.participant for j in judgments}
    assert len(participant) == 1
    for j in judgments:
        got.setdefault(j.demo, {})[j.feature] = (j.judgment, int(j.confidence))
        assert j.plays == plays_of[j.demo] and j.time_ms > 0
        assert j.condition == ("showing" if told[0] else "doing")
    assert got == expected
    assert [j.trial for j in judgments] == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    secret = (server.data / "secret").read_text().strip().encode()
    pid = participant.pop()
    import base64

    assert code == base64.b32encode(hmac.new(secret, pid.encode(), hashlib.sha256).digest())[:10].decode()
    record = json.loads((server.data / "participants.jsonl").read_text().splitlines()[0])
    assert record["participant"] == pid and record["trials"] == list(expected)


WALLED_WORLD = """\
name: walled
grid: |
  . r X .
  . X . g
  . r r .
legend:
  ".": {feature: white, color: "#f7f7f7"}
  r: {feature: red, color: "#d62728"}
  g: {feature: goal, color: "#f5d53f", absorbing: true}
  X: {wall: true}
start: [0, 0]
rewards: {white: 0, red: 0, goal: 10}
hypotheses:
  safe: {}
  risky: {red: -2}
"""


def test_walls_and_the_reward_question_in_the_browser(tmp_path: Path) -> None:
    """A world with walls: drawn as walls, not as tiles; the "which reward" question answered in the page."""
    (tmp_path / "walled.yaml").write_text(WALLED_WORLD)
    demos = tmp_path / "demos.jsonl"
    demos.write_text('{"demo": "through", "world": "walled.yaml", "hypothesis": "safe", "condition": "do", '
                     '"participant": "m", "steps": [[0, 0, ">"], [1, 0, ">"], [2, 0, "^"], [2, 1, ">"], [3, 1]]}\n')
    study = tmp_path / "study.yaml"
    study.write_text("name: walled-study\ndemonstrations: demos.jsonl\nconsent: Agree?\nquestion: reward\n"
                     "step_ms: 20\ncompletion_code: DONE-1\n")
    server = start_server(study, tmp_path / "data", tmp_path / "server.log")
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            try:
                page = browser.new_page()
                page.goto(server.url + "/")
                page.check("#consent-box")
                page.click("#start")
                page.click("#begin")
                page.wait_for_url("**/trial")
                page.wait_for_selector("#grid rect.tile")
                assert page.locator("#grid rect.wall").count() == 2
                assert page.locator("#grid rect.tile").count() == 10
                walls = [(float(r.get_attribute("x")), float(r.get_attribute("y")))
                         for r in page.locator("#grid rect.wall").all()]
                assert sorted(walls) == [(60.0, 60.0), (120.0, 0.0)]  # cells (1, 1) and (2, 2), 60 px each
                page.click("#play")
                page.wait_for_selector("body[data-plays='1']")
                assert page.locator("input[name=judgment]").count() == 2
                page.check("input[name=judgment][value=risky]")
                page.locator("input[name=confidence]").fill("80")
                with page.expect_navigation():
                    page.click("#submit")
                page.wait_for_url("**/done")
                assert page.inner_text("#completion-code") == "DONE-1"
            finally:
                browser.close()
    finally:
        server.stop()
    (j,) = read_judgments(tmp_path / "data" / "judgments.jsonl")
    assert (j.demo, j.question, j.judgment, j.confidence, j.plays) == ("through", "reward", "risky", 80.0, 1)
