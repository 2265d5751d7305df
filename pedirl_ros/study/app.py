"""The study's web application (Starlette, served by uvicorn): consent, instructions, trials, completion.

Routes:
    GET  /              consent page (or where the participant left off)
    POST /start         consent given: a new participant, their token in a cookie (HttpOnly, SameSite=Strict)
    GET  /instructions  the study's and the condition's instructions
    GET  /trial         the participant's current trial (the server decides which: a reload shows it again)
    POST /answer        the answer to the current trial; written and fsynced before the redirect
    GET  /done          the completion code
    GET  /static/...    study.css, study.js
    GET  /healthz       "ok"

Who the participant is comes only from the cookie (a random token whose hash is stored); no form field
names a participant. Every refusal (malformed, oversized or replayed post, unknown trial, unknown path)
is a 4xx with one log line; the data files are only ever appended to by `StudyStore`.
"""

from __future__ import annotations

import logging
import re
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qsl

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, PlainTextResponse, RedirectResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from pedirl_ros.core.judgments import FEATURE_ANSWERS, Judgment
from pedirl_ros.study import pages
from pedirl_ros.study.store import Participant, StudyStore, TrialRefused
from pedirl_ros.study.studyfile import Study

LOG = logging.getLogger("pedirl.study")
STATIC_DIR = Path(__file__).parent / "static"
MAX_BODY = 16 * 1024
"""Largest answer accepted (bytes); an answer is well under 1 KiB."""
MAX_FIELDS = 64
MAX_TIME_MS = 24 * 3600 * 1000
MAX_PLAYS = 10_000
SECURITY_HEADERS = {
    "content-security-policy": "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self'; "
                               "frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
    "x-content-type-options": "nosniff",
    "referrer-policy": "no-referrer",
    "cache-control": "no-store",
}


EXTERNAL_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
"""A recruitment site's participant id (the study's `external_id` parameter)."""


def cookie_name(study: Study) -> str:
    return "pedirl_" + re.sub(r"[^A-Za-z0-9_]", "_", study.name)


class Refused(Exception):  # noqa: N818 - a refusal carrying its HTTP status
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


