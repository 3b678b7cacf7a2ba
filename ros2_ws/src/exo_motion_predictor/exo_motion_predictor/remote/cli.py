"""``exo-remote``: plan lifts on a remote planner over Zenoh, watch its predictions, find planners.

No ROS needed on this side (eclipse-zenoh only). The planner host runs the node suite with the
``zenoh_bridge`` node, which listens on tcp/127.0.0.1:7447 unless configured otherwise.

    exo-remote plan --connect tcp/HOST:7447 --load 15 --waist-assist 20 --knee-assist 30 --out p.json
    exo-remote watch --connect tcp/HOST:7447            # prints predictions as they appear
    exo-remote list --connect tcp/HOST:7447             # running planners (all namespaces)
    exo-remote schema                                   # the JSON schema of a task

Authentication: ``--user NAME`` with ``--password-file F`` or the environment variable
EXO_REMOTE_PASSWORD (``--password`` works too, but shows in the process list). TLS and other
Zenoh settings: ``--config client.json5`` (a Zenoh client configuration, e.g. with
transport/link/tls/root_ca_certificate) and ``--connect tls/HOST:PORT``.

Exit codes of ``plan``: 0 converged; 1 a prediction that did not converge (SOLVER_FAILED or
TIMED_OUT); 3 an error reply of the bridge (printed as ``CODE: message``); 4 no connection or no
reply. ``watch --count N``/``list``: 0 when something was seen, 4 when nothing came in time.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..lift.task_fields import add_options, given_options
from . import protocol as P
from . import zenoh_config

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_ERROR_REPLY, EXIT_NO_REPLY = 0, 1, 3, 4


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("connection")
    g.add_argument("--connect", "-e", action="append", default=None, metavar="ENDPOINT",
                   help=f"Zenoh endpoint of the bridge, repeatable (default {zenoh_config.DEFAULT_ENDPOINT})")
    g.add_argument("--namespace", "-n", default=P.DEFAULT_NAMESPACE,
                   help=f"planner namespace: keys exo/NAMESPACE/... (default {P.DEFAULT_NAMESPACE})")
    g.add_argument("--user", "-u", default=os.environ.get("EXO_REMOTE_USER"),
                   help="user name for the bridge's authentication (or EXO_REMOTE_USER)")
    g.add_argument("--password-file", type=Path, default=None, help="file whose first line is the password")
    g.add_argument("--password", default=None, help="password (prefer --password-file or EXO_REMOTE_PASSWORD)")
    g.add_argument("--config", default=None, metavar="FILE",
                   help="Zenoh client configuration (JSON5/YAML) applied first, e.g. TLS certificates")
    return common


def _password(args) -> str | None:
    if args.password_file is not None:
        return args.password_file.read_text(encoding="utf-8").splitlines()[0].strip()
    return args.password if args.password is not None else os.environ.get("EXO_REMOTE_PASSWORD")


def _planner(args):
    from .client import RemotePlanner
    return RemotePlanner(args.connect, args.namespace, user=args.user, password=_password(args),
                         config_file=args.config)


def _err(msg: str) -> None:
    print(f"exo-remote: {msg}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------- plan
def _task_from_args(args) -> dict:
    task: dict = {}
    if args.task_file is not None:
        task = json.loads(Path(args.task_file).read_text(encoding="utf-8"))
        if not isinstance(task, dict):
            raise SystemExit("exo-remote: error: --task-file must hold a JSON object")
    for field, value in given_options(args):
        task.update({w.name: P.json_value(w.kind, v) for w, v in field.wire_values(value)})
    return task


def cmd_plan(args) -> int:
    from .client import NoReply, RemoteError
    task = _task_from_args(args)
    try:
        P.normalize_task(task)  # the bridge checks again; this gives the error before connecting
    except P.RequestError as exc:
        _err(f"{exc.code}: {exc.message}")
        return EXIT_ERROR_REPLY

    def on_feedback(fb):
        if not args.quiet:
            phase = fb.get("phase")
            if phase == "SOLVING":
                _err(f"iteration {fb.get('iteration')}: objective {fb.get('objective'):.4g}, violation "
                     f"{fb.get('constraint_violation'):.2e}, {fb.get('elapsed'):.1f} s")
            else:
                _err(f"{str(phase).lower()} ({fb.get('elapsed'):.1f} s)")

    try:
        planner = _planner(args)
    except ConnectionError as exc:
        _err(str(exc))
        return EXIT_NO_REPLY
    try:
        result = planner.plan(task, timeout=args.timeout, on_feedback=on_feedback, cache=not args.no_cache)
    except RemoteError as exc:
        _err(f"{exc.code}: {exc.message}" + (f" (field {exc.field})" if exc.field else ""))
        return EXIT_ERROR_REPLY
    except NoReply as exc:
        _err(str(exc))
        return EXIT_NO_REPLY
    finally:
        planner.close()
    if args.out is not None:
        Path(args.out).write_bytes(result.raw)
    print(f"{result.code}{' (cached)' if result.cached else ''}: round trip {result.round_trip:.2f} s"
          + (f"; {result.error_string.split(';')[0]}" if result.error_string else ""))
    print(P.format_prediction(result.prediction))
    if args.out is not None:
        print(f"written to {args.out}")
    return EXIT_OK if result.success else EXIT_NOT_CONVERGED


# ---------------------------------------------------------------------------- watch
def cmd_watch(args) -> int:
    import threading
    try:
        planner = _planner(args)
    except ConnectionError as exc:
        _err(str(exc))
        return EXIT_NO_REPLY
    seen = []
    done = threading.Event()
    lock = threading.Lock()

    def on_prediction(p: dict) -> None:
        with lock:
            if done.is_set():
                return
            seen.append(p)
            n = len(seen)
            if args.json:
                print(json.dumps(p), flush=True)
            else:
                task = p.get("task") or {}
                print(f"{p.get('stamp', 0.0):.3f}  {p.get('status')}  {p.get('iterations')} it  effort "
                      f"{p.get('effort_objective', float('nan')):.1f}  load {task.get('load_mass')} kg  waist "
                      f"{task.get('waist_assist')}  knee {task.get('knee_assist')}", flush=True)
            if args.out_dir is not None:
                args.out_dir.mkdir(parents=True, exist_ok=True)
                (args.out_dir / f"prediction_{n:04d}.json").write_text(json.dumps(p), encoding="utf-8")
            if args.count and n >= args.count:
                done.set()

    sub = planner.watch(on_prediction, history=not args.no_history)
    if not args.json:
        _err(f"watching {planner.keys.prediction} (Ctrl-C to stop)")
    try:
        done.wait(args.timeout if args.timeout > 0 else None)
    except KeyboardInterrupt:
        pass
    finally:
        sub.undeclare()
        planner.close()
    if args.count and len(seen) < args.count:
        _err(f"{len(seen)} of {args.count} predictions within {args.timeout:g} s")
        return EXIT_NO_REPLY
    return EXIT_OK


# ---------------------------------------------------------------------------- list
def cmd_list(args) -> int:
    import zenoh
    from .client import discover
    try:
        session = zenoh.open(zenoh_config.client_config(args.connect, user=args.user, password=_password(args),
                                                        config_file=args.config))
    except zenoh.ZError as exc:
        _err(f"cannot connect to {args.connect or zenoh_config.DEFAULT_ENDPOINT}: {exc}")
        return EXIT_NO_REPLY
    try:
        found = discover(session, args.timeout)
    finally:
        session.close()
    if args.json:
        print(json.dumps(found, indent=1))
    else:
        for f in found:
            print(f"{f['namespace']}  {f.get('keys', {}).get('plan', f['key'])}  planner {f.get('planner', '?')}  "
                  f"zid {f['zid']}  {'ready' if f.get('ready', True) else 'NOT READY'}  "
                  f"auth {'on' if f.get('authentication') else 'off'}")
    if not found:
        _err("no planners found")
        return EXIT_NO_REPLY
    return EXIT_OK


def cmd_schema(args) -> int:  # noqa: ARG001
    print(json.dumps(P.task_json_schema(), indent=2))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    ap = argparse.ArgumentParser(prog="exo-remote", description="Plan lifts on a remote planner over Zenoh, watch "
                                 "its predictions, find planners (no ROS needed).",
                                 epilog="Run 'exo-remote COMMAND --help' for the options of a command.")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", parents=[common], help="plan one lift and print the prediction")
    add_options(p, defaults=False)
    p.add_argument("--task-file", default=None, help="a JSON task (fields of exo_msgs/msg/LiftTask); the "
                                                      "options above override its fields")
    p.add_argument("--out", "-o", default=None, help="write the reply (JSON, exo.plan_reply/1) to this file")
    p.add_argument("--timeout", type=float, default=P.DEFAULT_CLIENT_TIMEOUT,
                   help=f"seconds to wait for the reply (default {P.DEFAULT_CLIENT_TIMEOUT:g})")
    p.add_argument("--no-cache", action="store_true", help="do not take the answer from the bridge's cache")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cmd_plan)

    w = sub.add_parser("watch", parents=[common], help="print predictions as they appear")
    w.add_argument("--count", type=int, default=0, help="exit after this many predictions (0: run until Ctrl-C)")
    w.add_argument("--timeout", type=float, default=0.0, help="give up after this many seconds (0: never)")
    w.add_argument("--no-history", action="store_true", help="do not start with the last prediction")
    w.add_argument("--json", action="store_true", help="print each prediction as one JSON line")
    w.add_argument("--out-dir", type=Path, default=None, help="also write each prediction to DIR/prediction_N.json")
    w.set_defaults(func=cmd_watch)

    ls = sub.add_parser("list", parents=[common], help="discover running planners (liveliness tokens)")
    ls.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for answers (default 3)")
    ls.add_argument("--json", action="store_true", help="print the planners' info as JSON")
    ls.set_defaults(func=cmd_list)

    sc = sub.add_parser("schema", help="print the JSON schema of a lift task")
    sc.set_defaults(func=cmd_schema)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command == "plan" and args.load_mass is None and args.task_file is None:
        ap.error("plan needs --load (or --task-file)")
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
