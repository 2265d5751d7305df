"""`pedirl study serve STUDY.yaml` (the web application) and `pedirl study report STUDY.yaml` (progress).

The study file format and the data files are documented in docs/study.md.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import socket
import sys
from pathlib import Path

from pedirl_ros.core.errors import PedirlError, StudyError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="study_command", required=True, metavar="serve|report")
    serve = sub.add_parser("serve", help="serve the study to participants' browsers",
                           description="serve the study to participants' browsers (127.0.0.1 unless --host)")
    serve.add_argument("study", metavar="STUDY.yaml", help="the study file (or a shipped study's name)")
    serve.add_argument("--host", default=DEFAULT_HOST,
                       help=f"address to listen on (default {DEFAULT_HOST}, this machine only; another address "
                            "opens the study to the network, without TLS)")
    serve.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0: any free)")
    serve.add_argument("--data", default=None, metavar="DIR",
                       help="data folder (default: the study file's `data`, beside the study file)")
    report = sub.add_parser("report", help="participants started and completed per condition, and the learners "
                            "comparison on the collected judgments",
                            description="progress per condition and the comparison of the collected judgments "
                                        "with the model observers (safe to run beside a running server)")
    report.add_argument("study", metavar="STUDY.yaml", help="the study file (or a shipped study's name)")
    report.add_argument("--data", default=None, metavar="DIR", help="data folder (default: as `serve`)")


def run(args: argparse.Namespace) -> int:
    return serve(args) if args.study_command == "serve" else report(args)


def _log_setup() -> None:
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s: %(message)s")


def serve(args: argparse.Namespace) -> int:
    from pedirl_ros.study.studyfile import load_study

    if not 0 <= args.port <= 65535:
        raise StudyError(f"--port: expected 0..65535, got {args.port}")
    try:
        import uvicorn

        from pedirl_ros.study.app import build_app
    except ImportError as exc:
        raise PedirlError(f"the web application needs the study extra (pip install 'pedirl_ros[study]'): "
                          f"{exc}") from None
    from pedirl_ros.study.app import LOOPBACK_HOSTS
    from pedirl_ros.study.store import StudyStore, write_snapshot

    study = load_study(args.study, data_dir=args.data)
    _log_setup()
    log = logging.getLogger("pedirl.study")
    try:
        loopback = ipaddress.ip_address(args.host).is_loopback
    except ValueError:
        loopback = args.host == "localhost"
    if not loopback:
        log.warning("warning: --host %s opens the study to every machine that can reach this one, over plain "
                    "HTTP (no TLS): use it only on a lab network you trust", args.host)
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((args.host, args.port))
    except OSError as exc:
        sock.close()
        raise StudyError(f"cannot listen on {args.host}:{args.port}: {exc.strerror}") from None
    sock.listen(128)
    # Only once the address is ours: a refused --host or --port leaves no data folder behind.
    store = StudyStore(study, log=log.warning)
    write_snapshot(study)
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    done = sum(p.complete for p in store.participants.values())
    log.info("serving study %s at http://%s:%d/ (data in %s: %d participants, %d complete, %d judgments)",
             study.name, shown, port, study.data_dir, len(store.participants), done, store.n_judgments)
    app = build_app(study, store, allowed_hosts=LOOPBACK_HOSTS if loopback else None)
    config = uvicorn.Config(app, log_config=None, access_log=False, lifespan="off",
                            timeout_graceful_shutdown=5, limit_concurrency=1000, h11_max_incomplete_event_size=32768)
    server = uvicorn.Server(config)
    server.run(sockets=[sock])
    log.info("stopped; data in %s", study.data_dir)
    return 0


def report(args: argparse.Namespace) -> int:
    from pedirl_ros.study.report import progress_table
    from pedirl_ros.study.store import JUDGMENTS_FILE, SNAPSHOT_FILE, StudyStore
    from pedirl_ros.study.studyfile import load_study

    study = load_study(args.study, data_dir=args.data)
    if not study.data_dir.is_dir():
        print(f"study {study.name}: no data yet ({study.data_dir} does not exist)")
        return 0
    store = StudyStore(study, log=lambda m: print(f"pedirl study report: note: {m}", file=sys.stderr),
                       writable=False)
    done = sum(p.complete for p in store.participants.values())
    print(f"study {study.name}: {len(store.participants)} participants started, {done} completed, "
          f"{store.n_judgments} judgments (data in {study.data_dir})")
    print(progress_table(study, store))
    if store.n_judgments == 0:
        print("no judgments yet: the learners comparison needs collected answers")
        return 0
    return _learners(study.data_dir / SNAPSHOT_FILE, study.data_dir / JUDGMENTS_FILE)


def _learners(demonstrations: Path, judgments: Path) -> int:
    """The `pedirl learners` comparison on the collected judgments (the data folder's demonstrations snapshot)."""
    from pedirl_ros.cli.main import main as pedirl

    print(f"\npedirl learners {demonstrations} {judgments}", flush=True)
    return pedirl(["learners", str(demonstrations), str(judgments)])
