"""The durable data of a running study: who started (participants.jsonl) and what they answered (judgments.jsonl).

Both files are JSON lines, only ever appended to. Every write is one `os.write` of whole lines on a file
opened with O_APPEND, followed by `os.fsync`, before the server answers the request that caused it; so
an answer the participant saw accepted is on disk, and a crash can at most leave a torn last write, of
a request that was never answered. On start-up the store reads both files back, cuts such a torn tail
(a last line without its newline, or the incomplete last answer of a feature question, whose judgeable
features are written together) and says so; anything else that does not fit the study stops it with
StudyError naming the file and line, rather than being dropped.

- participants.jsonl: one line per participant when they start: ``{"participant", "number", "condition",
  "trials", "token_sha256", "time_ns"}`` (the browser holds the token in a cookie; only its hash is kept);
- judgments.jsonl: the learner-judgments format (core.judgments, docs/judgments.md), one line per
  judgment, ``trial`` the 0-based position in the participant's sequence, ``meta`` the study's own fields;
- secret: the key of the per-participant completion codes (created once, mode 0600).
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import json
import os
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pedirl_ros.core.errors import JudgmentError, PedirlError, StudyError
from pedirl_ros.core.judgments import Judgment, judgment_record, parse_judgment
from pedirl_ros.core.safeload import load_json
from pedirl_ros.study.design import assign
from pedirl_ros.study.studyfile import Study

PARTICIPANTS_FILE = "participants.jsonl"
JUDGMENTS_FILE = "judgments.jsonl"
SECRET_FILE = "secret"
LOCK_FILE = ".lock"
PARTICIPANT_FIELDS = ("participant", "number", "condition", "trials", "token_sha256", "time_ns")
OPTIONAL_PARTICIPANT_FIELDS = ("external_id",)


class TrialRefused(Exception):  # noqa: N818 - a refusal, not an internal error
    """An answer that cannot be recorded: `status` is the HTTP status, the message says why."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class Participant:
    """One participant's assignment and progress (positions answered so far, in order)."""

    participant: str
    number: int
    condition: str
    trials: tuple[str, ...]
    token_sha256: str
    time_ns: int
    answered: int = 0
    external_id: str | None = None
    """A recruitment site's id of the participant (the study's `external_id` URL parameter), if given."""

    @property
    def complete(self) -> bool:
        return self.answered >= len(self.trials)

    @property
    def current(self) -> str | None:
        """The trial id to show next, or None when every trial is answered."""
        return None if self.complete else self.trials[self.answered]


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def _append(path: Path, lines: Sequence[dict]) -> None:
    """Append whole JSON lines in one write, then fsync (see the module docstring)."""
    data = "".join(json.dumps(r, separators=(", ", ": "), ensure_ascii=False) + "\n" for r in lines).encode()
    new = not path.exists()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        size = os.fstat(fd).st_size
        try:
            view = memoryview(data)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        except OSError:  # disk full, I/O error: take back what part of the lines got written
            os.ftruncate(fd, size)
            raise
    finally:
        os.close(fd)
    if new:  # the file's directory entry too, or a power cut could lose the whole new file
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def _read_lines(path: Path, log: Callable[[str], None], repair: bool) -> list[tuple[int, str, int]]:
    """(line number, text, byte offset of the line's start) of every complete line; a torn last line is cut."""
    if not path.exists():
        return []
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror}") from None
    end = raw.rfind(b"\n") + 1
    if end < len(raw):
        if repair:
            log(f"{path}: cut a torn last line of {len(raw) - end} bytes (a write interrupted by a crash, never "
                "confirmed to the participant)")
            _truncate(path, end)
        raw = raw[:end]
    out = []
    offset = 0
    for lineno, line in enumerate(raw.split(b"\n")[:-1], start=1):
        try:
            text = line.decode("utf-8")
        except UnicodeDecodeError:
            raise StudyError(f"{path}:{lineno}: not UTF-8 text") from None
        out.append((lineno, text, offset))
        offset += len(line) + 1
    return out


