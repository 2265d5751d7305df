"""The HTML of the study's pages (no web framework here: strings in, strings out, everything escaped).

Pages link only to the server's own /static/study.css and /static/study.js; a trial's data (the world's
grid and the demonstrated path) is embedded as JSON that the script reads, never executed.
"""

from __future__ import annotations

import json
from html import escape

from pedirl_ros.core.world import World
from pedirl_ros.study.studyfile import Condition, Study, Trial


def _paragraphs(text: str) -> str:
    return "".join(f"<p>{escape(p.strip())}</p>" for p in text.split("\n\n") if p.strip())


def page(title: str, body: str, *, script: bool = False) -> str:
    js = '<script src="/static/study.js" defer></script>' if script else ""
    return (
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<title>{escape(title)}</title><link rel=\"stylesheet\" href=\"/static/study.css\">{js}</head>"
        f"<body><main>{body}</main></body></html>"
    )


def consent_page(study: Study, *, full: bool = False, external_id: str | None = None) -> str:
    if full:
        body = f"<h1>{escape(study.title)}</h1><p class=\"notice\">This study has all the participants it needs. " \
               "Thank you for your interest.</p>"
        return page(study.title, body)
    body = (
        f"<h1>{escape(study.title)}</h1><section id=\"consent\">{_paragraphs(study.consent)}</section>"
        "<form method=\"post\" action=\"/start\" id=\"consent-form\">"
        + (f"<input type=\"hidden\" name=\"external_id\" value=\"{escape(external_id)}\">" if external_id else "") +
        "<label class=\"consent\"><input type=\"checkbox\" name=\"consent\" value=\"yes\" id=\"consent-box\" required> "
        "I have read the above and agree to take part.</label>"
        "<button type=\"submit\" id=\"start\">Start</button></form>"
    )
    return page(study.title, body)


def instructions_page(study: Study, condition: Condition, n_trials: int) -> str:
    body = (
        f"<h1>{escape(study.title)}</h1><section id=\"instructions\">{_paragraphs(study.instructions)}"
        f"{_paragraphs(condition.instructions)}<p>You will see {n_trials} "
        f"demonstration{'s' if n_trials != 1 else ''}.</p></section>"
        "<p><a class=\"button\" href=\"/trial\" id=\"begin\">Begin</a></p>"
    )
    return page(study.title, body)


def world_data(world: World) -> dict:
    """The grid for the animation: every cell with its feature colour, walls, absorbing cells, the start."""
    cells = []
    for s in range(world.n_states):
        x, y = world.cell(s)
        f = int(world.state_feature[s])
        cells.append({"x": x, "y": y, "feature": world.features[f], "color": world.feature_colors[f],
                      "absorbing": bool(world.absorbing[s]), "label": world.labels.get((x, y), "")})
    return {"width": world.width, "height": world.height, "cells": cells, "start": list(world.cell(world.start))}


def hypothesis_text(world: World, hypothesis: str, features: tuple[str, ...]) -> str:
    """"orange dangerous, purple safe, cyan safe" (dangerous = negative reward for entering)."""
    h = world.hypothesis_index(hypothesis)
    parts = []
    for f in features:
        reward = world.feature_reward[h, world.features.index(f)]
        parts.append(f"{f} {'dangerous' if reward < 0 else 'safe'}")
    return ", ".join(parts)


def _swatch(world: World, feature: str) -> str:
    color = world.feature_colors[world.features.index(feature)]
    return f"<span class=\"swatch\" data-color=\"{escape(color)}\"></span>"


def trial_page(study: Study, condition: Condition, trial: Trial, position: int, n_trials: int,
               error: str | None = None) -> str:
    world = trial.world
    data = {"world": world_data(world), "path": trial.cells(), "step_ms": study.step_ms,
            "require_play": study.require_play, "key": f"{study.name}/{position}/{trial.id}"}
    payload = json.dumps(data).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    if study.question == "feature":
        rows = []
        for f in study.features:
            name = escape(f)
            rows.append(
                f"<fieldset class=\"feature\" id=\"q-{name}\"><legend>{_swatch(world, f)} {name} tiles</legend>"
                f"<label><input type=\"radio\" name=\"judgment_{name}\" value=\"safe\" required> safe</label> "
                f"<label><input type=\"radio\" name=\"judgment_{name}\" value=\"dangerous\"> dangerous</label>"
                f"<label class=\"confidence\">How confident? "
                f"<input type=\"range\" name=\"confidence_{name}\" min=\"0\" max=\"100\" step=\"1\" value=\"50\">"
                f"<output>50</output></label></fieldset>")
        question = "<p class=\"question\">Which kinds of tiles did the demonstration tell you are safe, and which " \
                   "are dangerous?</p>" + "".join(rows)
    else:
        options = []
        for h in study.hypotheses:
            options.append(
                f"<label class=\"reward\"><input type=\"radio\" name=\"judgment\" value=\"{escape(h)}\" required> "
                f"{escape(hypothesis_text(world, h, judgeable(world)))}</label>")
        question = (
            "<fieldset class=\"reward\" id=\"q-reward\"><legend>Which of these did the demonstration tell "
            "you?</legend>" + "".join(options) + "<label class=\"confidence\">How confident? <input type=\"range\" "
            "name=\"confidence\" min=\"0\" max=\"100\" step=\"1\" value=\"50\"><output>50</output></label>"
            "</fieldset>")
    told = f"<div class=\"told\">{_paragraphs(condition.instructions)}</div>" if condition.instructions else ""
    err = f"<p class=\"error\" role=\"alert\">{escape(error)}</p>" if error else ""
    body = (
        f"<h1>{escape(study.title)}</h1><p class=\"progress\" id=\"progress\">Demonstration {position + 1} of "
        f"{n_trials}</p>{told}{err}"
        "<noscript><p class=\"error\">This study needs JavaScript to show the demonstrations: please turn it "
        "on and reload the page.</p></noscript>"
        f"<script type=\"application/json\" id=\"trial-data\">{payload}</script>"
        "<div class=\"stage\"><svg id=\"grid\" role=\"img\" aria-label=\"the demonstration on the grid\"></svg>"
        "<div class=\"controls\"><button type=\"button\" id=\"play\">Play</button>"
        "<span id=\"status\">Press Play to watch the demonstration.</span></div></div>"
        "<form method=\"post\" action=\"/answer\" id=\"answer-form\">"
        f"<input type=\"hidden\" name=\"trial\" value=\"{position}\">"
        f"<input type=\"hidden\" name=\"demo\" value=\"{escape(trial.id)}\">"
        "<input type=\"hidden\" name=\"plays\" value=\"0\" id=\"plays\">"
        "<input type=\"hidden\" name=\"time_ms\" value=\"0\" id=\"time_ms\">"
        f"{question}<button type=\"submit\" id=\"submit\">Next</button></form>"
    )
    return page(study.title, body, script=True)


def judgeable(world: World) -> tuple[str, ...]:
    from pedirl_ros.core.judgments import judgeable_features

    return judgeable_features(world)


def done_page(study: Study, code: str) -> str:
    body = (
        f"<h1>{escape(study.title)}</h1><section id=\"finish\">{_paragraphs(study.finish)}</section>"
        f"<p>Your completion code:</p><p class=\"code\" id=\"completion-code\">{escape(code)}</p>"
    )
    return page(study.title, body)


def error_page(status: int, message: str) -> str:
    return page(f"{status}", f"<h1>{status}</h1><p class=\"error\">{escape(message)}</p>"
                "<p><a href=\"/\">Back to the study</a></p>")
