#!/usr/bin/env python3
"""Follow a gaitfarm run live from Python: every evaluation as it is committed, every
generation's summary and the run's status, until the run finishes (then any evaluation the
stream missed, from the run's history, and the final status).

Needs zenoh-python of the same release line as gaitfarm's zenoh (1.10):

    python3 -m venv .venv && .venv/bin/pip install eclipse-zenoh==1.10.2
    .venv/bin/python examples/watch.py --connect tcp/127.0.0.1:7447 --run main

A farm whose router authenticates (deploy/README.md) needs a watcher's credentials, the file
`gaitfarm credentials add watcher` writes (one USER:PASSWORD line):

    .venv/bin/python examples/watch.py --connect tcp/ROUTER_HOST:7447 --run run1 \\
        --credentials /etc/gaitfarm/watcher.credentials

The messages are JSON (docs/streams.md); this prints one line per message and, with --json,
the messages themselves.
"""

import argparse
import json
import queue
import sys

import zenoh


def config_for(endpoint, credentials):
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    if credentials:
        with open(credentials, encoding="utf-8") as file:
            line = next((l.strip() for l in file if l.strip()), "")
        user, sep, password = line.partition(":")
        if not sep or not user.strip() or not password.strip():
            sys.exit(f"{credentials}: expected one USER:PASSWORD line")
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(user.strip()))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(password.strip()))
    return config


def describe(kind, message):
    if kind == "evaluations":
        outcome = message["outcome"]
        return (f"evaluation {message['seq']}: {message['job_id']} by {message['worker']}, "
                f"combined fitness {outcome['combined']:.1f}")
    if kind == "generations":
        return (f"generation {message['generation']} of the {message['population']} population: "
                f"best {message['best_fitness']:.1f}, mean {message['mean_fitness']:.1f}")
    best = ", ".join(f"{name} {fitness:.1f}" for name, fitness in message.get("best", []))
    return (f"status: {message['state']}, {message['evaluations']} of "
            f"{message['expected_evaluations']} evaluations, best {best or '-'}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", default="tcp/127.0.0.1:7447", help="the farm's router")
    parser.add_argument("--run", default="main", help="the run's name")
    parser.add_argument("--credentials", help="a USER:PASSWORD file, for a router that authenticates")
    parser.add_argument("--json", action="store_true", help="print the messages as they came")
    args = parser.parse_args()

    inbox = queue.Queue()
    with zenoh.open(config_for(args.connect, args.credentials)) as session:
        subscribers = [
            session.declare_subscriber(
                f"gaitfarm/run/{args.run}/{kind}",
                lambda sample, kind=kind: inbox.put((kind, sample.payload.to_bytes())),
            )
            for kind in ("evaluations", "generations", "status")
        ]
        print(f"following run {args.run} at {args.connect}", flush=True)
        shown = 0  # the last evaluation's sequence number printed
        finished = None  # the finished run's status, once seen
        while True:
            try:
                kind, payload = inbox.get(timeout=1.0)
            except queue.Empty:
                if finished is not None:
                    # The streams arrive on threads of their own: an evaluation published
                    # before the final status may come after it, or be lost. The history has
                    # everything committed.
                    for kind, message in missing_from_history(session, args.run, shown):
                        shown = show(kind, message, args.json, shown)
                    show("status", finished, args.json, shown)
                    break
                continue
            except KeyboardInterrupt:
                break
            try:
                message = json.loads(payload)
            except ValueError as error:
                print(f"{kind}: not JSON ({error})", file=sys.stderr)
                continue
            if kind == "status" and message.get("state") == "finished":
                finished = message
                continue
            if kind == "evaluations" and message["seq"] <= shown:
                continue
            shown = show(kind, message, args.json, shown)
        for subscriber in subscribers:
            subscriber.undeclare()


def show(kind, message, as_json, shown):
    """Prints one message; returns the last evaluation's sequence number printed."""
    print(json.dumps({kind: message}) if as_json else describe(kind, message), flush=True)
    return message["seq"] if kind == "evaluations" else shown


def missing_from_history(session, run, shown):
    """The evaluations after `shown` from the run's history (the coordinator's queryable)."""
    missing = []
    for reply in session.get(f"gaitfarm/run/{run}/history?from={shown + 1}", timeout=10.0):
        if reply.ok is not None:
            history = json.loads(reply.ok.payload.to_bytes())
            missing.extend(("evaluations", e) for e in history["evaluations"] if e["seq"] > shown)
    return missing


if __name__ == "__main__":
    main()
