#!/usr/bin/env python3
"""Reads every message of a Silent Swarm recording with the PyPI `mcap` package and checks the
message counts per topic against the run's metrics.json.

    python3 tests/read_recording.py RUN_DIR [--recording FILE] [--metrics FILE] [--quiet]

Checks (each failure is reported; exit 1 if any):
  * every channel is JSON with a `jsonschema` schema; /scene is `foxglove.SceneUpdate`;
  * every message decodes as JSON;
  * /world/tick: one message per tick (metrics.json `ticks`), ticks consecutive, each with
    `drones` entries (metrics.json `drones`);
  * /timing (and /scene when the scene is on): one message per tick;
  * with per-drone topics on: /drone/<i>/sense and /drone/<i>/command have `ticks` messages
    each, for every drone i (drones x ticks in all);
  * world events on /world/events agree with the metrics that count them (arrived,
    collisions_drone_drone, collisions_drone_obstacle, lost_agents);
  * the summary section's statistics agree with the messages read.

Exit codes: 0 all checks passed, 1 a check failed, 2 usage error or missing file/package.
Needs `pip install mcap` (the reader only; no other package).
"""
import argparse
import json
import os
import re
import sys
from collections import Counter


def fail_usage(msg):
    print(f"read_recording: {msg}", file=sys.stderr)
    sys.exit(2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="run folder (with recording.mcap and metrics.json)")
    ap.add_argument("--recording", help="recording file (default RUN_DIR/recording.mcap)")
    ap.add_argument("--metrics", help="metrics file (default RUN_DIR/metrics.json)")
    ap.add_argument("--quiet", action="store_true", help="print only problems")
    args = ap.parse_args()

    try:
        from mcap.reader import make_reader
    except ImportError:
        fail_usage("the `mcap` Python package is missing: pip install mcap")

    rec_path = args.recording or os.path.join(args.run_dir, "recording.mcap")
    met_path = args.metrics or os.path.join(args.run_dir, "metrics.json")
    for p in (rec_path, met_path):
        if not os.path.isfile(p):
            fail_usage(f"{p} does not exist")
    with open(met_path, "rb") as f:
        try:
            metrics = json.load(f)
        except json.JSONDecodeError as e:
            fail_usage(f"{met_path} is not JSON: {e}")

    problems = []
    counts = Counter()
    channels = {}
    tick_numbers = []
    drone_counts = Counter()
    world_events = Counter()
    orchestrator_events = Counter()
    undecodable = Counter()

    with open(rec_path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        metadata = {}
        try:
            for m in reader.iter_metadata():
                metadata[m.name] = dict(m.metadata)
        except Exception as e:  # an old or cut file may have no metadata index
            problems.append(f"metadata unreadable: {e}")
        try:
            summary = reader.get_summary()
        except Exception as e:
            summary = None
            problems.append(f"summary section unreadable: {e}")

        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] += 1
            if channel.id not in channels:
                channels[channel.id] = (topic, channel.message_encoding,
                                        schema.name if schema else None,
                                        schema.encoding if schema else None)
            try:
                body = json.loads(message.data)
            except (ValueError, UnicodeDecodeError):
                undecodable[topic] += 1
                continue
            if topic == "/world/tick":
                tick_numbers.append(body.get("tick"))
                drone_counts[len(body.get("drones", []))] += 1
            elif topic == "/world/events":
                if body.get("source") == "world":
                    world_events[body.get("kind")] += 1
                else:
                    orchestrator_events[body.get("kind")] += 1

    run_meta = metadata.get("silent-swarm", {})
    per_drone = run_meta.get("per_drone_topics", "true") == "true"
    scene = run_meta.get("scene", "true") == "true"
    ticks = metrics.get("ticks")
    drones = metrics.get("drones")
    if ticks is None or drones is None:
        fail_usage(f"{met_path} lacks `ticks` or `drones`")
    if run_meta.get("drones") is not None and int(run_meta["drones"]) != drones:
        problems.append(f"metadata says {run_meta['drones']} drones, metrics.json {drones}")

    # Channels: JSON with JSON schemas, Foxglove's scene schema.
    for cid, (topic, enc, sname, senc) in sorted(channels.items()):
        if enc != "json":
            problems.append(f"{topic}: message encoding {enc!r}, expected 'json'")
        if senc != "jsonschema":
            problems.append(f"{topic}: schema encoding {senc!r}, expected 'jsonschema'")
        if topic == "/scene" and sname != "foxglove.SceneUpdate":
            problems.append(f"/scene: schema {sname!r}, expected 'foxglove.SceneUpdate'")
        if topic == "/tf" and sname != "foxglove.FrameTransforms":
            problems.append(f"/tf: schema {sname!r}, expected 'foxglove.FrameTransforms'")
    for topic, n in sorted(undecodable.items()):
        problems.append(f"{topic}: {n} messages are not JSON")

    def expect(topic, want, why):
        got = counts.get(topic, 0)
        if got != want:
            problems.append(f"{topic}: {got} messages, expected {want} ({why})")

    expect("/world/tick", ticks, "metrics.json ticks")
    expect("/timing", ticks, "one per tick")
    if scene:
        expect("/scene", ticks, "one per tick, scene on")
        expect("/tf", ticks, "one per tick, scene on")
    elif counts.get("/scene"):
        problems.append(f"/scene: {counts['/scene']} messages although the scene is off")
    if tick_numbers and tick_numbers != list(range(tick_numbers[0], tick_numbers[0] + len(tick_numbers))):
        problems.append("/world/tick: tick numbers are not consecutive")
    for n, c in sorted(drone_counts.items()):
        if n != drones:
            problems.append(f"/world/tick: {c} ticks have {n} drones, expected {drones}")

    drone_topic = re.compile(r"^/drone/(\d+)/(sense|command)$")
    per_drone_seen = {t: c for t, c in counts.items() if drone_topic.match(t)}
    if per_drone:
        wrong = [(t, counts.get(t, 0)) for i in range(drones)
                 for t in (f"/drone/{i}/sense", f"/drone/{i}/command") if counts.get(t, 0) != ticks]
        for t, got in wrong[:6]:
            problems.append(f"{t}: {got} messages, expected {ticks} (per-drone topics on: one per tick)")
        if len(wrong) > 6:
            problems.append(f"... {len(wrong) - 6} more per-drone topics with a count other than {ticks}")
        total = sum(per_drone_seen.values())
        if total != 2 * drones * ticks:
            problems.append(f"per-drone topics: {total} messages, expected 2 x {drones} drones x {ticks} ticks = {2 * drones * ticks}")
    elif per_drone_seen:
        problems.append(f"{len(per_drone_seen)} per-drone topics although they are off")

    for metric, kind in (("arrived", "arrived"),
                         ("collisions_drone_drone", "separation_loss"),
                         ("collisions_drone_obstacle", "obstacle_contact"),
                         ("lost_agents", "agent_lost")):
        if metric in metrics and metrics[metric] != world_events.get(kind, 0):
            problems.append(f"/world/events: {world_events.get(kind, 0)} {kind} events, metrics.json {metric} = {metrics[metric]}")

    if summary is not None and summary.statistics is not None:
        st = summary.statistics
        if st.message_count != sum(counts.values()):
            problems.append(f"summary statistics: {st.message_count} messages, read {sum(counts.values())}")
        by_topic = {summary.channels[c].topic: n for c, n in st.channel_message_counts.items() if c in summary.channels}
        for t, n in by_topic.items():
            if counts.get(t, 0) != n:
                problems.append(f"summary statistics: {t} has {n} messages, read {counts.get(t, 0)}")
    elif summary is None:
        problems.append("no summary section (was the recorder finished?)")

    if not args.quiet:
        print(f"{rec_path}: library {header.library!r}, run {run_meta.get('run_id', '?')}, "
              f"{drones} drones, {ticks} ticks, per-drone topics {'on' if per_drone else 'off'}, "
              f"scene {'on' if scene else 'off'}")
        shown = [(t, c) for t, c in sorted(counts.items()) if not drone_topic.match(t)]
        for t, c in shown:
            print(f"  {t:<16} {c:>9}")
        if per_drone_seen:
            print(f"  /drone/*/{{sense,command}} {sum(per_drone_seen.values()):>9}  ({len(per_drone_seen)} topics)")
        ev = ", ".join(f"{k} x{v}" for k, v in sorted((world_events + orchestrator_events).items()))
        print(f"  events: {ev or 'none'}")
    if problems:
        print(f"read_recording: FAILED, {len(problems)} problem(s):", file=sys.stderr)
        for p in problems:
            print(f"  - {p}", file=sys.stderr)
        sys.exit(1)
    if not args.quiet:
        print(f"read_recording: OK ({sum(counts.values())} messages)")


if __name__ == "__main__":
    main()
