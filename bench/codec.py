"""Benchmark: our XBee frame decoder against python-xbee 2.3.2, on the same byte stream.

The stream is a realistic receive-side mix: 90 % RxPacket16 beacons with 16 to 24
bytes of data, 10 % TxStatus. For each API mode and each chunk size it prints one
JSON object per line with frames/s for both decoders and their ratio.

python-xbee's path is the body of ``XBee._wait_for_frame`` without the serial port:
``APIFrame.fill`` byte by byte, ``parse``, then ``XBee._split_response``. The stream
is pre-split into 1-byte ``bytes`` objects before timing, so python-xbee pays no
serial-read cost at all; the ratio is therefore conservative.

Run: ``.venv/bin/python bench/codec.py [--frames N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import json
import random
import time
from collections.abc import Callable

from xbee import XBee
from xbee.frame import APIFrame

from swarm.protocol.xbee import FrameDecoder, RxPacket16, TxStatus, encode_frame

_START = b"\x7e"


def make_stream(count: int, escaped: bool, seed: int = 1) -> bytes:
    rng = random.Random(seed)
    parts = []
    for k in range(count):
        if rng.random() < 0.9:
            data = bytes(rng.randrange(256) for _ in range(rng.randint(16, 24)))
            frame: RxPacket16 | TxStatus = RxPacket16(
                source=0x2000 + rng.randint(1, 16),
                rssi_dbm=-rng.randint(40, 90),
                options=rng.choice((0, 2)),
                data=data,
            )
        else:
            frame = TxStatus(frame_id=1 + k % 255, status=rng.choice((0, 0, 0, 1)))
        parts.append(encode_frame(frame, escaped))
    return b"".join(parts)


def ours(stream: bytes, escaped: bool, chunk: int) -> Callable[[], int]:
    chunks = [stream[k : k + chunk] for k in range(0, len(stream), chunk)]

    def run() -> int:
        decoder = FrameDecoder(escaped)
        feed = decoder.feed
        count = 0
        for piece in chunks:
            count += len(feed(piece))
        return count

    return run


def python_xbee(stream: bytes, escaped: bool) -> Callable[[], int]:
    singles = [stream[k : k + 1] for k in range(len(stream))]
    split = XBee(None, escaped=escaped)._split_response

    def run() -> int:
        count = 0
        i = 0
        n = len(singles)
        while i < n:
            byte = singles[i]
            i += 1
            if byte != _START:
                continue
            frame = APIFrame(escaped=escaped)
            frame.fill(byte)
            while frame.remaining_bytes() > 0 and i < n:
                frame.fill(singles[i])
                i += 1
            try:
                frame.parse()
            except ValueError:
                continue
            if len(frame.data) == 0:
                continue
            split(frame.data)
            count += 1
        return count

    return run


def _timed(run: Callable[[], int]) -> tuple[int, float]:
    t0 = time.perf_counter()
    count = run()
    return count, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    for escaped in (False, True):
        stream = make_stream(args.frames, escaped)
        runs = {"python-xbee": python_xbee(stream, escaped)}
        chunks = (1, 64, len(stream))
        for chunk in chunks:
            runs[f"ours/{chunk}"] = ours(stream, escaped, chunk)
        best = dict.fromkeys(runs, float("inf"))
        # Interleave the runs, best of --repeat each, so load on a shared machine
        # hits both decoders alike.
        for _ in range(args.repeat):
            for name, run in runs.items():
                count, seconds = _timed(run)
                if count != args.frames:
                    raise SystemExit(f"{name} decoded {count} of {args.frames} frames")
                best[name] = min(best[name], seconds)
        ref_rate = args.frames / best["python-xbee"]
        for chunk in chunks:
            rate = args.frames / best[f"ours/{chunk}"]
            record = {
                "api_mode": 2 if escaped else 1,
                "chunk_bytes": chunk,
                "frames": args.frames,
                "stream_bytes": len(stream),
                "ours_frames_per_s": round(rate),
                "python_xbee_frames_per_s": round(ref_rate),
                "ratio": round(rate / ref_rate, 1),
            }
            print(json.dumps(record), flush=True)


if __name__ == "__main__":
    main()
