"""VLMCache: content addressing, atomic entries, corrupt entries as reported misses, concurrent writers."""

from __future__ import annotations

import json
import logging
import multiprocessing

import numpy as np
import pytest

from imaginenav.vlm.cache import CachedReply, VLMCache, cache_key

BASE = dict(
    model="gpt-4o-mini",
    system=None,
    messages=["find the chair"],
    images=[np.zeros((8, 8, 3), np.uint8)],
    temperature=0.0,
    max_tokens=512,
    detail="auto",
)


def key_with(**changes) -> str:
    return cache_key(**{**BASE, **changes})


def test_key_is_stable_and_changes_with_every_input():
    assert key_with() == key_with(images=[np.zeros((8, 8, 3), np.uint8)])
    changed_pixel = np.zeros((8, 8, 3), np.uint8)
    changed_pixel[7, 7, 2] = 1
    variants = [
        key_with(model="gpt-4o"),
        key_with(system="you are a robot"),
        key_with(messages=["find the bed"]),
        key_with(messages=["find the chair", "bad", "again"]),
        key_with(images=[changed_pixel]),
        key_with(images=[np.zeros((8, 4, 6), np.uint8)]),  # same bytes, other shape
        key_with(images=[]),
        key_with(temperature=0.2),
        key_with(max_tokens=256),
        key_with(detail="low"),
        key_with(image_format="jpeg"),
    ]
    assert len(set(variants + [key_with()])) == len(variants) + 1


def test_put_get_roundtrip_and_counters(tmp_path):
    cache = VLMCache(tmp_path)
    key = key_with()
    assert cache.get(key) is None
    reply = CachedReply(
        text='{"Choice": 2} – ünïcode', usage={"prompt_tokens": 5, "completion_tokens": 2, "total_tokens": 7}, model="gpt-4o-mini"
    )
    path = cache.put(key, reply)
    assert path.parent.name == key[:2] and path.name == f"{key}.json"
    assert cache.get(key) == reply
    assert cache.stats() == {"hits": 1, "misses": 1, "corrupt": 0, "writes": 1}
    assert not [p for p in path.parent.iterdir() if p.suffix == ".tmp"]  # no temp file left behind


@pytest.mark.parametrize(
    "content",
    [
        b"",  # empty
        b'{"schema": 1, "key": "',  # truncated
        b"not json at all",
        b"\xff\xfe\x00garbage",  # not UTF-8
        b"[1, 2, 3]",  # not an object
        b'{"schema": 99, "text": "x"}',  # wrong schema
        None,  # valid JSON for another key (a file moved or copied)
        b'{"schema": 1, "key": "KEY", "text": 5, "usage": {}}',  # wrong field types
        b'{"schema": 1, "key": "KEY", "text": "x", "usage": {"prompt_tokens": "1"}}',
    ],
)
def test_corrupt_entry_is_a_reported_miss_and_is_repaired_by_the_next_write(tmp_path, caplog, content):
    cache = VLMCache(tmp_path)
    key = key_with()
    path = cache.path_for(key)
    path.parent.mkdir(parents=True, exist_ok=True)
    if content is None:
        other = key_with(model="other")
        cache.put(other, CachedReply(text="x", usage={}))
        content = cache.path_for(other).read_bytes()
    path.write_bytes(content.replace(b"KEY", key.encode()))
    with caplog.at_level(logging.WARNING, logger="imaginenav.vlm.cache"):
        assert cache.get(key) is None
    assert cache.corrupt_count == 1 and cache.misses == 1
    assert "corrupt" in caplog.text and key in caplog.text
    cache.put(key, CachedReply(text="fresh", usage={"prompt_tokens": 1}))
    assert cache.get(key).text == "fresh"


def test_bad_key_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="sha256"):
        VLMCache(tmp_path).get("../../etc/passwd")


def _writer(directory: str, worker: int, count: int) -> None:
    """Writes ``count`` entries; even ones are shared with the other worker (same key, same content)."""
    cache = VLMCache(directory)
    for index in range(count):
        shared = index % 2 == 0
        name = f"shared-{index}" if shared else f"w{worker}-{index}"
        key = key_with(messages=[name])
        cache.put(
            key,
            CachedReply(
                text=f"reply to {name}" * 20, usage={"prompt_tokens": index, "completion_tokens": 1, "total_tokens": index + 1}
            ),
        )


def test_two_processes_writing_at_once_lose_and_corrupt_nothing(tmp_path):
    count = 150
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_writer, args=(str(tmp_path), w, count)) for w in range(2)]
    for process in workers:
        process.start()
    # Read while they write: every entry seen must be whole (atomic replace), never corrupt.
    reader = VLMCache(tmp_path)
    while any(p.is_alive() for p in workers):
        for index in range(0, count, 2):
            reader.get(key_with(messages=[f"shared-{index}"]))
    for process in workers:
        process.join(timeout=60)
        assert process.exitcode == 0
    assert reader.corrupt_count == 0
    cache = VLMCache(tmp_path)
    expected = {f"shared-{i}" for i in range(0, count, 2)}
    expected |= {f"w{w}-{i}" for w in range(2) for i in range(1, count, 2)}
    for name in expected:
        entry = cache.get(key_with(messages=[name]))
        assert entry is not None and entry.text == f"reply to {name}" * 20
    assert cache.corrupt_count == 0 and cache.hits == len(expected)
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) == len(expected)  # one file per entry, no temp files left over
    assert all(json.loads(p.read_text())["schema"] == 1 for p in files)
