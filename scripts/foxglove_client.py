#!/usr/bin/env python3
"""A Foxglove WebSocket client (subprotocol foxglove.sdk.v1, the wire format of ws-protocol's
spec v1) that checks what a live swarmbridge world serves: it subscribes to every channel it is
advertised and decodes every message with the schema the server advertised (protobuf through a
descriptor pool built from it; JSON against the schema's required keys), until it has N messages
on every scene and scalars topic of arena 0, or the time runs out.

Prints a JSON report: the advertised channels, messages per topic, the first and last log times,
and the errors found (a message that does not decode, a scene whose time stamp is not its log
time, log times going back). Exits 0 with no errors, 1 otherwise.

Usage: foxglove_client.py ws://HOST:PORT [--messages N] [--timeout SECONDS]
"""
import argparse
import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


def protobuf_class(name, schema_b64):
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


async def listen(url, want, timeout):
    report = {"advertised": {}, "received": {}, "first_log_time": {}, "last_log_time": {}, "errors": []}
    errors = report["errors"]
    channels, subscriptions = {}, {}
    deadline = time.monotonic() + timeout
    async with await connect(url, deadline) as ws:
        report["subprotocol"] = ws.subprotocol
        while True:
            wanted = [t for t in report["advertised"] if t.startswith("/arena0/") and not t.endswith("/filter_blocks")]
            if wanted and all(report["received"].get(t, 0) >= want for t in wanted):
                break
            left = deadline - time.monotonic()
            if left <= 0:
                errors.append(f"timed out: received {report['received']}")
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), left)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    report["server"] = msg.get("name")
                elif msg["op"] == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        sub = len(subscriptions) + 1
                        if ch["encoding"] == "protobuf":
                            ch["decode"] = protobuf_class(ch["schemaName"], ch["schema"]).FromString
                        else:
                            required = json.loads(ch["schema"]).get("required", [])
                            ch["decode"] = lambda b, required=required: check_json(b, required)
                        channels[ch["id"]] = ch
                        subscriptions[sub] = ch
                        report["advertised"][ch["topic"]] = {
                            "encoding": ch["encoding"],
                            "schema": ch["schemaName"],
                            "schema_encoding": ch.get("schemaEncoding"),
                        }
                        new.append({"id": sub, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            if frame[0] != MESSAGE_DATA:
                continue
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            ch = subscriptions.get(sub)
            if ch is None:
                errors.append(f"message for unknown subscription {sub}")
                continue
            topic = ch["topic"]
            try:
                value = ch["decode"](frame[13:])
            except Exception as e:  # a message that does not decode is what this client is for
                errors.append(f"{topic}: does not decode: {e}")
                continue
            if topic.endswith("/scene"):
                stamp = value.entities[0].timestamp
                if stamp.seconds * 10**9 + stamp.nanos != log_time:
                    errors.append(f"{topic}: time stamp {stamp} is not the log time {log_time}")
            if log_time < report["last_log_time"].get(topic, 0):
                errors.append(f"{topic}: log time went back to {log_time}")
            report["received"][topic] = report["received"].get(topic, 0) + 1
            report["first_log_time"].setdefault(topic, log_time)
            report["last_log_time"][topic] = log_time
    return report


async def connect(url, deadline):
    """Connects, retrying while the server is not listening yet."""
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except OSError:
            if time.monotonic() >= deadline:
                raise
            await asyncio.sleep(0.2)


def check_json(payload, required):
    value = json.loads(payload)
    missing = [k for k in required if k not in value]
    if missing:
        raise ValueError(f"missing {missing}")
    return value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url")
    parser.add_argument("--messages", type=int, default=5)
    parser.add_argument("--timeout", type=float, default=60.0)
    args = parser.parse_args()
    report = asyncio.run(listen(args.url, args.messages, args.timeout))
    json.dump(report, sys.stdout, indent=1, sort_keys=True)
    print()
    return 1 if report["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