class RefusalLog:
    """ASGI middleware: one log line for every 4xx/5xx that a handler did not already explain."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        scope.setdefault("state", {})

        async def wrapped(message: Message) -> None:
            if message["type"] == "http.response.start":
                status = int(message["status"])
                if status >= 400 and not scope["state"].get("logged"):
                    client = scope.get("client") or ("?", 0)
                    LOG.warning("refused %s %s from %s: %d", scope["method"], scope.get("raw_path", b"").decode(
                        "latin-1")[:200], client[0], status)
                headers = list(message.get("headers", []))
                headers += [(k.encode(), v.encode()) for k, v in SECURITY_HEADERS.items()]
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, wrapped)


@dataclass
class StudyApp:
    study: Study
    store: StudyStore

    # -------------------------------------------------------------- helpers

    def participant(self, request: Request) -> Participant | None:
        return self.store.participant_for(request.cookies.get(cookie_name(self.study)))

    def refuse(self, request: Request, status: int, message: str) -> Response:
        request.state.logged = True
        client = request.client.host if request.client else "?"
        LOG.warning("refused %s %s from %s: %d %s", request.method, request.url.path, client, status, message)
        return HTMLResponse(pages.error_page(status, message), status_code=status)

    def where(self, p: Participant) -> str:
        return "/done" if p.complete else "/trial"

    async def read_form(self, request: Request) -> dict[str, str]:
        """The url-encoded body as one value per field; Refused on anything else."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype != "application/x-www-form-urlencoded":
            raise Refused(415, f"expected a form (application/x-www-form-urlencoded), got {ctype or 'nothing'!r}")
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
            raise Refused(413, f"form too large (at most {MAX_BODY} bytes)")
        body = bytearray()
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_BODY:
                raise Refused(413, f"form too large (at most {MAX_BODY} bytes)")
        try:
            pairs = parse_qsl(body.decode("utf-8"), keep_blank_values=True, strict_parsing=bool(body),
                              max_num_fields=MAX_FIELDS)
        except (UnicodeDecodeError, ValueError) as exc:
            raise Refused(400, f"malformed form: {str(exc)[:80]}") from None
        form: dict[str, str] = {}
        for key, value in pairs:
            if key in form:
                raise Refused(400, f"field {key[:40]!r} given twice")
            form[key] = value
        return form

    # -------------------------------------------------------------- pages

    async def consent(self, request: Request) -> Response:
        p = self.participant(request)
        if p is not None:
            return RedirectResponse(self.where(p), status_code=303)
        full = bool(self.study.max_participants) and len(self.store.participants) >= self.study.max_participants
        external = None
        if self.study.external_id:
            external = request.query_params.get(self.study.external_id)
            if external is not None and not EXTERNAL_RE.match(external):
                return self.refuse(request, 400, f"{self.study.external_id}: expected letters, digits, '_' or '-' "
                                   "(at most 64)")
        return HTMLResponse(pages.consent_page(self.study, full=full, external_id=external))

    async def start(self, request: Request) -> Response:
        try:
            form = await self.read_form(request)
            allowed = {"consent", "external_id"} if self.study.external_id else {"consent"}
            if not {"consent"} <= set(form) <= allowed or form["consent"] != "yes":
                raise Refused(400, "expected the field consent=yes" + (" and optionally external_id"
                                                                        if self.study.external_id else " only"))
            external = form.get("external_id") or None
            if external is not None and not EXTERNAL_RE.match(external):
                raise Refused(400, "external_id: expected letters, digits, '_' or '-' (at most 64)")
        except Refused as exc:
            return self.refuse(request, exc.status, str(exc))
        p = self.participant(request)
        if p is not None:  # consented already (a second tab, a reload of the post)
            return RedirectResponse(self.where(p), status_code=303)
        try:
            p, token = await run_in_threadpool(self.store.start, external)
        except TrialRefused as exc:
            return self.refuse(request, exc.status, str(exc))
        LOG.info("participant %s started, condition %s, trials %s", p.participant, p.condition, ", ".join(p.trials))
        response = RedirectResponse("/instructions", status_code=303)
        response.set_cookie(cookie_name(self.study), token, max_age=30 * 24 * 3600, httponly=True, samesite="strict",
                            secure=request.url.scheme == "https", path="/")
        return response

    async def instructions(self, request: Request) -> Response:
        p = self.participant(request)
        if p is None:
            return RedirectResponse("/", status_code=303)
        return HTMLResponse(pages.instructions_page(self.study, self.study.condition(p.condition), len(p.trials)))

    async def trial(self, request: Request) -> Response:
        p = self.participant(request)
        if p is None:
            return RedirectResponse("/", status_code=303)
        current = p.current
        if current is None:
            return RedirectResponse("/done", status_code=303)
        return HTMLResponse(pages.trial_page(self.study, self.study.condition(p.condition),
                                             self.study.trials[current], p.answered, len(p.trials)))

    async def done(self, request: Request) -> Response:
        p = self.participant(request)
        if p is None:
            return RedirectResponse("/", status_code=303)
        if not p.complete:
            return RedirectResponse("/trial", status_code=303)
        return HTMLResponse(pages.done_page(self.study, self.store.completion_code(p)))

    async def health(self, request: Request) -> Response:
        return PlainTextResponse("ok")

    # -------------------------------------------------------------- answers

    async def answer(self, request: Request) -> Response:
        p = self.participant(request)
        if p is None:
            return self.refuse(request, 403, "no participant session (cookies off, or consent not given)")
        try:
            form = await self.read_form(request)
            judgments, position, demo = self.parse_answer(p, form)
            await run_in_threadpool(self.store.record, p, demo, judgments)
        except Refused as exc:
            return self.refuse(request, exc.status, str(exc))
        except TrialRefused as exc:
            return self.refuse(request, exc.status, str(exc))
        LOG.info("participant %s answered trial %d (%s)", p.participant, position, demo)
        return RedirectResponse(self.where(p), status_code=303)

    def parse_answer(self, p: Participant, form: dict[str, str]) -> tuple[list[Judgment], int, str]:
        """The judgments of one answer, checked field by field (Refused(400/404/409) otherwise)."""
        study = self.study
        if study.question == "feature":
            answer_fields = {f"{kind}_{f}" for f in study.features for kind in ("judgment", "confidence")}
        else:
            answer_fields = {"judgment", "confidence"}
        expected = {"trial", "demo", "plays", "time_ms"} | answer_fields
        extra, missing = sorted(set(form) - expected), sorted(expected - set(form))
        if extra:
            raise Refused(400, f"unknown field {extra[0][:40]!r}")
        if missing:
            raise Refused(400, f"missing field {missing[0]!r}")
        position = _integer(form["trial"], "trial", 0, 10**6)
        demo = form["demo"]
        if demo not in p.trials:
            raise Refused(404, f"unknown trial {demo[:60]!r}")
        if position >= len(p.trials) or p.trials[position] != demo:
            raise Refused(404, f"trial {position} is not {demo[:60]!r} in this participant's sequence")
        plays = _integer(form["plays"], "plays", 0, MAX_PLAYS)
        if study.require_play and plays < 1:
            raise Refused(400, "the demonstration was not played")
        time_ms = _integer(form["time_ms"], "time_ms", 0, MAX_TIME_MS)
        condition = study.condition(p.condition)
        label = condition.told or condition.name
        meta = {"study": study.name, "study_condition": condition.name, "answered_ns": time.time_ns()}
        common = {"participant": p.participant, "demo": demo, "condition": label, "trial": position,
                  "time_ms": float(time_ms), "plays": plays, "meta": meta}
        out = []
        if study.question == "feature":
            for f in study.features:
                judgment = form[f"judgment_{f}"]
                if judgment not in FEATURE_ANSWERS:
                    raise Refused(400, f"judgment_{f}: expected safe or dangerous, got {judgment[:20]!r}")
                confidence = _integer(form[f"confidence_{f}"], f"confidence_{f}", 0, 100)
                out.append(Judgment(question="feature", feature=f, judgment=judgment, confidence=float(confidence),
                                    **common))
        else:
            judgment = form["judgment"]
            if judgment not in study.hypotheses:
                raise Refused(400, f"judgment: expected one of {', '.join(study.hypotheses)}, got {judgment[:20]!r}")
            confidence = _integer(form["confidence"], "confidence", 0, 100)
            out.append(Judgment(question="reward", judgment=judgment, confidence=float(confidence), **common))
        return out, position, demo