def _truncate(path: Path, size: int) -> None:
    try:
        with open(path, "r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise StudyError(f"{path}: cannot repair: {exc.strerror}") from None


@dataclass
class _Group:
    participant: str
    demo: str
    trial: int | None
    start_offset: int
    lineno: int
    features: list[str] = field(default_factory=list)


class StudyStore:
    """The study's data folder: participants and judgments, resumed from disk (see the module docstring).

    Thread-safe: every method that reads or changes the state takes one lock, so a check ("has this
    trial been answered?") and the write that follows it cannot interleave with another request's.
    """

    def __init__(self, study: Study, *, log: Callable[[str], None] = print, writable: bool = True) -> None:
        """writable=False (`pedirl study report`, safe beside a running server): nothing is created or
        repaired; a torn tail is skipped instead of cut."""
        self.study = study
        self.log = log
        self.writable = writable
        self.dir = study.data_dir
        if writable:
            try:
                self.dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StudyError(f"{self.dir}: cannot create the data folder: {exc.strerror}") from None
        self._lock_file = self._take_folder() if writable else None
        self.participants_path = self.dir / PARTICIPANTS_FILE
        self.judgments_path = self.dir / JUDGMENTS_FILE
        self._lock = threading.Lock()
        self.participants: dict[str, Participant] = {}
        self._by_token: dict[str, Participant] = {}
        self._by_external: dict[str, Participant] = {}
        self._secret = self._load_secret() if writable else b""
        self._load_participants()
        self.n_judgments = self._load_judgments()

    # ------------------------------------------------------------------ start-up

    def _take_folder(self) -> object:
        """An exclusive lock on the data folder for this process's lifetime (released by the kernel when it
        dies, even by SIGKILL): a second server on the same folder would hand out the same participant ids."""
        import fcntl

        path = self.dir / LOCK_FILE
        handle = open(path, "a+")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            raise StudyError(f"{self.dir}: another `pedirl study serve` is using this data folder; stop it first, "
                             "or give this one another --data folder") from None
        return handle

    def _load_secret(self) -> bytes:
        path = self.dir / SECRET_FILE
        if not path.exists():
            tmp = path.with_suffix(".tmp")
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            try:
                os.write(fd, secrets.token_hex(32).encode())
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
        try:
            value = path.read_text().strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise StudyError(f"{path}: cannot read the study's secret: {exc}") from None
        if len(value) < 32:
            raise StudyError(f"{path}: the study's secret is damaged (expected 64 hex digits)")
        return value.encode()

    def _load_participants(self) -> None:
        path = self.participants_path
        for lineno, text, _offset in _read_lines(path, self.log, self.writable):
            where = f"{path}:{lineno}"
            r = load_json(text, where, StudyError)
            if not isinstance(r, dict) or not set(PARTICIPANT_FIELDS) <= set(r) <= set(PARTICIPANT_FIELDS) | set(
                    OPTIONAL_PARTICIPANT_FIELDS):
                raise StudyError(f"{where}: expected the fields {', '.join(PARTICIPANT_FIELDS)} (and optionally "
                                 f"{', '.join(OPTIONAL_PARTICIPANT_FIELDS)})")
            try:
                condition = self.study.condition(r["condition"])
            except StudyError:
                raise StudyError(f"{where}: condition {r['condition']!r} is not in the study file "
                                 f"{self.study.source}") from None
            trials = tuple(r["trials"])
            bad = [t for t in trials if t not in condition.trials]
            if bad:
                raise StudyError(f"{where}: trial {bad[0]!r} is not a demonstration of condition "
                                 f"{condition.name!r} (was the study file changed while it ran?)")
            p = Participant(str(r["participant"]), int(r["number"]), condition.name, trials,
                            str(r["token_sha256"]), int(r["time_ns"]), external_id=r.get("external_id"))
            if p.participant in self.participants or p.token_sha256 in self._by_token:
                raise StudyError(f"{where}: participant {p.participant!r} started twice")
            self.participants[p.participant] = p
            self._by_token[p.token_sha256] = p
            if p.external_id is not None:
                self._by_external[p.external_id] = p

    def _expected_lines(self) -> int:
        return len(self.study.features) if self.study.question == "feature" else 1

    def _load_judgments(self) -> int:
        path = self.judgments_path
        lines = _read_lines(path, self.log, self.writable)
        groups: list[_Group] = []
        n = 0
        for lineno, text, offset in lines:
            where = f"{path}:{lineno}"
            try:
                j = parse_judgment(load_json(text, where, StudyError), where)
            except JudgmentError as exc:
                raise StudyError(str(exc)) from None
            last = groups[-1] if groups else None
            if last is None or (last.participant, last.demo) != (j.participant, j.demo) or \
                    len(last.features) >= self._expected_lines():
                groups.append(_Group(j.participant, j.demo, j.trial, offset, lineno))
            groups[-1].features.append(j.feature or "")
            n += 1
        if groups and len(groups[-1].features) < self._expected_lines():
            g = groups.pop()
            if self.writable:
                self.log(f"{path}:{g.lineno}: cut the incomplete last answer of participant {g.participant!r} "
                         f"(trial {g.trial}, {len(g.features)} of {self._expected_lines()} judgments; a write "
                         "interrupted by a crash, never confirmed)")
                _truncate(path, g.start_offset)
            n -= len(g.features)
        for g in groups:
            where = f"{path}:{g.lineno}"
            p = self.participants.get(g.participant)
            if p is None:
                raise StudyError(f"{where}: participant {g.participant!r} is not in {self.participants_path}")
            if len(g.features) != self._expected_lines() or (self.study.question == "feature"
                                                             and sorted(g.features) != sorted(self.study.features)):
                raise StudyError(f"{where}: the answer of participant {g.participant!r} to {g.demo!r} is "
                                 f"incomplete or does not match the study's question")
            if p.complete or g.demo != p.trials[p.answered] or g.trial != p.answered:
                raise StudyError(f"{where}: participant {g.participant!r} answered {g.demo!r} out of order "
                                 f"(expected trial {p.answered}: {p.current!r})")
            p.answered += 1
        return n

    # ------------------------------------------------------------------ requests

    def participant_for(self, token: str | None) -> Participant | None:
        if not token:
            return None
        with self._lock:
            return self._by_token.get(token_hash(token))

    def start(self, external_id: str | None = None) -> tuple[Participant, str]:
        """A new participant (assigned, written, fsynced) and the secret token for their browser.

        external_id: a recruitment site's id, kept with the participant; one start per id (TrialRefused 409
        for a second one: the same person taking part twice)."""
        assert self.writable
        with self._lock:
            limit = self.study.max_participants
            if limit and len(self.participants) >= limit:
                raise TrialRefused(409, f"the study is full ({limit} participants)")
            if external_id is not None and external_id in self._by_external:
                raise TrialRefused(409, f"external id {external_id!r} has already started this study (as "
                                   f"{self._by_external[external_id].participant})")
            number = len(self.participants)
            counts: dict[str, int] = {}
            for p in self.participants.values():
                counts[p.condition] = counts.get(p.condition, 0) + 1
            a = assign(self.study, number, counts)
            token = secrets.token_urlsafe(32)
            p = Participant(f"P{number + 1:04d}", number, a.condition, a.trials, token_hash(token), time.time_ns(),
                            external_id=external_id)
            record = {"participant": p.participant, "number": p.number, "condition": p.condition,
                      "trials": list(p.trials), "token_sha256": p.token_sha256, "time_ns": p.time_ns}
            if external_id is not None:
                record["external_id"] = external_id
            try:
                _append(self.participants_path, [record])
            except OSError as exc:
                raise TrialRefused(503, f"could not register the participant ({exc.strerror}); please try "
                                   "again") from None
            self.participants[p.participant] = p
            self._by_token[p.token_sha256] = p
            if external_id is not None:
                self._by_external[external_id] = p
            return p, token

    def record(self, p: Participant, trial: str, judgments: Sequence[Judgment]) -> None:
        """Append one trial's judgments (all or nothing) if `trial` is the participant's current one.

        TrialRefused(409) when it was answered already or is not yet due, (404) when it is not theirs, (503)
        when the disk refused the write (then nothing of it is left in the file and the state is unchanged).
        """
        assert self.writable
        with self._lock:
            if trial not in p.trials:
                raise TrialRefused(404, f"participant {p.participant}: no trial {trial!r} in their sequence")
            position = p.trials.index(trial)
            if position < p.answered:
                raise TrialRefused(409, f"participant {p.participant}: trial {position} ({trial!r}) is already "
                                   "answered")
            if position > p.answered:
                raise TrialRefused(409, f"participant {p.participant}: trial {position} ({trial!r}) is not due "
                                   f"(current: {p.answered})")
            assert all(j.participant == p.participant and j.demo == trial for j in judgments)
            try:
                _append(self.judgments_path, [judgment_record(j) for j in judgments])
            except OSError as exc:
                raise TrialRefused(503, f"could not save the answer ({exc.strerror}); nothing was recorded, "
                                   "please try again") from None
            p.answered += 1
            self.n_judgments += len(judgments)

    def completion_code(self, p: Participant) -> str:
        """The study's fixed code, or one per participant (an HMAC of their id under the study's secret)."""
        if self.study.completion_code:
            return self.study.completion_code
        digest = hmac.new(self._secret, p.participant.encode(), hashlib.sha256).digest()
        return base64.b32encode(digest)[:10].decode()

    def progress(self) -> dict[str, tuple[int, int]]:
        """condition -> (participants started, participants completed)."""
        with self._lock:
            out = {c.name: (0, 0) for c in self.study.conditions}
            for p in self.participants.values():
                started, done = out[p.condition]
                out[p.condition] = (started + 1, done + int(p.complete))
            return out


SNAPSHOT_FILE = "demonstrations.jsonl"


def write_snapshot(study: Study) -> Path:
    """The study's demonstrations as a demonstrations file in the data folder (data/demonstrations.jsonl), so
    that the folder alone feeds `pedirl learners` (also for a study made from a recording). Worlds are
    named as shipped worlds where they are one, else by their file's absolute path."""
    from dataclasses import replace

    from pedirl_ros.core.demonstrations import WorldCache, write_demonstrations
    from pedirl_ros.core.world import load_world

    cache: dict[str, object] = {}
    refs: dict[str, str] = {}  # world source -> how the snapshot names it (one load per world)
    demos = []
    for t in study.trials.values():
        if t.world.source not in refs:
            try:
                shipped = load_world(t.world.name).source == t.world.source
            except PedirlError:
                shipped = False
            refs[t.world.source] = t.world.name if shipped else str(Path(t.world.source).resolve())
        ref = refs[t.world.source]
        cache[ref] = t.world
        demos.append(replace(t.demonstration, world=ref))
    path = study.data_dir / SNAPSHOT_FILE
    tmp = path.with_suffix(".tmp.jsonl")
    write_demonstrations(tmp, demos, WorldCache(cache))  # type: ignore[arg-type]
    os.replace(tmp, path)
    return path
