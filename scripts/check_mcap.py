#!/usr/bin/env python3
"""Checks an MCAP recording against the JSON-lines recording of the same run, reading the MCAP
file with the `mcap` package and its protobuf decoder (an implementation independent of the Rust
writer). From the JSON lines alone (docs/recording.md) it derives what the MCAP file must hold
(docs/recording.md, "MCAP for Foxglove"): per arena A,

  /arenaA/scene          foxglove.SceneUpdate (protobuf)   one per frame, UAV spheres at the states' x, y
  /arenaA/filter_blocks  foxglove.Event (protobuf)         one per (agent, decision step) blocked
  /arenaA/scalars        swarmbridge.Scalars (json)        one per decision step, its bridged and reward

every message at the frame's simulated time (the arena's episodes one after another), and the
recording's header as the metadata record `swarmbridge-recording`. Prints a JSON report of the
topics, schemas and counts; exits 0 when everything agrees, 1 when anything differs.

Usage: check_mcap.py RECORDING.jsonl RECORDING.mcap   (a Python with mcap and mcap-protobuf-support:
$SWARMBRIDGE_PYTHON, from scripts/setup.sh)
"""
import json
import sys
from collections import defaultdict

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

SCHEMAS = {
    "scene": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "filter_blocks": ("foxglove.Event", "protobuf", "protobuf"),
    "scalars": ("swarmbridge.Scalars", "jsonschema", "json"),
}


def expected_messages(jsonl):
    """topic -> [(log time ns, what the message must say)], and the header."""
    with open(jsonl, encoding="utf-8") as f:
        lines = [line for line in f.read().splitlines() if line.strip()]
    header = json.loads(lines[0])
    task = header["experiment"]["task"]
    episode_s = task["episode_steps"] * header["integration_steps"] * header["dt_s"]
    expected = defaultdict(list)
    blocked = defaultdict(set)
    for line in lines[1:]:
        f = json.loads(line)
        arena = f["arena"]
        ns = round((f["episode"] * episode_s + f["t_s"]) * 1e9)
        xy = [(x[1], x[3]) for x in f["states"]]
        expected[f"/arena{arena}/scene"].append((ns, xy))
        seen = blocked[(arena, f["episode"], f["decision_step"])]
        for agent in f["blocked"]:
            if agent not in seen:
                seen.add(agent)
                expected[f"/arena{arena}/filter_blocks"].append((ns, agent))
        if "end" in f:
            expected[f"/arena{arena}/scalars"].append((ns, f["end"]))
    return header, expected


def read_mcap(path):
    """topic -> channel description, topic -> [(log time, decoded)], metadata, statistics."""
    channels, got, metadata = {}, defaultdict(list), {}
    decoders = DecoderFactory()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            channels[channel.topic] = {
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "message_encoding": channel.message_encoding,
            }
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                value = decoders.decoder_for(channel.message_encoding, schema)(message.data)
            got[channel.topic].append((message.log_time, value))
        for record in reader.iter_metadata():
            metadata[record.name] = dict(record.metadata)
        stats = summary.statistics
    return channels, got, metadata, stats


def compare(topic, want, have, errors):
    kind = topic.rsplit("/", 1)[1]
    if len(want) != len(have):
        errors.append(f"{topic}: {len(have)} messages, the JSON lines make {len(want)}")
        return
    if kind == "filter_blocks":
        # Blocks seen by one frame share its time: compare as sets per time.
        agents = lambda e: {m.key: m.value for m in e.metadata}["agent"]
        want = sorted(want)
        have = sorted(((t, int(agents(e))) for t, e in have))
        if want != have:
            errors.append(f"{topic}: blocks differ, first {want[:3]} vs {have[:3]}")
        return
    for k, ((t_want, w), (t_have, h)) in enumerate(zip(want, have)):
        if abs(t_have - t_want) > 1:
            errors.append(f"{topic} #{k}: log time {t_have} ns, the frame's simulated time is {t_want} ns")
            return
        if kind == "scene":
            uavs = {e.id: e for e in h.entities}
            for i, (x, y) in enumerate(w):
                e = uavs.get(f"uav/{i}")
                at = e.spheres[0].pose.position if e and e.spheres else None
                if at is None or (at.x, at.y) != (x, y):
                    errors.append(f"{topic} #{k}: uav/{i} at {at}, the frame has ({x}, {y})")
                    return
            stamp = h.entities[0].timestamp
            if abs(stamp.seconds * 10**9 + stamp.nanos - t_have) > 1:
                errors.append(f"{topic} #{k}: entity time stamp {stamp} is not the log time {t_have}")
                return
        elif kind == "scalars":
            if (h["bridged"], h["reward"]) != (w["bridged"], w["reward"]):
                errors.append(f"{topic} #{k}: {h}, the frame ends with {w}")
                return


def coverage_checks(got, errors):
    """The last scalars of each episode: coverage so far is the episode's coverage."""
    for topic, messages in got.items():
        if not topic.endswith("/scalars"):
            continue
        episodes = defaultdict(list)
        for _, s in messages:
            episodes[s["episode"]].append(s)
        for episode, steps in episodes.items():
            pct = 100.0 * sum(s["bridged"] for s in steps) / len(steps)
            if abs(steps[-1]["coverage_pct"] - pct) > 1e-9:
                errors.append(f"{topic} episode {episode}: coverage {steps[-1]['coverage_pct']}, {pct} by its steps")


def main(argv):
    if len(argv) != 3:
        print("usage: check_mcap.py RECORDING.jsonl RECORDING.mcap", file=sys.stderr)
        return 2
    header, want = expected_messages(argv[1])
    channels, got, metadata, stats = read_mcap(argv[2])
    errors = []
    if set(channels) != set(want):
        errors.append(f"topics {sorted(channels)}, the JSON lines make {sorted(want)}")
    for topic, channel in channels.items():
        kind = topic.rsplit("/", 1)[1]
        schema = SCHEMAS.get(kind)
        if schema != (channel["schema"], channel["schema_encoding"], channel["message_encoding"]):
            errors.append(f"{topic}: schema {channel}, expected {schema}")
    for topic in sorted(set(want) & set(got)):
        compare(topic, want[topic], got[topic], errors)
    coverage_checks(got, errors)
    total = sum(len(v) for v in got.values())
    if stats is None or stats.message_count != total:
        errors.append(f"statistics {stats and stats.message_count} messages, read {total}")
    recorded = metadata.get("swarmbridge-recording", {}).get("header")
    if recorded is None or json.loads(recorded) != header:
        errors.append("the metadata record swarmbridge-recording does not hold the JSON lines' header")
    report = {
        "jsonl": argv[1],
        "mcap": argv[2],
        "messages": total,
        "topics": {
            topic: {**channels.get(topic, {}), "messages": len(got.get(topic, [])), "expected": len(want.get(topic, []))}
            for topic in sorted(set(channels) | set(want))
        },
        "errors": errors,
    }
    json.dump(report, sys.stdout, indent=1, sort_keys=True)
    print()
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