def _integer(text: str, field: str, low: int, high: int) -> int:
    if not (text.isascii() and text.isdigit() and len(text) <= 12):
        raise Refused(400, f"{field}: expected an integer in [{low}, {high}], got {text[:20]!r}")
    value = int(text)
    if not low <= value <= high:
        raise Refused(400, f"{field}: expected an integer in [{low}, {high}], got {value}")
    return value


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]")
"""Host headers accepted when the server listens on loopback only (a page elsewhere that rebinds its own
name to 127.0.0.1 cannot reach the study)."""


def build_app(study: Study, store: StudyStore, *, allowed_hosts: tuple[str, ...] | None = None) -> Starlette:
    """The ASGI application of a study over its store; `allowed_hosts`: accepted Host headers (None: any)."""
    s = StudyApp(study, store)

    async def not_found(request: Request, exc: Exception) -> Response:
        return HTMLResponse(pages.error_page(404, "no such page"), status_code=404)

    async def not_allowed(request: Request, exc: Exception) -> Response:
        return HTMLResponse(pages.error_page(405, "method not allowed"), status_code=405)

    app = Starlette(
        routes=[
            Route("/", s.consent, methods=["GET"]),
            Route("/start", s.start, methods=["POST"]),
            Route("/instructions", s.instructions, methods=["GET"]),
            Route("/trial", s.trial, methods=["GET"]),
            Route("/answer", s.answer, methods=["POST"]),
            Route("/done", s.done, methods=["GET"]),
            Route("/healthz", s.health, methods=["GET"]),
            Route("/favicon.ico", lambda request: Response(status_code=204), methods=["GET"]),
            Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
        ],
        exception_handlers={404: not_found, 405: not_allowed},
        middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts))] if allowed_hosts else [],
    )
    return RefusalLog(app)  # type: ignore[return-value]
