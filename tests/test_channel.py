"""The wire between the env side and the entry side: messages, observations in shared memory, actions."""
import os
import socket

import numpy as np
import pytest

from maniskill2021.evaluation.channel import (
    EntryProtocolError,
    ObservationBuffer,
    ObservationReader,
    PeerGone,
    action_message,
    decode,
    encode,
    observation_layout,
    parse_action,
    receive,
    send,
    socket_pair,
    write_observation,
)


def observation(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {"agent": rng.standard_normal(38).astype(np.float32),
            "pointcloud": {"xyz": rng.standard_normal((500, 3)).astype(np.float32),
                           "rgb": rng.random((500, 3)).astype(np.float32), "seg": rng.random((500, 3)) < 0.5}}


def shared(obs) -> tuple:
    layout, size = observation_layout(obs)
    buffer = ObservationBuffer(size)
    write_observation(buffer.view, layout, obs)
    reader = ObservationReader()
    reader.attach(buffer.reader_fd(), buffer.size)
    return buffer, reader, layout


def assert_same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    else:
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)


def test_an_observation_crosses_whole_and_as_the_entry_own_arrays():
    obs = observation()
    buffer, reader, layout = shared(obs)
    got = reader.read(layout)
    assert_same(got, obs)
    got["pointcloud"]["xyz"] += 1  # its own arrays: writable, and no write reaches the buffer
    kept = got
    assert_same(reader.read(layout), observation())
    assert not np.array_equal(kept["pointcloud"]["xyz"], observation()["pointcloud"]["xyz"])
    state = np.arange(5, dtype=np.float64)  # state mode: one array
    layout, size = observation_layout(state)
    write_observation(buffer.view, layout, state)
    assert_same(reader.read(layout), state)
    buffer.close()


def test_the_entry_maps_the_shared_buffer_read_only():
    buffer, reader, layout = shared(observation())
    with pytest.raises(ValueError, match="read-only"):
        np.frombuffer(reader.map, dtype=np.uint8)[0] = 1
    assert os.stat(f"/proc/self/fd/{buffer.fd}").st_mode & 0o777 == 0o600  # another uid cannot reopen it to write
    buffer.close()


def test_arrays_are_refilled_only_where_the_entry_kept_nothing():
    buffer, reader, layout = shared(observation(0))
    first = reader.read(layout)
    first_id = id(first)
    del first
    write_observation(buffer.view, layout, observation(1))
    second = reader.read(layout)
    assert id(second) == first_id  # nothing of it was kept: the same arrays, refilled
    assert_same(second, observation(1))
    del second
    for keep in ("root", "subdict", "array", "view", "replaced"):
        assert_kept_is_left_alone(buffer, reader, layout, keep)
    buffer.close()


def assert_kept_is_left_alone(buffer, reader, layout, keep: str) -> None:
    write_observation(buffer.view, layout, observation(1))
    current = reader.read(layout)
    kept = {"root": current, "subdict": current["pointcloud"], "array": current["pointcloud"]["rgb"],
            "view": current["pointcloud"]["xyz"][:10]}.get(keep)
    if keep == "replaced":
        current["agent"] = np.zeros(38, np.float32)
    before = np.array(kept, copy=True) if isinstance(kept, np.ndarray) else None
    write_observation(buffer.view, layout, observation(2))
    following = reader.read(layout)
    assert following is not current, keep
    assert_same(following, observation(2))
    if before is not None:
        assert np.array_equal(kept, before), keep  # what the entry kept is left as it was


def test_messages_and_actions():
    a, b = socket_pair()
    send(a, {"kind": "act", "seq": 3}, b"xyz")
    header, payload, fds = receive(b)
    assert header == {"kind": "act", "seq": 3} and payload == b"xyz" and fds == []
    header, payload = action_message(np.zeros(13, dtype=np.float64), seq=4)
    assert np.array_equal(parse_action(*decode(encode(header, payload)), seq=4, dim=13), np.zeros(13, np.float32))
    with pytest.raises(ValueError, match=r"action must have shape \(13,\)"):
        parse_action(*action_message(np.zeros(14), seq=1), seq=1, dim=13)
    with pytest.raises(EntryProtocolError, match="where 2 was asked"):
        parse_action(*action_message(np.zeros(13), seq=1), seq=2, dim=13)
    with pytest.raises(EntryProtocolError, match="not float32"):
        parse_action({"kind": "action", "seq": 1, "dtype": "<f8", "shape": [13]}, bytes(104), seq=1, dim=13)
    with pytest.raises(ValueError, match="numeric array"):
        action_message("open the drawer", seq=1)
    for garbage in (b"", b"\x01", b"\xff\xff\xff\x7f{}", b"\x02\x00\x00\x00[]", b"\x04\x00\x00\x00\x80\x03K."):
        with pytest.raises(EntryProtocolError):
            decode(garbage)
    b.close()
    with pytest.raises(PeerGone):
        send(a, {"kind": "stop"})
    a.close()


def test_an_oversized_message_is_refused():
    a, b = socket_pair()
    a.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
    b.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    try:
        a.send(b"x" * (1 << 20) + b"xx")
    except OSError:
        pytest.skip("this kernel's socket buffers cannot carry a message over the limit")
    with pytest.raises(EntryProtocolError, match="longer than"):
        receive(b)


def test_entry_output_is_taken_per_episode_with_its_start_end_and_counts():
    from maniskill2021.evaluation.remote_policy import OUTPUT_KEEP_BYTES, EntryOutput

    read_end, write_end = os.pipe()
    tap = EntryOutput(read_end)
    os.write(write_end, b"hello\n/x/entry.py:3: UserWarning: careful\n  warnings.warn('careful')\npartial")
    first = tap.take()
    assert first["entry_output"].startswith("hello\n") and first["entry_output"].endswith("partial")
    assert (first["entry_output_lines"], first["entry_warnings"]) == (4, 1)
    assert tap.take() == {"entry_output": None, "entry_output_bytes": 0, "entry_output_lines": 0, "entry_warnings": 0}
    big = b"a" * OUTPUT_KEEP_BYTES + b"b" * 100_000 + b"c" * OUTPUT_KEEP_BYTES  # more than a pipe holds: read as it comes
    for start in range(0, len(big), 32768):
        os.write(write_end, big[start:start + 32768])
        tap.drain()
    second = tap.take()
    assert second["entry_output_bytes"] == len(big) and "[... 100000 bytes left out ...]" in second["entry_output"]
    assert second["entry_output"].startswith("a" * OUTPUT_KEEP_BYTES) and second["entry_output"].endswith("c" * OUTPUT_KEEP_BYTES)
    os.close(write_end)
    tap.drain()  # every writer gone: the tap closes its end and stays usable
    assert tap.fd is None and tap.take()["entry_output_bytes"] == 0
