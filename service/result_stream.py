"""A simulation result as JSON, streamed in small chunks.

JSON of a long run is several times the size of its NPZ file; encoding it in one piece holds
the interpreter (the C JSON encoder does not let other threads run) and the whole text in
memory. :func:`json_chunks` yields it piece by piece (about :data:`CHUNK_VALUES` numbers a
piece, one piece encoded at a time over all downloads), so a download runs in the
server's thread pool without stalling the event loop, and its memory stays bounded;
:func:`json_size_estimate` lets the route refuse a JSON body beyond the configured limit
before any of it is made. Non-finite numbers become ``null``.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator

import numpy as np

from ropearm.sim.result import SimulationResult, json_safe

CHUNK_VALUES = 5_000
BYTES_PER_VALUE = 24  # a float in JSON with its separator: "-0.12345678901234567,"
#: pieces encoded at once, over all downloads: a thread waiting here does not hold the
#: interpreter, so the event loop (status polls) is never queued behind many encoders
ENCODERS = threading.BoundedSemaphore(1)


def _dumps(a: np.ndarray) -> str:
    text = json.dumps(a.tolist())
    if not np.all(np.isfinite(a)):  # NaN / Infinity are not JSON: null
        text = text.replace("-Infinity", "null").replace("Infinity", "null")
        text = text.replace("NaN", "null")
    return text


def _array(a: np.ndarray) -> Iterator[str]:
    """A (samples, ...) array as a JSON list of per-sample values, in pieces."""
    per_row = max(1, int(np.prod(a.shape[1:])) if a.ndim > 1 else 1)
    rows = max(1, CHUNK_VALUES // per_row)
    if a.shape[0] == 0:
        yield "[]"
        return
    yield "["
    for k in range(0, a.shape[0], rows):
        piece = _dumps(a[k : k + rows])
        yield ("," if k else "") + piece[1:-1]
    yield "]"


def json_size_estimate(res: SimulationResult, decimation: int) -> int:
    """An estimate of the JSON body's size (bytes) at ``decimation``."""
    samples = -(-res.times.size // decimation)
    return samples * (1 + res.states.shape[1] + res.outputs.shape[1]) * BYTES_PER_VALUE


def json_chunks(res: SimulationResult, decimation: int) -> Iterator[bytes]:
    """``{"times_s", "states": {name: ...}, "outputs": {name: ...}, "summary", "metadata"}``
    of ``res`` at ``decimation``, as UTF-8 pieces."""
    sel = slice(None, None, decimation)
    state_layout, output_layout = res.layouts()

    def block(key: str, names: list[str], get) -> Iterator[str]:
        yield f', "{key}": {{'
        for i, name in enumerate(names):
            yield ("," if i else "") + json.dumps(name) + ": "
            yield from _array(np.asarray(get(name))[sel])
        yield "}"

    def pieces() -> Iterator[str]:
        yield '{"times_s": '
        yield from _array(res.times[sel])
        yield from block("states", [n for n, _ in state_layout.blocks], res.state)
        yield from block("outputs", [n for n, _ in output_layout.blocks], res.output)
        yield ', "summary": ' + json.dumps(json_safe(res.summary()))
        yield ', "metadata": ' + json.dumps(json_safe(res.metadata)) + "}"

    it = pieces()
    while True:
        with ENCODERS:
            text = next(it, None)
        if text is None:
            return
        yield text.encode()
        time.sleep(0)  # let the event loop have the interpreter between pieces
